//! What the benchmarks share: a figure over the repeats of a case ([`Spread`]), a run's physics
//! stats, and the real-time run with or without the network bridge.

use crate::run::{run_once, RunRequest};
use anyhow::{bail, Result};
use quadvtc_shared::data::stats::{self, PhysicsStats};
use quadvtc_shared::run::options::{Clock, ViewerMode};
use serde::Serialize;
use std::path::{Path, PathBuf};

pub(crate) use quadvtc_shared::run::metrics::median;

/// One figure over the repeats of a case.
#[derive(Debug, Clone, Serialize)]
pub struct Spread {
    pub min: f64,
    pub median: f64,
    pub max: f64,
    /// (max − min) / median, %.
    pub spread_pct: f64,
    pub values: Vec<f64>,
}

impl Spread {
    pub fn of(values: &[f64]) -> Spread {
        let min = values.iter().cloned().fold(f64::INFINITY, f64::min);
        let max = values.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let median = median(values.to_vec());
        Spread { min, median, max, spread_pct: 100.0 * (max - min) / median.abs(), values: values.to_vec() }
    }

    /// `min / median / max unit (spread %)`, with `decimals` after the point (the value alone
    /// for one repeat).
    pub fn text(&self, decimals: usize, unit: &str) -> String {
        if self.values.len() == 1 {
            return format!("{:.*} {unit}", decimals, self.median);
        }
        format!(
            "{:.*} / {:.*} / {:.*} {unit} (spread {:.0} %)",
            decimals, self.min, decimals, self.median, decimals, self.max, self.spread_pct
        )
    }
}

pub fn physics_stats(dir: &Path) -> Result<PhysicsStats> {
    stats::read::<PhysicsStats>(dir)?.ok_or_else(|| anyhow::anyhow!("{}: physics wrote no stats", dir.display()))
}

/// A bridge for a benchmark run: where it listens, its rate, its security file.
#[derive(Debug, Clone)]
pub struct BenchBridge {
    pub endpoint: String,
    rate_hz: Option<f64>,
    config: Option<PathBuf>,
}

impl BenchBridge {
    /// On a free loopback port: plain TCP, or QUIC with the keys in `keys` (mutual TLS, one
    /// peer, "bench").
    pub fn loopback(keys: Option<&Path>, rate_hz: Option<f64>) -> Result<BenchBridge> {
        let port = std::net::TcpListener::bind("127.0.0.1:0")?.local_addr()?.port();
        Ok(match keys {
            Some(dir) => BenchBridge {
                endpoint: format!("quic/127.0.0.1:{port}"),
                rate_hz,
                config: Some(dir.join("bridge").join("bridge.toml")),
            },
            None => BenchBridge { endpoint: format!("tcp/127.0.0.1:{port}"), rate_hz, config: None },
        })
    }
}

/// The keys of the QUIC bridge runs, made once under `out`.
pub fn bench_keys(out: &Path) -> Result<PathBuf> {
    let dir = out.join("bridge-keys");
    if !dir.join("bridge").join("bridge.toml").is_file() {
        let _ = std::fs::remove_dir_all(&dir);
        let peers = vec![quadvtc_bridge::keys::parse_peer("bench")?];
        quadvtc_bridge::keys::make_keys(&quadvtc_bridge::keys::KeysRequest {
            out: dir.clone(),
            peers,
            hosts: Vec::new(),
            auth: quadvtc_bridge::keys::Auth::Mtls,
            days: 2,
        })?;
    }
    Ok(dir)
}

pub fn bridged_realtime_run(
    base: &RunRequest,
    out: &Path,
    viewer: ViewerMode,
    duration: f64,
    bridge: Option<BenchBridge>,
) -> Result<PhysicsStats> {
    let (bridge, bridge_rate_hz, bridge_config) =
        bridge.map_or((None, None, None), |b| (Some(b.endpoint), b.rate_hz, b.config));
    let request = RunRequest {
        clock: Some(Clock::Realtime),
        duration: Some(duration),
        out: Some(out.to_path_buf()),
        viewer: Some(viewer),
        bridge,
        bridge_rate_hz,
        bridge_config,
        ..base.clone()
    };
    let result = run_once(&request, None, None, None)?;
    if !result.failures.is_empty() {
        bail!("real-time run failed: {}", result.failures.join("; "));
    }
    physics_stats(out)
}

/// The median over runs of each chain part's p50 ([`quadvtc_shared::run::chain_profile::STAGES`]).
pub(crate) fn chain_parts(runs: &[PhysicsStats]) -> (String, serde_json::Value) {
    let mut text = Vec::new();
    let mut figures = serde_json::Map::new();
    for (k, name) in quadvtc_shared::run::chain_profile::STAGES.iter().enumerate() {
        let p50 = median(runs.iter().filter_map(|s| s.chain_us.stages.get(k).map(|(_, l)| l.p50)).collect());
        text.push(format!("{name} {p50:.1}"));
        figures.insert(format!("{name}_p50_us"), p50.into());
    }
    (text.join(", "), figures.into())
}

/// A lockstep run of the four processes: its physics stats (loop time, latency, step time).
pub(crate) fn stack_run(base: &RunRequest, out: &Path, viewer: ViewerMode, duration: f64) -> Result<PhysicsStats> {
    let request = RunRequest {
        clock: Some(Clock::Lockstep),
        duration: Some(duration),
        out: Some(out.to_path_buf()),
        viewer: Some(viewer),
        ..base.clone()
    };
    let result = run_once(&request, None, None, None)?;
    if !result.failures.is_empty() {
        bail!("benchmark run failed: {}", result.failures.join("; "));
    }
    physics_stats(out)
}

/// `quadvtc run --in-process` of the same launch file: its physics stats.
pub(crate) fn in_process_run(base: &RunRequest, out: &Path, duration: f64) -> Result<PhysicsStats> {
    let request = RunRequest {
        duration: Some(duration),
        out: Some(out.to_path_buf()),
        viewer: Some(ViewerMode::None),
        ..base.clone()
    };
    crate::in_process::run_in_process(&request)?;
    physics_stats(out)
}
