//! `quadvtc bench`: measurements of the stack, every case repeated, each row naming where its
//! processes ran, ratios taken between cases of the same run (machines are shared and noisy;
//! absolute figures travel badly).
//!
//! - `ipc`: one hop, publisher → subscriber in another process woken by an event, 64 B to
//!   64 KiB, iceoryx2 against a Unix domain socket, with ping and pong on the same core and on
//!   different cores (see `ipc_bench`);
//! - `single`: the 10-s lockstep trot, four processes against the same nodes stepped in one
//!   process (`quadvtc run --in-process`); with them the whole tick (Sensors sent → Command
//!   received) and the physics step alone;
//! - `grouping`: the same nodes in four, two and one processes ([`crate::bench_grouping`]);
//! - `viewer`: the lockstep trot with the viewer saving a recording against without a viewer;
//! - `record`: the lockstep trot with the control path recorded (`RUN_DIR/record/`) against not,
//!   also over each run's own physics-step time, and a recorded and an unrecorded in-process
//!   stack by turns in one thread ([`crate::bench_record`]);
//! - `realtime`: the 1 kHz real-time stack, Sensors → Command latency, deadline misses and
//!   safe-mode episodes, with and without the viewer;
//! - `bridge`: the real-time stack with the network bridge against without, and the loopback
//!   round trip from a command sent through zenoh to the set-point that carries it, seen back
//!   through the bridge.
//!
//! Each case runs `repeats` times, interleaved with the case it is compared with; a row gives
//! min / median / max over the repeats and the spread ((max − min) / median). `bench.json` holds
//! every value and the machine (CPUs, model, kernel).

use crate::bench_runs::{chain_parts, in_process_run, median, physics_stats, stack_run, Spread};
use crate::launch_file::{launcher_cpus, load_launch_file, placement};
use crate::run::RunRequest;
use anyhow::{bail, Result};
use quadvtc_shared::data::stats::{
    self, ControllerServiceStats, EstimatorServiceStats, Memory, PhysicsStats, PlannerServiceStats, ViewerStats,
};
use quadvtc_shared::run::options::{Role, ViewerMode};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// A row of the table: the case, where it ran, its figures.
#[derive(Debug, Clone, Serialize)]
struct Row {
    case: String,
    layout: String,
    text: String,
    figures: serde_json::Value,
}

/// The machine, as `bench.json` records it.
#[derive(Debug, Clone, Serialize)]
struct Machine {
    nproc: usize,
    /// The CPUs this process may run on.
    cpus: String,
    cpu_model: String,
    kernel: String,
}

fn machine() -> Machine {
    let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let cpu_model = cpuinfo
        .lines()
        .find_map(|l| l.strip_prefix("model name").and_then(|r| r.split_once(':')).map(|(_, m)| m.trim().to_string()))
        .unwrap_or_else(|| "unknown".into());
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease")
        .map(|k| format!("Linux {}", k.trim()))
        .unwrap_or_else(|_| "unknown".into());
    Machine {
        nproc: std::thread::available_parallelism().map(|n| n.get()).unwrap_or(0),
        cpus: crate::launch_file::cpu_list(&launcher_cpus()),
        cpu_model,
        kernel,
    }
}

/// A run's wall time over the time its physics steps took (`ticks` x mean step): the run in
/// units of the host's speed during it.
fn wall_per_physics_step(stats: &PhysicsStats) -> f64 {
    stats.wall_s / (stats.mean_compute_us * 1e-6 * stats.ticks.max(1) as f64)
}

fn realtime_run(base: &RunRequest, out: &Path, viewer: ViewerMode, duration: f64) -> Result<PhysicsStats> {
    crate::bench_runs::bridged_realtime_run(base, out, viewer, duration, None)
}

/// What to measure and how much.
#[derive(Debug, Clone)]
pub struct BenchPlan {
    /// ipc, single, grouping, viewer, record, realtime, bridge or all.
    pub which: String,
    pub repeats: usize,
    /// Simulated seconds of each lockstep run.
    pub duration: f64,
    /// Simulated seconds of each real-time run.
    pub realtime_duration: f64,
    /// Measured round trips per hop case.
    pub hop_rounds: usize,
    /// An earlier run to set each figure beside (`--against`).
    pub against: Option<crate::bench_against::Earlier>,
}

/// Run the benchmarks of `plan` on `base`'s launch file; print the table and write
/// `out/bench.json`.
/// The first CPU the physics process is pinned to, else the launcher's first.
fn chain_cpu(launch: &crate::launch_file::LaunchFile) -> usize {
    launch
        .process
        .iter()
        .find(|p| p.nodes.contains(&Role::Physics))
        .and_then(|p| p.cpus.first().copied())
        .unwrap_or_else(|| launcher_cpus()[0])
}

pub fn bench(base: &RunRequest, out: &Path, plan: &BenchPlan) -> Result<()> {
    std::fs::create_dir_all(out)?;
    let which = plan.which.as_str();
    if !["ipc", "single", "engines", "grouping", "viewer", "record", "realtime", "bridge", "all"].contains(&which) {
        bail!(
            "unknown benchmark '{which}'; expected ipc, single, engines, grouping, viewer, record, realtime, bridge or all"
        );
    }
    let all = which == "all";
    let repeats = plan.repeats.max(1);
    let layout = placement(&load_launch_file(&base.launch)?);
    let mut rows: Vec<Row> = Vec::new();
    let mut raw = serde_json::Map::new();
    let mut row = |case: String, layout: &str, text: String, figures: serde_json::Value| {
        rows.push(Row { case, layout: layout.to_string(), text, figures })
    };

    if which == "ipc" || all {
        let cpus = launcher_cpus();
        let mut layouts = vec![crate::ipc_bench::HopLayout { ping_cpu: cpus[0], pong_cpu: cpus[0] }];
        if let Some(&other) = cpus.get(1) {
            layouts.push(crate::ipc_bench::HopLayout { ping_cpu: cpus[0], pong_cpu: other });
        }
        let cases = crate::ipc_bench::bench_ipc(plan.hop_rounds, repeats, &layouts)?;
        for case in &cases {
            let (p50, p99) = (Spread::of(&case.p50_us), Spread::of(&case.p99_us));
            row(
                format!("hop {:>5} B, {}", case.bytes, case.transport),
                &case.layout,
                format!("p50 {}, p99 {}", p50.text(1, "µs"), p99.text(1, "µs")),
                serde_json::json!({ "p50_us": p50, "p99_us": p99, "rounds": case.rounds }),
            );
        }
        // Each size's cases in ipc_bench::TRANSPORTS order: iceoryx2, its doorbell, the socket.
        for three in cases.chunks(crate::ipc_bench::TRANSPORTS.len()) {
            let p50 = |k: usize| median(three[k].p50_us.clone());
            for (name, ratio) in [("iceoryx2 / socket", p50(0) / p50(2)), ("doorbell / iceoryx2", p50(1) / p50(0))] {
                row(
                    format!("hop {:>5} B, {name} p50", three[0].bytes),
                    &three[0].layout,
                    format!("{ratio:.2}"),
                    serde_json::json!({ "ratio": ratio }),
                );
            }
        }
        raw.insert("ipc_hop".into(), serde_json::to_value(&cases)?);
    }
    if which == "single" || all {
        let (mut single, mut multi) = (Vec::new(), Vec::new());
        for r in 0..repeats {
            single.push(in_process_run(base, &out.join(format!("single-{r}")), plan.duration)?);
            multi.push(stack_run(base, &out.join(format!("multi-{r}")), ViewerMode::None, plan.duration)?);
        }
        let wall = |v: &[PhysicsStats]| Spread::of(&v.iter().map(|s| s.wall_s).collect::<Vec<_>>());
        let (s, m) = (wall(&single), wall(&multi));
        let rtf = |w: &Spread| plan.duration / w.median;
        row(
            format!("lockstep {} s trot, four processes: loop wall time", plan.duration),
            &layout,
            format!("{}, {:.1}x real time", m.text(3, "s"), rtf(&m)),
            serde_json::json!({ "wall_s": m }),
        );
        row(
            format!("lockstep {} s trot, the same nodes in one process", plan.duration),
            "one process, the launcher's CPUs",
            format!("{}, {:.1}x real time", s.text(3, "s"), rtf(&s)),
            serde_json::json!({ "wall_s": s }),
        );
        let ratio = m.median / s.median;
        row(
            "four processes / one process, medians (target <= 1.15)".into(),
            &layout,
            format!("{ratio:.2}"),
            serde_json::json!({ "ratio": ratio }),
        );
        let tick_p50 = Spread::of(&multi.iter().map(|s| s.latency_us.p50).collect::<Vec<_>>());
        let tick_p99 = Spread::of(&multi.iter().map(|s| s.latency_us.p99).collect::<Vec<_>>());
        row(
            "whole tick, Sensors sent -> Command received (lockstep)".into(),
            &layout,
            format!("p50 {}, p99 {}", tick_p50.text(1, "µs"), tick_p99.text(1, "µs")),
            serde_json::json!({ "p50_us": tick_p50, "p99_us": tick_p99 }),
        );
        let (text, figures) = chain_parts(&multi);
        row("  where it goes: p50 of each part, µs (medians over repeats)".into(), &layout, text, figures);
        let step = Spread::of(&single.iter().map(|s| s.mean_compute_us).collect::<Vec<_>>());
        let iterations = crate::launch_file::resolve_config(base).map(|c| c.physics.solver_iterations).unwrap_or(0);
        row(
            format!("physics step alone (rapier, {iterations} solver iterations), mean"),
            "one process, the launcher's CPUs",
            step.text(1, "µs"),
            serde_json::json!({ "step_us": step, "solver_iterations": iterations }),
        );
        // Per-tick compute of each service and memory of each process, medians over the
        // repeats: one run's figure is as slow or as fast as that run.
        // (service, compute per tick µs, peak RSS KiB, final RSS KiB), one entry per repeat.
        type ServiceFigures = (&'static str, Vec<f64>, Vec<f64>, Vec<f64>);
        let mut per_service: [ServiceFigures; 4] =
            ["physics", "estimator", "planner", "controller"].map(|name| (name, Vec::new(), Vec::new(), Vec::new()));
        for r in 0..repeats {
            let dir = out.join(format!("multi-{r}"));
            let physics = physics_stats(&dir)?;
            let estimator = stats::read::<EstimatorServiceStats>(&dir)?.unwrap_or_default();
            let planner = stats::read::<PlannerServiceStats>(&dir)?.unwrap_or_default();
            let controller = stats::read::<ControllerServiceStats>(&dir)?.unwrap_or_default();
            let measured: [(f64, Memory); 4] = [
                (physics.mean_compute_us, physics.memory),
                (estimator.run.mean_compute_us, estimator.memory),
                (planner.run.mean_compute_us, planner.memory),
                (controller.run.mean_compute_us, controller.memory),
            ];
            for ((_, compute, peak, last), (compute_us, memory)) in per_service.iter_mut().zip(measured) {
                compute.push(compute_us);
                peak.push(memory.rss_peak_kib as f64);
                last.push(memory.rss_final_kib as f64);
            }
        }
        for (service, compute, peak, last) in per_service {
            let (compute, peak, last) = (Spread::of(&compute), Spread::of(&peak), Spread::of(&last));
            row(
                format!("  {service}: mean compute per tick, peak / final RSS (medians over repeats)"),
                &layout,
                format!("{}, {:.0} / {:.0} KiB", compute.text(1, "µs"), peak.median, last.median),
                serde_json::json!({ "compute_us": compute, "rss_peak_kib": peak.median, "rss_final_kib": last.median }),
            );
        }
        raw.insert(
            "single_vs_multi".into(),
            serde_json::json!({ "duration_s": plan.duration, "single": single, "multi": multi }),
        );
    }
    if which == "engines" || all {
        let engines = crate::bench_engines::bench_engines(base, out, repeats, plan.duration)?;
        for e in &engines.rows {
            row(e.case.clone(), &e.layout, e.text.clone(), e.figures.clone());
        }
        raw.insert("engines".into(), engines.raw);
    }
    if which == "grouping" || all {
        let sizes = crate::bench_grouping::GroupingPlan {
            repeats,
            duration: plan.duration,
            realtime_duration: plan.realtime_duration,
        };
        crate::bench_grouping::bench_grouping(base, out, sizes, &layout, &mut row, &mut raw)?;
    }
    if which == "viewer" || all {
        let (mut with, mut without) = (Vec::new(), Vec::new());
        for r in 0..repeats {
            without
                .push(stack_run(base, &out.join(format!("viewer-none-{r}")), ViewerMode::None, plan.duration)?.wall_s);
            with.push(stack_run(base, &out.join(format!("viewer-save-{r}")), ViewerMode::Save, plan.duration)?.wall_s);
        }
        let (w, wo) = (Spread::of(&with), Spread::of(&without));
        row(
            "lockstep loop wall time, viewer saving".into(),
            &layout,
            w.text(3, "s"),
            serde_json::json!({ "wall_s": w }),
        );
        row("lockstep loop wall time, no viewer".into(), &layout, wo.text(3, "s"), serde_json::json!({ "wall_s": wo }));
        let overhead = (w.median / wo.median - 1.0) * 100.0;
        row(
            "viewer overhead, medians (target <= 5 %)".into(),
            &layout,
            format!("{overhead:+.1} %"),
            serde_json::json!({ "ratio": w.median / wo.median }),
        );
    }
    if which == "record" || all {
        // Interleaved, the recording off then on: the machine's drift hits both alike.
        let (mut on, mut off) = (Vec::new(), Vec::new());
        for r in 0..repeats {
            let base_off = RunRequest { record: Some(false), ..base.clone() };
            off.push(stack_run(&base_off, &out.join(format!("record-off-{r}")), ViewerMode::None, plan.duration)?);
            let base_on = RunRequest { record: Some(true), ..base.clone() };
            on.push(stack_run(&base_on, &out.join(format!("record-on-{r}")), ViewerMode::None, plan.duration)?);
        }
        let wall = |runs: &[PhysicsStats]| Spread::of(&runs.iter().map(|s| s.wall_s).collect::<Vec<_>>());
        let (w, wo) = (wall(&on), wall(&off));
        row(
            "lockstep loop wall time, control path recorded".into(),
            &layout,
            w.text(3, "s"),
            serde_json::json!({ "wall_s": w }),
        );
        row(
            "lockstep loop wall time, not recorded".into(),
            &layout,
            wo.text(3, "s"),
            serde_json::json!({ "wall_s": wo }),
        );
        let overhead = (w.median / wo.median - 1.0) * 100.0;
        row(
            "recording overhead, medians of wall times".into(),
            &layout,
            format!("{overhead:+.1} %"),
            serde_json::json!({ "ratio": w.median / wo.median }),
        );
        // The host's speed moves from run to run (the same run took 1.8 s and 3.1 s a minute
        // apart on a shared VM, its physics step 149 µs and 215 µs): each run's wall time over the
        // time its own physics steps took, which the recording does not touch (physics times
        // the step alone), takes the host's speed out.
        let per_step = |runs: &[PhysicsStats]| Spread::of(&runs.iter().map(wall_per_physics_step).collect::<Vec<_>>());
        let (n, no) = (per_step(&on), per_step(&off));
        row(
            "  wall time per physics-step time, recorded".into(),
            &layout,
            n.text(3, "x"),
            serde_json::json!({ "ratio": n }),
        );
        row(
            "  wall time per physics-step time, not recorded".into(),
            &layout,
            no.text(3, "x"),
            serde_json::json!({ "ratio": no }),
        );
        let overhead = (n.median / no.median - 1.0) * 100.0;
        row(
            "recording overhead, host speed taken out (target <= 3 %)".into(),
            &layout,
            format!("{overhead:+.1} %"),
            serde_json::json!({ "ratio": n.median / no.median }),
        );
        // The same cost in one thread, a recorded and an unrecorded stack by turns.
        let resolved = crate::launch_file::resolve(base, None, Some(out.join("record-interleaved")), "")?;
        let cpu = chain_cpu(&resolved.launch);
        let mut runs = Vec::new();
        for r in 0..repeats {
            let dir = out.join("record-interleaved").join(format!("run-{r}"));
            runs.push(crate::bench_record::run(
                &resolved.robot,
                &resolved.config,
                resolved.controller,
                plan.duration,
                cpu,
                &dir,
            )?);
        }
        let o = Spread::of(&runs.iter().map(|r| r.overhead_pct()).collect::<Vec<_>>());
        row(
            format!(
                "recording overhead in one thread, blocks of {} ticks by turns (median of pairs)",
                crate::bench_record::BLOCK_TICKS
            ),
            &format!("one thread on CPU {cpu}"),
            // Not `Spread::text`: a spread relative to a median near 0 % says nothing.
            format!("{:+.1} / {:+.1} / {:+.1} %", o.min, o.median, o.max),
            serde_json::json!({ "overhead_pct": o }),
        );
        raw.insert("record_interleaved".into(), serde_json::to_value(&runs)?);
    }
    if which == "realtime" || all {
        // The floor first, with nothing else running: the chain's CPU asleep and busy at 1 kHz.
        let cpu = chain_cpu(&load_launch_file(&base.launch)?);
        let floors: Vec<_> = (0..repeats)
            .map(|_| crate::timer_floor::probe(cpu, (plan.realtime_duration / 2.0).min(15.0)))
            .collect::<Result<_>>()?;
        let f =
            |g: &dyn Fn(&crate::timer_floor::TimerFloor) -> f64| Spread::of(&floors.iter().map(g).collect::<Vec<_>>());
        let (p50, p99, max, gap) = (
            f(&|x| x.wake_late_us.p50),
            f(&|x| x.wake_late_us.p99),
            f(&|x| x.wake_late_us.max),
            f(&|x| x.busy_max_gap_us),
        );
        row(
            format!(
                "machine floor, no stack: a bare 1-kHz sleep loop woke late / busy loop's longest gap ({:.0} s each)",
                floors[0].seconds
            ),
            &format!("CPU {cpu}"),
            format!(
                "p50 {}, p99 {}, max {}; gap {}",
                p50.text(0, "µs"),
                p99.text(0, "µs"),
                max.text(0, "µs"),
                gap.text(0, "µs")
            ),
            serde_json::json!({ "wake_late_p50_us": p50, "wake_late_p99_us": p99, "wake_late_max_us": max, "busy_max_gap_us": gap }),
        );
        raw.insert("timer_floor".into(), serde_json::to_value(&floors)?);
        for viewer in [ViewerMode::None, ViewerMode::Save] {
            let mut runs = Vec::new();
            for r in 0..repeats {
                runs.push(realtime_run(
                    base,
                    &out.join(format!("realtime-{viewer}-{r}")),
                    viewer.clone(),
                    plan.realtime_duration,
                )?);
            }
            let f = |g: &dyn Fn(&PhysicsStats) -> f64| Spread::of(&runs.iter().map(g).collect::<Vec<_>>());
            let (p50, p99, misses) = (
                f(&|s| s.latency_us.p50),
                f(&|s| s.latency_us.p99),
                f(&|s| 100.0 * s.missed_ticks as f64 / s.ticks.max(1) as f64),
            );
            let safe: u64 = runs.iter().map(|s| s.drives.safe_episodes).sum();
            row(
                format!("real time {} s, viewer {viewer}: Sensors -> Command", plan.realtime_duration),
                &layout,
                format!(
                    "p50 {}, p99 {}; misses {}; physics safe-mode episodes {safe}",
                    p50.text(0, "µs"),
                    p99.text(0, "µs"),
                    misses.text(3, "%")
                ),
                serde_json::json!({ "p50_us": p50, "p99_us": p99, "missed_pct": misses, "safe_episodes": safe }),
            );
            let (text, figures) = chain_parts(&runs);
            row("  where it goes: p50 of each part, µs (medians over repeats)".into(), &layout, text, figures);
            let (late_p50, late_p99, late_max) =
                (f(&|s| s.wake_late_us.p50), f(&|s| s.wake_late_us.p99), f(&|s| s.wake_late_us.max));
            row(
                "  physics woke late for its tick (the machine's timer floor)".into(),
                &layout,
                format!(
                    "p50 {}, p99 {}, max {}",
                    late_p50.text(0, "µs"),
                    late_p99.text(0, "µs"),
                    late_max.text(0, "µs")
                ),
                serde_json::json!({ "p50_us": late_p50, "p99_us": late_p99, "max_us": late_max }),
            );
            let last = out.join(format!("realtime-{viewer}-{}", repeats - 1));
            if let (ViewerMode::Save, Some(v)) = (&viewer, stats::read::<ViewerStats>(&last)?) {
                row(
                    "  viewer process peak / final RSS (last run)".into(),
                    &layout,
                    format!("{} / {} KiB", v.memory.rss_peak_kib, v.memory.rss_final_kib),
                    serde_json::json!({ "rss_peak_kib": v.memory.rss_peak_kib }),
                );
            }
            raw.insert(format!("realtime_viewer_{viewer}"), serde_json::to_value(&runs)?);
        }
    }
    if which == "bridge" || all {
        crate::bench_bridge::bench_bridge(base, out, repeats, plan.realtime_duration, &layout, &mut row, &mut raw)?;
    }

    let m = machine();
    println!(
        "quadvtc bench: {} CPUs ({}), {}; {repeats} repeat(s) per case, min / median / max",
        m.nproc, m.cpu_model, m.kernel
    );
    let (cw, lw) = (
        rows.iter().map(|r| r.case.chars().count()).max().unwrap_or(0),
        rows.iter().map(|r| r.layout.chars().count()).max().unwrap_or(0),
    );
    for r in &rows {
        println!("  {:<cw$}  {:<lw$}  {}", r.case, r.layout, r.text);
    }
    let mut report = serde_json::json!({ "machine": m, "repeats": repeats, "launch": base.launch, "placement": layout, "rows": rows, "runs": raw });
    if let Some(earlier) = &plan.against {
        let changes =
            crate::bench_against::compare(report["rows"].as_array().map(Vec::as_slice).unwrap_or(&[]), earlier);
        crate::bench_against::print(&changes, earlier, &m.cpu_model);
        report["against"] = serde_json::json!({ "file": earlier.file, "holds_within_pct": crate::bench_against::HOLDS_WITHIN_PCT, "resolution_us": crate::bench_against::RESOLUTION_US, "figures": changes });
    }
    let path: PathBuf = out.join("bench.json");
    std::fs::write(&path, serde_json::to_string_pretty(&report)? + "\n")?;
    println!("wrote {}", path.display());
    Ok(())
}
