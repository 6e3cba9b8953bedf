//! `quadvtc bench --only grouping`: one node graph in different groupings of processes, against
//! each other in the same run. Lockstep: the 10-s trot in four processes, two (physics |
//! control) and one, and the nodes stepped by the launcher itself (`run --in-process`), wall
//! times; real time: four against two processes, interleaved, Sensors → Command and misses.
//! The groupings are the launch files beside the benchmarked one: `trot-2proc.toml` and
//! `trot-1proc.toml` (launch/).

use crate::bench_runs::{chain_parts, median, physics_stats, Spread};
use crate::run::{run_once, RunRequest};
use anyhow::{bail, Context, Result};
use quadvtc_shared::data::stats::PhysicsStats;
use quadvtc_shared::run::options::{Clock, ViewerMode};
use std::path::{Path, PathBuf};

/// The launch file of another grouping beside `base`'s (`trot-2proc.toml`, say).
fn beside(base: &RunRequest, name: &str) -> Result<PathBuf> {
    let path = base.launch.parent().unwrap_or(Path::new(".")).join(name);
    if !path.exists() {
        bail!("the grouping benchmark needs {} beside {} (see launch/)", path.display(), base.launch.display());
    }
    Ok(path)
}

fn run(base: &RunRequest, launch: &Path, out: &Path, clock: Clock, duration: f64) -> Result<PhysicsStats> {
    let request = RunRequest {
        launch: launch.to_path_buf(),
        clock: Some(clock),
        duration: Some(duration),
        out: Some(out.to_path_buf()),
        viewer: Some(ViewerMode::None),
        ..base.clone()
    };
    let result = run_once(&request, None, None, None).with_context(|| format!("{}", launch.display()))?;
    if !result.failures.is_empty() {
        bail!("benchmark run {} failed: {}", launch.display(), result.failures.join("; "));
    }
    physics_stats(out)
}

/// How much to run: repeats of each case, simulated seconds of each lockstep and real-time run.
#[derive(Debug, Clone, Copy)]
pub struct GroupingPlan {
    pub repeats: usize,
    pub duration: f64,
    pub realtime_duration: f64,
}

/// See the module documentation: adds its rows through `row`, its runs into `raw`.
pub fn bench_grouping(
    base: &RunRequest,
    out: &Path,
    plan: GroupingPlan,
    layout: &str,
    row: &mut dyn FnMut(String, &str, String, serde_json::Value),
    raw: &mut serde_json::Map<String, serde_json::Value>,
) -> Result<()> {
    let GroupingPlan { repeats, duration, realtime_duration } = plan;
    let repeats = repeats.max(1);
    let (two, one) = (beside(base, "trot-2proc.toml")?, beside(base, "trot-1proc.toml")?);
    let (mut four_l, mut two_l, mut one_l, mut inproc) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for r in 0..repeats {
        four_l.push(run(base, &base.launch, &out.join(format!("grouping-4-{r}")), Clock::Lockstep, duration)?);
        two_l.push(run(base, &two, &out.join(format!("grouping-2-{r}")), Clock::Lockstep, duration)?);
        one_l.push(run(base, &one, &out.join(format!("grouping-1-{r}")), Clock::Lockstep, duration)?);
        let dir = out.join(format!("grouping-in-process-{r}"));
        let request = RunRequest {
            duration: Some(duration),
            out: Some(dir.clone()),
            viewer: Some(ViewerMode::None),
            ..base.clone()
        };
        crate::in_process::run_in_process(&request)?;
        inproc.push(physics_stats(&dir)?);
    }
    let wall = |v: &[PhysicsStats]| Spread::of(&v.iter().map(|s| s.wall_s).collect::<Vec<_>>());
    let cases = [
        ("four processes", &four_l),
        ("two processes (physics | control)", &two_l),
        ("one process (launch file)", &one_l),
        ("in the launcher (run --in-process)", &inproc),
    ];
    for (name, runs) in cases {
        let w = wall(runs);
        row(
            format!("lockstep {duration} s trot, {name}: loop wall time"),
            layout,
            format!("{}, {:.1}x real time", w.text(3, "s"), duration / w.median),
            serde_json::json!({ "wall_s": w }),
        );
    }
    let ratio = wall(&two_l).median / wall(&inproc).median;
    row(
        "two processes / in the launcher, medians (target <= 1.25)".into(),
        layout,
        format!("{ratio:.2}"),
        serde_json::json!({ "ratio": ratio }),
    );
    let ratio4 = wall(&four_l).median / wall(&two_l).median;
    row("four / two processes, medians".into(), layout, format!("{ratio4:.2}"), serde_json::json!({ "ratio": ratio4 }));

    // Real time, interleaved: the host's drift hits both alike.
    let (mut four_r, mut two_r) = (Vec::new(), Vec::new());
    for r in 0..repeats {
        let four_dir = out.join(format!("grouping-rt-4-{r}"));
        four_r.push(run(base, &base.launch, &four_dir, Clock::Realtime, realtime_duration)?);
        two_r.push(run(base, &two, &out.join(format!("grouping-rt-2-{r}")), Clock::Realtime, realtime_duration)?);
    }
    let f =
        |runs: &[PhysicsStats], g: &dyn Fn(&PhysicsStats) -> f64| Spread::of(&runs.iter().map(g).collect::<Vec<_>>());
    for (name, runs) in [("four processes", &four_r), ("two processes", &two_r)] {
        let (p50, p99) = (f(runs, &|s| s.latency_us.p50), f(runs, &|s| s.latency_us.p99));
        let misses: u64 = runs.iter().map(|s| s.missed_ticks).sum();
        let (text, parts) = chain_parts(runs);
        row(
            format!("real time {realtime_duration} s, {name}: Sensors -> Command"),
            layout,
            format!("p50 {}, p99 {}; misses {misses} in all runs; parts {text}", p50.text(0, "µs"), p99.text(0, "µs")),
            serde_json::json!({ "p50_us": p50, "p99_us": p99, "missed_ticks": misses, "parts": parts }),
        );
    }
    // Each pair of runs side by side, then the median of the pairs' ratios.
    let ratios: Vec<f64> = four_r.iter().zip(&two_r).map(|(a, b)| b.latency_us.p50 / a.latency_us.p50).collect();
    let (m4, m2): (u64, u64) =
        (four_r.iter().map(|s| s.missed_ticks).sum(), two_r.iter().map(|s| s.missed_ticks).sum());
    row(
        "two / four processes, real-time p50 (median of pairs; target <= 0.6, no more misses)".into(),
        layout,
        format!(
            "{:.2} (pairs {:?}); misses {m2} against {m4}",
            median(ratios.clone()),
            ratios.iter().map(|r| (r * 100.0).round() / 100.0).collect::<Vec<_>>()
        ),
        serde_json::json!({ "ratio": median(ratios.clone()), "pairs": ratios, "misses_two": m2, "misses_four": m4 }),
    );
    raw.insert(
        "grouping".into(),
        serde_json::json!({ "lockstep": { "four": four_l, "two": two_l, "one": one_l, "in_process": inproc }, "realtime": { "four": four_r, "two": two_r } }),
    );
    Ok(())
}
