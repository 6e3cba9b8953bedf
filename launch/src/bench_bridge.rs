//! `quadvtc bench --only bridge`: the real-time stack with the secured network bridge (QUIC,
//! mutual TLS, access control) against none, and the round trip of a remote command over QUIC
//! and over plain TCP.

use crate::bench_runs::{bench_keys, bridged_realtime_run, BenchBridge, Spread};
use crate::run::RunRequest;
use anyhow::{bail, Result};
use quadvtc_shared::data::stats::PhysicsStats;
use quadvtc_shared::run::options::ViewerMode;
use std::path::Path;

/// The bridge's rows, added with `row`; the runs' stats into `raw`.
pub fn bench_bridge(
    base: &RunRequest,
    out: &Path,
    repeats: usize,
    realtime_duration: f64,
    layout: &str,
    row: &mut impl FnMut(String, &str, String, serde_json::Value),
    raw: &mut serde_json::Map<String, serde_json::Value>,
) -> Result<()> {
    let keys = bench_keys(out)?;
    let (mut with, mut without) = (Vec::new(), Vec::new());
    for r in 0..repeats {
        without.push(bridged_realtime_run(
            base,
            &out.join(format!("bridge-none-{r}")),
            ViewerMode::None,
            realtime_duration,
            None,
        )?);
        with.push(bridged_realtime_run(
            base,
            &out.join(format!("bridge-on-{r}")),
            ViewerMode::None,
            realtime_duration,
            Some(BenchBridge::loopback(Some(&keys), None)?),
        )?);
    }
    let f =
        |runs: &[PhysicsStats], g: &dyn Fn(&PhysicsStats) -> f64| Spread::of(&runs.iter().map(g).collect::<Vec<_>>());
    for (name, runs) in [("no bridge", &without), ("the QUIC bridge (mutual TLS, access control) at 50 Hz", &with)] {
        let (p50, p99, misses) = (
            f(runs, &|s| s.latency_us.p50),
            f(runs, &|s| s.latency_us.p99),
            f(runs, &|s| 100.0 * s.missed_ticks as f64 / s.ticks.max(1) as f64),
        );
        row(
            format!("real time {} s, viewer none, {name}: Sensors -> Command", realtime_duration),
            layout,
            format!("p50 {}, p99 {}; misses {}", p50.text(0, "µs"), p99.text(0, "µs"), misses.text(3, "%")),
            serde_json::json!({ "p50_us": p50, "p99_us": p99, "missed_pct": misses }),
        );
    }
    let ratio = f(&with, &|s| s.latency_us.p99).median / f(&without, &|s| s.latency_us.p99).median;
    row(
        "QUIC bridge / no bridge, p99 medians (target <= 1.05)".into(),
        layout,
        format!("{ratio:.2}"),
        serde_json::json!({ "ratio": ratio }),
    );
    for (name, tls) in [("QUIC", true), ("plain TCP", false)] {
        let bridge = BenchBridge::loopback(tls.then_some(keys.as_path()), Some(1000.0))?;
        let identity = if tls {
            quadvtc_bridge::security::Identity::load(&keys.join("bench"))?
        } else {
            quadvtc_bridge::security::Identity::anonymous()
        };
        let trips = round_trips(
            base,
            &out.join(format!("bridge-round-trip-{}", if tls { "quic" } else { "tcp" })),
            (realtime_duration / 3.0).max(3.0),
            bridge,
            identity,
        )?;
        let (p50, p99, max) = (
            quadvtc_shared::run::metrics::percentile(&trips, 0.5),
            quadvtc_shared::run::metrics::percentile(&trips, 0.99),
            trips.last().copied().unwrap_or(f64::NAN),
        );
        row(
            format!("remote command -> the set-point carrying it, back through the bridge over {name} ({} trips, bridge at 1 kHz)", trips.len()),
            &format!("{layout}; the remote end in the launcher"),
            format!("p50 {p50:.2} ms, p99 {p99:.2} ms, max {max:.2} ms"),
            serde_json::json!({ "p50_ms": p50, "p99_ms": p99, "max_ms": max, "trips_ms": trips }),
        );
    }
    raw.insert("bridge".into(), serde_json::json!({ "with": with, "without": without }));
    Ok(())
}

/// A real-time run with the bridge at 1 kHz while this process, as the remote end, sends a
/// command every 200 ms (each with its own small yaw rate) and times how long until a set-point
/// carrying it comes back through the bridge; sorted, ms.
fn round_trips(
    base: &RunRequest,
    out: &Path,
    duration: f64,
    bridge: BenchBridge,
    identity: quadvtc_bridge::security::Identity,
) -> Result<Vec<f64>> {
    use quadvtc_shared::control::command::{BodyVelocity, Request};
    let measure = {
        let endpoint = bridge.endpoint.clone();
        std::thread::spawn(move || -> Result<Vec<f64>> {
            let remote = crate::remote::Remote::connect(&endpoint, None, &identity)?;
            let setpoints = remote.subscribe("setpoint")?;
            let mut trips = Vec::new();
            for k in 1..10_000u32 {
                // What came before this command is not its answer.
                while let Ok(Some(_)) = setpoints.try_recv() {}
                let yaw_rate = 1e-3 * f64::from(k % 50 + 1) * if k % 2 == 0 { 1.0 } else { -1.0 };
                let sent = std::time::Instant::now();
                remote.send(Request::Walk(BodyVelocity { vx: 0.0, vy: 0.0, yaw_rate }))?;
                let mut heard = false;
                while sent.elapsed() < std::time::Duration::from_secs(1) {
                    let Ok(Some(sample)) = setpoints.recv_timeout(std::time::Duration::from_millis(100)) else {
                        continue;
                    };
                    heard = true;
                    let p: quadvtc_shared::data::messages::Setpoint =
                        quadvtc_bridge::decode(&sample.payload().to_bytes())?;
                    if p.command_target[2] == yaw_rate {
                        trips.push(sent.elapsed().as_secs_f64() * 1e3);
                        break;
                    }
                }
                if !heard {
                    return Ok(trips); // the stack ended
                }
                std::thread::sleep(std::time::Duration::from_millis(200));
            }
            Ok(trips)
        })
    };
    let stats = bridged_realtime_run(base, out, ViewerMode::None, duration, Some(bridge));
    let mut trips = measure.join().map_err(|_| anyhow::anyhow!("the round-trip thread panicked"))??;
    stats?;
    if trips.is_empty() {
        bail!("no command came back through the bridge");
    }
    trips.sort_by(f64::total_cmp);
    Ok(trips)
}
