//! `quadvtc bench`: measurements of the stack, as ratios taken in the same run on the same
//! machine (machines are shared and noisy; absolute figures travel badly).
//!
//! - `viewer`: the 10-s lockstep trot with the viewer saving a recording against without a viewer;
//! - `single`: the four-process lockstep trot against the same library code stepped in one
//!   process with no IPC (`quadvtc_physics::single_process`).
//!
//! Each case runs `repeats` times, interleaved, and the median wall time is compared.

use crate::run::{run_once, RunRequest};
use anyhow::{bail, Result};
use quadvtc_shared::config::Config;
use quadvtc_shared::planner::ControlMode;
use quadvtc_shared::robot::RobotModel;
use std::path::{Path, PathBuf};
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    if v.is_empty() {
        return f64::NAN;
    }
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}

fn stack_wall(launch: &Path, out: &Path, viewer: &str, duration: f64) -> Result<(f64, f64)> {
    let request = RunRequest {
        launch: launch.to_path_buf(),
        controller: None,
        clock: None,
        duration: Some(duration),
        out: Some(out.to_path_buf()),
        viewer: Some(viewer.to_string()),
    };
    let result = run_once(&request, None, None, None)?;
    if !result.failures.is_empty() {
        bail!("benchmark run failed: {}", result.failures.join("; "));
    }
    // The loop's own time: physics from its first to its last tick (start-up excluded).
    let physics: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("physics.stats.json"))?)?;
    Ok((physics["wall_s"].as_f64().unwrap_or(f64::NAN), result.summary["wall_s"].as_f64().unwrap_or(f64::NAN)))
}

/// Run the benchmarks named in `which` (`viewer`, `single`, or `all`).
pub fn bench(launch: &Path, config_path: &Path, out: &Path, which: &str, repeats: usize, duration: f64) -> Result<()> {
    std::fs::create_dir_all(out)?;
    let mut report = serde_json::Map::new();
    let mut table: Vec<(String, String)> = Vec::new();
    let repeats = repeats.max(1);
    if which == "viewer" || which == "all" {
        let (mut with, mut without) = (Vec::new(), Vec::new());
        for r in 0..repeats {
            without.push(stack_wall(launch, &out.join(format!("viewer-none-{r}")), "none", duration)?.0);
            with.push(stack_wall(launch, &out.join(format!("viewer-save-{r}")), "save", duration)?.0);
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
    if which == "single" || which == "all" {
        let mut config = Config::load(config_path)?;
        config.duration = duration;
        let robot = RobotModel::from_urdf_file(&config.urdf)?;
        let (mut single, mut multi) = (Vec::new(), Vec::new());
        for r in 0..repeats {
            let start = Instant::now();
            quadvtc_physics::single_process::run(&robot, &config, ControlMode::Vtc)?;
            single.push(start.elapsed().as_secs_f64());
            multi.push(stack_wall(launch, &out.join(format!("multi-{r}")), "none", duration)?.0);
        }
        let (s, m) = (median(single.clone()), median(multi.clone()));
        table.push(("lockstep trot, one process, no IPC (median)".into(), format!("{s:.3} s, {:.1}x real time", duration / s)));
        table.push(("lockstep trot, four processes over iceoryx2 (median)".into(), format!("{m:.3} s, {:.1}x real time", duration / m)));
        table.push(("multiprocess / single process (target <= 1.5)".into(), format!("{:.2}", m / s)));
        report.insert(
            "single_vs_multi".into(),
            serde_json::json!({ "duration_s": duration, "repeats": repeats, "single_wall_s": single, "multi_wall_s": multi,
                "median_single_s": s, "median_multi_s": m, "ratio": m / s, "single_rtf": duration / s, "multi_rtf": duration / m }),
        );
    }
    if table.is_empty() {
        bail!("unknown benchmark '{which}'; expected viewer, single or all");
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
