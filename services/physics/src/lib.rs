//! The physics service's library: the rapier3d world ([`sim`]) and the sensor model
//! ([`sensors`]); the binary only moves their samples.

pub mod sensors;
pub mod sim;
pub mod single_process;
