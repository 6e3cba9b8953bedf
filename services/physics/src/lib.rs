//! The physics service's library: the rapier3d world ([`sim`]); the binary moves its samples.

pub mod sim;
