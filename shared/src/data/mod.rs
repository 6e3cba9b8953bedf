//! Messages and recording: the samples the topics carry, the control-path recording, `truth.csv`
//! and `estimate.csv`, the stats files, and the rings that keep a killed process's last data.

pub mod background;
pub mod drain;
pub mod leftovers;
pub mod logs;
pub mod messages;
pub mod record;
pub mod stats;
