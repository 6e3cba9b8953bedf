//! `quadvtc bench`: measurements of the stack, as ratios taken in the same run on the same
//! machine (machines are shared and noisy; absolute figures travel badly).
//!
//! - `viewer`: the 10-s lockstep trot with the viewer saving a recording against without a viewer;
//! - `single`: the four-process lockstep trot against the same nodes stepped in one process
//!   with no IPC (`quadvtc_physics::in_process`, as `quadvtc run --in-process`).
//!
//! - `ipc`: one hop, publisher → subscriber in another process woken by an event, for 64 B to
//!   64 KiB: iceoryx2 against a Unix domain socket (see `ipc_bench`);
//! - `realtime`: the 1 kHz real-time stack, Sensors → Command latency and deadline misses, with
//!   and without the viewer, each process on the CPUs the launch file names;
//! - with each: physics step and per-service compute time, peak and final RSS per process.
//!
//! Each case runs `repeats` times, interleaved, and the median wall time is compared.

use crate::run::{run_once, RunRequest};
use anyhow::{bail, Result};
use quadvtc_shared::options::{Clock, ViewerMode};
use quadvtc_shared::stats::{self, ControllerServiceStats, EstimatorServiceStats, Memory, PhysicsStats, PlannerServiceStats, ViewerStats};
use std::path::{Path, PathBuf};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    if v.is_empty() {
        return f64::NAN;
    }
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}

/// A lockstep run's loop time: physics from its first to its last tick (start-up excluded), s.
fn stack_wall(base: &RunRequest, out: &Path, viewer: ViewerMode, duration: f64) -> Result<f64> {
    let request = RunRequest { duration: Some(duration), out: Some(out.to_path_buf()), viewer: Some(viewer), ..base.clone() };
    let result = run_once(&request, None, None, None)?;
    if !result.failures.is_empty() {
        bail!("benchmark run failed: {}", result.failures.join("; "));
    }
    Ok(physics_stats(out)?.wall_s)
}

/// `quadvtc run --in-process` of the same launch file: its loop time, s.
fn in_process_wall(base: &RunRequest, out: &Path, duration: f64) -> Result<f64> {
    let request = RunRequest { duration: Some(duration), out: Some(out.to_path_buf()), viewer: Some(ViewerMode::None), ..base.clone() };
    crate::in_process::run_in_process(&request)?;
    Ok(physics_stats(out)?.wall_s)
}

fn physics_stats(dir: &Path) -> Result<PhysicsStats> {
    stats::read::<PhysicsStats>(dir)?.ok_or_else(|| anyhow::anyhow!("{}: physics wrote no stats", dir.display()))
}

fn realtime_run(base: &RunRequest, out: &Path, viewer: ViewerMode, duration: f64) -> Result<PhysicsStats> {
    let request = RunRequest { clock: Some(Clock::Realtime), duration: Some(duration), out: Some(out.to_path_buf()), viewer: Some(viewer), ..base.clone() };
    let result = run_once(&request, None, None, None)?;
    if !result.failures.is_empty() {
        bail!("real-time run failed: {}", result.failures.join("; "));
    }
    physics_stats(out)
}

/// Run the benchmarks named in `which` (`ipc`, `single`, `viewer`, `realtime`, or `all`).
pub fn bench(base: &RunRequest, out: &Path, which: &str, repeats: usize, duration: f64, realtime_duration: f64) -> Result<()> {
    std::fs::create_dir_all(out)?;
    let mut report = serde_json::Map::new();
    let mut table: Vec<(String, String)> = Vec::new();
    let repeats = repeats.max(1);
    let all = which == "all";
    if which == "ipc" || all {
        let rows = crate::ipc_bench::bench_ipc(2000)?;
        for row in rows.as_array().into_iter().flatten() {
            let bytes = row["bytes"].as_u64().unwrap_or(0);
            for t in ["iox", "uds"] {
                let r = &row[t];
                table.push((
                    format!("hop {bytes:>6} B, {}", if t == "iox" { "iceoryx2 " } else { "Unix sock" }),
                    format!(
                        "p50 {:7.1} µs  p99 {:7.1} µs  p99.9 {:7.1} µs  max {:8.1} µs",
                        r["p50_us"].as_f64().unwrap_or(f64::NAN),
                        r["p99_us"].as_f64().unwrap_or(f64::NAN),
                        r["p999_us"].as_f64().unwrap_or(f64::NAN),
                        r["max_us"].as_f64().unwrap_or(f64::NAN)
                    ),
                ));
            }
            let ratio = row["iox"]["p50_us"].as_f64().unwrap_or(f64::NAN) / row["uds"]["p50_us"].as_f64().unwrap_or(f64::NAN);
            table.push((format!("hop {bytes:>6} B, iceoryx2 / socket p50"), format!("{ratio:.2}")));
        }
        report.insert("ipc_hop".into(), rows);
    }
    if which == "viewer" || all {
        let (mut with, mut without) = (Vec::new(), Vec::new());
        for r in 0..repeats {
            without.push(stack_wall(base, &out.join(format!("viewer-none-{r}")), ViewerMode::None, duration)?);
            with.push(stack_wall(base, &out.join(format!("viewer-save-{r}")), ViewerMode::Save, duration)?);
        }
        let (w, wo) = (median(with.clone()), median(without.clone()));
        table.push(("loop wall time, viewer saving (median)".into(), format!("{w:.3} s")));
        table.push(("loop wall time, no viewer (median)".into(), format!("{wo:.3} s")));
        table.push(("viewer overhead (target <= 5%)".into(), format!("{:+.1} %", (w / wo - 1.0) * 100.0)));
        report.insert(
            "viewer".into(),
            serde_json::json!({ "duration_s": duration, "repeats": repeats, "with_viewer_wall_s": with, "without_viewer_wall_s": without,
                "median_with_s": w, "median_without_s": wo, "ratio": w / wo }),
        );
    }
    if which == "single" || all {
        let (mut single, mut multi) = (Vec::new(), Vec::new());
        for r in 0..repeats {
            single.push(in_process_wall(base, &out.join(format!("single-{r}")), duration)?);
            multi.push(stack_wall(base, &out.join(format!("multi-{r}")), ViewerMode::None, duration)?);
        }
        let (s, m) = (median(single.clone()), median(multi.clone()));
        // Per-tick compute of each service and memory of each process, from the last run.
        let last = out.join(format!("multi-{}", repeats - 1));
        let physics = physics_stats(&last)?;
        let estimator = stats::read::<EstimatorServiceStats>(&last)?.unwrap_or_default();
        let planner = stats::read::<PlannerServiceStats>(&last)?.unwrap_or_default();
        let controller = stats::read::<ControllerServiceStats>(&last)?.unwrap_or_default();
        let services: [(&str, f64, Memory); 4] = [
            ("physics", physics.mean_compute_us, physics.memory),
            ("estimator", estimator.run.mean_compute_us, estimator.memory),
            ("planner", planner.run.mean_compute_us, planner.memory),
            ("controller", controller.run.mean_compute_us, controller.memory),
        ];
        let mut per_service = serde_json::Map::new();
        for (service, compute_us, memory) in services {
            table.push((format!("{service}: mean compute per tick, peak / final RSS"), format!("{compute_us:.1} µs, {} / {} KiB", memory.rss_peak_kib, memory.rss_final_kib)));
            per_service.insert(service.into(), serde_json::json!({ "compute_us": compute_us, "rss_peak_kib": memory.rss_peak_kib, "rss_final_kib": memory.rss_final_kib }));
        }
        report.insert("services".into(), serde_json::Value::Object(per_service));
        table.push(("lockstep trot, the same nodes in one process (median)".into(), format!("{s:.3} s, {:.1}x real time", duration / s)));
        table.push(("lockstep trot, four processes over iceoryx2 (median)".into(), format!("{m:.3} s, {:.1}x real time", duration / m)));
        table.push(("multiprocess / single process (target <= 1.5)".into(), format!("{:.2}", m / s)));
        report.insert(
            "single_vs_multi".into(),
            serde_json::json!({ "duration_s": duration, "repeats": repeats, "single_wall_s": single, "multi_wall_s": multi,
                "median_single_s": s, "median_multi_s": m, "ratio": m / s, "single_rtf": duration / s, "multi_rtf": duration / m }),
        );
    }
    if which == "realtime" || all {
        let layout = crate::launch_file::placement(&crate::launch_file::load_launch_file(&base.launch)?);
        for viewer in [ViewerMode::None, ViewerMode::Save] {
            let dir = out.join(format!("realtime-{viewer}"));
            let st = realtime_run(base, &dir, viewer.clone(), realtime_duration)?;
            let l = st.latency_us;
            table.push((
                format!("real time {realtime_duration} s, viewer {viewer} ({layout})"),
                format!(
                    "Sensors→Command p50 {:.0} µs  p99 {:.0} µs  p99.9 {:.0} µs  max {:.0} µs; missed {} of {} ({:.3} %)",
                    l.p50,
                    l.p99,
                    l.p999,
                    l.max,
                    st.missed_ticks,
                    st.ticks,
                    100.0 * st.missed_ticks as f64 / st.ticks.max(1) as f64
                ),
            ));
            let viewer_stats = stats::read::<ViewerStats>(&dir)?;
            if let (ViewerMode::Save, Some(v)) = (&viewer, &viewer_stats) {
                table.push(("  viewer process peak / final RSS".into(), format!("{} / {} KiB", v.memory.rss_peak_kib, v.memory.rss_final_kib)));
            }
            report.insert(format!("realtime_viewer_{viewer}"), serde_json::json!({ "physics": st, "viewer": viewer_stats }));
        }
    }
    if table.is_empty() {
        bail!("unknown benchmark '{which}'; expected ipc, single, viewer, realtime or all");
    }
    let width = table.iter().map(|(k, _)| k.len()).max().unwrap_or(0);
    println!("quadvtc bench ({} cores)", std::thread::available_parallelism().map(|n| n.get()).unwrap_or(0));
    for (k, v) in &table {
        println!("  {k:<width$}  {v}");
    }
    let path: PathBuf = out.join("bench.json");
    std::fs::write(&path, serde_json::to_string_pretty(&serde_json::Value::Object(report))? + "\n")?;
    println!("wrote {}", path.display());
    Ok(())
}
