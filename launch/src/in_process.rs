//! `quadvtc run --in-process`: the stack's nodes stepped in one process, in lockstep
//! ([`quadvtc_physics::in_process`]), writing what a four-process run writes into its run
//! directory: `truth.csv` (byte for byte the same), `estimate.csv`, the nodes' stats and
//! `summary.json`. No viewer, no faults: those are processes and process-level events.

use crate::run::{controller_name, load_launch_file, parse_clock, parse_controller, summarise, timestamp, RunRequest, RunResult};
use anyhow::{bail, Context, Result};
use quadvtc_ipc::{Clock, ControllerKind};
use quadvtc_physics::in_process::InProcessStack;
use quadvtc_physics::truth_log::TruthLog;
use quadvtc_shared::config::Config;
use quadvtc_shared::logs::EstimateRecord;
use quadvtc_shared::robot::RobotModel;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

pub fn run_in_process(request: &RunRequest) -> Result<RunResult> {
    let launch = load_launch_file(&request.launch)?;
    let config_path = request.launch.parent().unwrap_or(Path::new(".")).join(&launch.config);
    let config = Config::load(&config_path)?;
    let robot = RobotModel::from_urdf_file(&config.urdf)?;
    let clock = match request.clock {
        Some(c) => c,
        None => parse_clock(&launch.clock, &request.launch)?,
    };
    if clock != Clock::Lockstep {
        bail!("--in-process steps the nodes one after the other: it runs the lockstep clock only (got {clock}; pass --clock lockstep)");
    }
    if !launch.fault.is_empty() {
        bail!("{}: faults act on processes; --in-process runs none (remove the [[fault]] tables or run the four processes)", request.launch.display());
    }
    let controller = match request.controller {
        Some(c) => c,
        None => parse_controller(&launch.controller, &request.launch)?,
    };
    let duration = request.duration.or(launch.duration_s).unwrap_or(config.duration);
    if !(duration.is_finite() && duration > 0.0 && duration <= 3600.0) {
        bail!("--duration {duration} is outside the allowed range (0, 3600] s");
    }
    let viewer = request.viewer.clone().unwrap_or_else(|| launch.viewer.clone());
    if viewer != "none" {
        eprintln!("quadvtc run: --in-process has no viewer (it is a process of its own): no recording for viewer mode '{viewer}'");
    }
    let dir = request.out.clone().unwrap_or_else(|| PathBuf::from("runs").join(format!("{}-{}-in-process", timestamp(), controller_name(controller))));
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create the run directory {}", dir.display()))?;

    let mode = match controller {
        ControllerKind::Vtc => quadvtc_shared::planner::ControlMode::Vtc,
        ControllerKind::Olc => quadvtc_shared::planner::ControlMode::Olc,
    };
    let mut stack = InProcessStack::new(&robot, &config, mode)?;
    let mut truth_log = TruthLog::create(&dir.join("truth.csv"))?;
    let estimate_path = dir.join("estimate.csv");
    let mut estimate_log = std::io::BufWriter::new(std::fs::File::create(&estimate_path).with_context(|| format!("cannot create {}", estimate_path.display()))?);
    EstimateRecord::write_header(&mut estimate_log)?;
    // As physics counts them.
    let ticks = (duration / (1.0 / config.control_rate)).round() as u64;
    let start = Instant::now();
    for _ in 0..ticks {
        let t = stack.step()?;
        truth_log.write(t.tick, &t.truth)?;
        t.estimate.record().write_row(&mut estimate_log)?;
    }
    truth_log.finish()?;
    estimate_log.flush().with_context(|| format!("cannot write {}", estimate_path.display()))?;
    let wall_s = start.elapsed().as_secs_f64();

    // Each node's typed stats beside what the process would add, as the services write them.
    let write = |name: &str, mut all: serde_json::Value, node: serde_json::Value| -> Result<()> {
        if let (Some(all), serde_json::Value::Object(node)) = (all.as_object_mut(), node) {
            all.extend(node);
        }
        let path = dir.join(format!("{name}.stats.json"));
        std::fs::write(&path, serde_json::to_string_pretty(&all)? + "\n").with_context(|| format!("cannot write {}", path.display()))
    };
    write("physics", serde_json::json!({ "service": "physics", "in_process": true, "ticks": ticks, "wall_s": wall_s }), serde_json::to_value(stack.drives.stats())?)?;
    write("estimator", serde_json::json!({ "service": "estimator", "in_process": true }), serde_json::to_value(stack.estimator.stats())?)?;
    write("planner", serde_json::json!({ "service": "planner", "in_process": true }), serde_json::to_value(stack.planner.stats())?)?;
    write("controller", serde_json::json!({ "service": "controller", "in_process": true }), serde_json::to_value(stack.controller.stats())?)?;
    let mut summary = summarise(&dir, &config, &robot, controller, Clock::Lockstep, duration, wall_s, &[])?;
    if let Some(s) = summary.as_object_mut() {
        s.insert("in_process".into(), serde_json::json!(true));
    }
    std::fs::write(dir.join("summary.json"), serde_json::to_string_pretty(&summary)? + "\n").with_context(|| format!("cannot write {}", dir.join("summary.json").display()))?;
    Ok(RunResult { dir, run_id: "in-process".into(), resources_removed: Vec::new(), resources_left: Vec::new(), summary, failures: Vec::new() })
}
