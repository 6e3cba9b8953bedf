//! What every quadvtc service shares, once: the command line the launcher passes ([`args`]), the
//! run's isolated iceoryx2 world ([`isolation`]), topics ([`topics`]), watching peers ([`peers`]),
//! the wait loop ([`serve`], [`timer`]), telemetry, and the scaffold a service's `main` is written
//! in ([`service`]).
//!
//! A service's `main` reads: [`service::run`] (arguments, logging, config, robot, node), open its
//! [`Outbox`]es and [`Inbox`]es, then loop: wait on a WaitSet over its inboxes' listeners, hand
//! what arrived to its node (`quadvtc_shared::nodes`), send what the node answered.

pub mod args;
pub mod doorbell;
pub mod faults;
pub mod isolation;
pub mod params;
pub mod peers;
pub mod run_space;
pub mod serve;
pub mod service;
pub mod stop_signals;
pub mod telemetry;
pub mod timer;
pub mod topics;
pub mod wait;

use anyhow::{Context, Result};
use std::path::PathBuf;

pub use args::ServiceArgs;
pub use isolation::{
    claim_run, iceoryx_config, live_runs, open_node, record_run_dir, remove_run_resources, run_dir_of, run_owner_file,
    run_prefix, run_resources_left, run_root, sweep_stale_runs,
};
pub use peers::{
    alive_node_names, dead_peers, physics_running, remove_dead_nodes, wait_for_optional_peers, wait_until,
};
pub use quadvtc_shared::nodes::{Clock, ControllerKind, LastAnswer, Seen};
pub use serve::{serve, Ended, Handled, Waiting};
pub use service::{memory, Service};
pub use stop_signals::{stop_requested, watch_stop_signals};
pub use telemetry::{TelemetryCounters, TelemetryReporter, TELEMETRY_EVERY_TICKS};
pub use timer::{wait_precisely, PreciseTimer};
pub use topics::{Inbox, Outbox};
pub use wait::{new_waitset, wait_once, Wake};

/// The iceoryx2 service kind: inter-process, shared memory.
pub type Ipc = iceoryx2::prelude::ipc::Service;

/// A WaitSet of this kind.
pub type ServiceWaitSet = iceoryx2::prelude::WaitSet<Ipc>;

/// Monotonic clock (CLOCK_MONOTONIC), ns: comparable across processes on one machine.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes into the timespec we own; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// File `k` (1-based) of a recording the viewer writes in segments: `first` itself, then
/// `<stem>-<k>.<ext>` beside it (run.rrd, run-2.rrd, run-3.rrd, ...).
pub fn recording_file(first: &std::path::Path, k: u32) -> PathBuf {
    if k <= 1 {
        return first.to_path_buf();
    }
    let stem = first.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "run".into());
    let ext = first.extension().map(|e| e.to_string_lossy().into_owned()).unwrap_or_else(|| "rrd".into());
    first.with_file_name(format!("{stem}-{k}.{ext}"))
}

/// Write `value` as pretty JSON to `dir/name`.
pub fn write_json(dir: &std::path::Path, name: &str, value: &serde_json::Value) -> Result<()> {
    let path = dir.join(name);
    std::fs::write(&path, serde_json::to_string_pretty(value)? + "\n")
        .with_context(|| format!("cannot write {}", path.display()))
}
