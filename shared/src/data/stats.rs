//! Each service's stats file (`RUN_DIR/<role>.stats.json`), typed once: written by the service
//! (or by the in-process run), read by the launcher's summary, `bench` and `soak`.
//!
//! A file is one flat JSON object: the service's port and timing counters beside its node's own
//! counters ([`crate::nodes`]) and its memory figures.

use crate::nodes::{ControllerStats, DrivesStats, EstimatorStats, PlannerStats};
use crate::run::options::Role;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Resident memory of the process at the end of its run, KiB (from /proc/self/status).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Memory {
    /// Peak resident set (VmHWM).
    pub rss_peak_kib: u64,
    /// Resident set when the file was written (VmRSS).
    pub rss_final_kib: u64,
}

/// Sensors sent → answering Command received at physics, µs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct LatencyUs {
    pub p50: f64,
    pub p99: f64,
    pub p999: f64,
    pub max: f64,
}

/// Where the ticks' time went ([`crate::run::chain_profile`]): each part of the Sensors→Command
/// chain, µs, in the order of [`crate::run::chain_profile::STAGES`].
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ChainProfileUs {
    pub stages: Vec<(String, LatencyUs)>,
    /// Ticks profiled.
    pub ticks: u64,
    /// Answered ticks whose stamps could not be cut into parts (a repeated or stale answer).
    pub unstamped: u64,
    /// The slowest ticks, slowest first, with their parts.
    pub slowest: Vec<SlowTick>,
}

/// One slow tick's Sensors→Command time and its seven parts, µs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct SlowTick {
    pub tick: u64,
    pub total_us: f64,
    pub stages_us: [f64; 7],
}

/// Whether the engine's world stayed physical (docs/engines.md, "When a simulation diverges").
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EngineHealth {
    /// The largest change of the robot's linear momentum that gravity, the contacts and the
    /// pushes do not explain, averaged over 10 steps, in units of the robot's weight times the
    /// step (rapier; 0 where the engine does not measure it).
    pub max_unexplained_momentum: f64,
    /// When the world stopped being physical, s (`None`: it did not).
    pub diverged_at_s: Option<f64>,
    /// Why, in words (empty when it did not).
    pub diverged_because: String,
}

/// `physics.stats.json`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PhysicsStats {
    /// Written by `quadvtc run --in-process` (no ports: the port counters stay 0).
    #[serde(default)]
    pub in_process: bool,
    /// Ticks simulated.
    pub ticks: u64,
    /// Stopped by SIGINT/SIGTERM before the run's end.
    pub terminated_early: bool,
    /// Wall time of the tick loop, s.
    pub wall_s: f64,
    pub latency_us: LatencyUs,
    /// Real time: ticks whose Command came after their deadline.
    pub late_ticks: u64,
    /// Real time: ticks stepped without their Command.
    pub missed_ticks: u64,
    /// Real time: times the schedule moved because physics fell behind it, and by how much, s.
    pub schedule_slips: u64,
    pub slipped_s: f64,
    /// Commands that came after a newer tick had been stepped.
    pub stale_commands: u64,
    /// Lockstep: Sensors sent again after a silent wait.
    pub sensors_resent: u64,
    /// Sensors samples a `drop` fault withheld.
    pub sensors_lost_by_fault: u64,
    pub faults_applied: u64,
    /// Pushes applied to the trunk (`pushes.csv` lists them).
    #[serde(default)]
    pub pushes_applied: u64,
    pub commands_received: u64,
    pub command_seq_gaps: u64,
    /// Mean rapier step per tick, µs.
    pub mean_compute_us: f64,
    /// The chain cut into its parts (4 processes; empty in one process).
    #[serde(default)]
    pub chain_us: ChainProfileUs,
    /// Real time: how late physics woke for each tick (after its sleep to the tick's start), µs:
    /// the machine's timer and scheduling floor, before any of the chain runs.
    #[serde(default)]
    pub wake_late_us: LatencyUs,
    #[serde(flatten)]
    pub drives: DrivesStats,
    /// The engine's world stayed physical, or when it stopped.
    #[serde(default)]
    pub engine_health: EngineHealth,
    #[serde(flatten)]
    pub memory: Memory,
}

/// What every downstream service's stats file has beside its ports and its node's counters.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ServiceRun {
    /// Written by `quadvtc run --in-process` (no ports: their counters stay 0).
    #[serde(default)]
    pub in_process: bool,
    /// Why its loop ended (`UpstreamDone`, `Terminated`); empty in process.
    #[serde(default)]
    pub ended: String,
    /// Samples a fault dropped, delayed, froze or poisoned.
    pub faults_applied: u64,
    /// Mean compute per answered tick, µs.
    pub mean_compute_us: f64,
}

/// `estimator.stats.json`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EstimatorServiceStats {
    #[serde(flatten)]
    pub run: ServiceRun,
    pub sensors_received: u64,
    pub sensors_seq_gaps: u64,
    #[serde(flatten)]
    pub node: EstimatorStats,
    #[serde(flatten)]
    pub memory: Memory,
}

/// `planner.stats.json`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PlannerServiceStats {
    #[serde(flatten)]
    pub run: ServiceRun,
    pub estimates_received: u64,
    pub estimate_seq_gaps: u64,
    #[serde(flatten)]
    pub node: PlannerStats,
    #[serde(flatten)]
    pub memory: Memory,
}

/// `controller.stats.json`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ControllerServiceStats {
    #[serde(flatten)]
    pub run: ServiceRun,
    pub sensors_received: u64,
    pub sensors_seq_gaps: u64,
    pub setpoints_received: u64,
    pub setpoint_seq_gaps: u64,
    #[serde(flatten)]
    pub node: ControllerStats,
    #[serde(flatten)]
    pub memory: Memory,
}

/// Samples the viewer did not get, by topic (before its first read and between reads), and
/// samples its logging thread dropped (`log_queue`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "PascalCase")]
pub struct ViewerDrops {
    pub truth: u64,
    pub estimate: u64,
    pub setpoint: u64,
    pub command: u64,
    pub telemetry: u64,
    #[serde(rename = "log_queue")]
    pub log_queue: u64,
    /// Items still queued when the run ended and the viewer had spent its closing time
    /// ([`ViewerStats`]'s files still close, with their footers).
    #[serde(default, rename = "at_close")]
    pub at_close: u64,
}

/// `viewer.stats.json`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ViewerStats {
    #[serde(default)]
    pub ended: String,
    /// Its `--viewer` sink.
    pub mode: String,
    pub truth_received: u64,
    /// Lockstep re-sends of a tick already drawn.
    pub repeated_ticks_skipped: u64,
    pub dropped: ViewerDrops,
    /// rerun log calls made, when the viewer counted them.
    pub log_calls: Option<u64>,
    /// `save`: the recording files written.
    pub recording_files: Option<u32>,
    /// The URDF's visual meshes drawn (STL, OBJ, glTF), and those not (other formats, missing).
    #[serde(default)]
    pub meshes_drawn: u32,
    #[serde(default)]
    pub meshes_not_drawn: u32,
    #[serde(flatten)]
    pub memory: Memory,
}

/// `bridge.stats.json`: what crossed the network bridge, and what it dropped.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BridgeStats {
    #[serde(default)]
    pub ended: String,
    /// Its zenoh endpoints.
    pub listen: Vec<String>,
    pub connect: Vec<String>,
    /// Samples a second it publishes of the 1-kHz topics.
    pub rate_hz: f64,
    /// Samples put on the network, per topic (estimate, setpoint, telemetry, truth).
    pub published: std::collections::BTreeMap<String, u64>,
    /// Samples dropped because the network side's queue was full (it never blocks the stack).
    pub dropped_queue_full: u64,
    /// Puts the zenoh session refused.
    pub put_errors: u64,
    /// Velocity commands from the network passed on to the planner, and those refused at the
    /// edge (malformed, oversized, not finite, out of range, too fast: `commands_by_peer`).
    pub commands_relayed: u64,
    pub commands_refused: u64,
    /// How peers authenticate ("mutual TLS", "TLS + user/password"), or "none" (loopback) or
    /// "none (--insecure)".
    #[serde(default)]
    pub security: String,
    #[serde(default)]
    pub insecure: bool,
    /// The peers the bridge config names, with their rights ("laptop: read+steer").
    #[serde(default)]
    pub peers: Vec<String>,
    /// Per peer (its command key's last part): "relayed" and each refusal's count.
    #[serde(default)]
    pub commands_by_peer: std::collections::BTreeMap<String, std::collections::BTreeMap<String, u64>>,
    /// Puts zenoh's access control dropped (a peer not allowed to steer), in all and per peer.
    #[serde(default)]
    pub acl_denied_puts: u64,
    #[serde(default)]
    pub acl_denied: Vec<AclDenied>,
    /// Sessions that authenticated but are no listed peer: zenoh denied them everything.
    #[serde(default)]
    pub acl_unlisted_sessions: u64,
    #[serde(flatten)]
    pub memory: Memory,
}

/// One peer's puts that zenoh's access control dropped.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct AclDenied {
    /// Its certificate's common name or user name (else its zenoh id), and what zenoh said of
    /// its first session denied (interface, name, link, zenoh id).
    pub peer: String,
    pub who: String,
    /// The key of its first dropped put, and how many were dropped.
    pub first_key: String,
    pub puts: u64,
}

/// A stats file, by the role that writes it.
pub trait StatsFile: Serialize + DeserializeOwned {
    const ROLE: Role;
}

impl StatsFile for PhysicsStats {
    const ROLE: Role = Role::Physics;
}
impl StatsFile for EstimatorServiceStats {
    const ROLE: Role = Role::Estimator;
}
impl StatsFile for PlannerServiceStats {
    const ROLE: Role = Role::Planner;
}
impl StatsFile for ControllerServiceStats {
    const ROLE: Role = Role::Controller;
}
impl StatsFile for ViewerStats {
    const ROLE: Role = Role::Viewer;
}
impl StatsFile for BridgeStats {
    const ROLE: Role = Role::Bridge;
}

/// `dir/<role>.stats.json`.
pub fn path<T: StatsFile>(dir: &Path) -> PathBuf {
    dir.join(format!("{}.stats.json", T::ROLE))
}

/// Why a stats file could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum StatsError {
    #[error("cannot write {}: {source}", path.display())]
    Write { path: PathBuf, source: std::io::Error },
    #[error("cannot read {}: {source}", path.display())]
    Read { path: PathBuf, source: std::io::Error },
    #[error("{}: not a {role} stats file: {source}", path.display())]
    Malformed { path: PathBuf, role: Role, source: serde_json::Error },
}

/// Write `stats` to `dir/<role>.stats.json` (pretty JSON, one trailing newline).
pub fn write<T: StatsFile>(dir: &Path, stats: &T) -> Result<(), StatsError> {
    let path = path::<T>(dir);
    let text = serde_json::to_string_pretty(stats).expect("stats are plain numbers and strings") + "\n";
    std::fs::write(&path, text).map_err(|source| StatsError::Write { path, source })
}

/// Read `dir/<role>.stats.json`: `None` when the service wrote none (it never started, or died).
pub fn read<T: StatsFile>(dir: &Path) -> Result<Option<T>, StatsError> {
    let path = path::<T>(dir);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(source) => return Err(StatsError::Read { path, source }),
    };
    serde_json::from_str(&text).map(Some).map_err(|source| StatsError::Malformed { path, role: T::ROLE, source })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stats_file_reads_back_what_was_written_and_a_cut_one_is_named() {
        let dir = std::env::temp_dir().join(format!("quadvtc-stats-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut s = ControllerServiceStats { sensors_received: 10_000, ..Default::default() };
        s.run.mean_compute_us = 2.5;
        s.node.safe_reaction_ticks = Some(3);
        s.memory.rss_peak_kib = 9000;
        write(&dir, &s).unwrap();
        assert_eq!(read::<ControllerServiceStats>(&dir).unwrap(), Some(s.clone()));
        // Flat: the node's counters sit beside the service's.
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("controller.stats.json")).unwrap()).unwrap();
        assert_eq!((v["safe_reaction_ticks"].as_u64(), v["rss_peak_kib"].as_u64()), (Some(3), Some(9000)));
        assert_eq!(read::<PlannerServiceStats>(&dir).unwrap(), None);
        let text = std::fs::read_to_string(dir.join("controller.stats.json")).unwrap();
        std::fs::write(dir.join("controller.stats.json"), &text[..text.len() / 2]).unwrap();
        let e = read::<ControllerServiceStats>(&dir).unwrap_err().to_string();
        assert!(e.contains("controller.stats.json: not a controller stats file"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
