//! `quadvtc run --in-process`: the stack's nodes stepped in one process, in lockstep
//! ([`quadvtc_physics::in_process`]), writing what a four-process run writes into its run
//! directory: `truth.csv` (byte for byte the same), `estimate.csv`, the nodes' stats and
//! `summary.json`. No viewer, no faults: those are processes and process-level events.

use crate::launch_file::{resolve, ResolvedRun};
use crate::run::{RunRequest, RunResult};
use crate::summary::{summarise, RunFacts};
use anyhow::{bail, Context, Result};
use quadvtc_physics::in_process::InProcessStack;
use quadvtc_physics::truth_log::TruthLog;
use quadvtc_shared::data::logs::open_estimate_log;
use quadvtc_shared::data::record::ControlPathRecorder;
use quadvtc_shared::data::stats::{
    self, ControllerServiceStats, EstimatorServiceStats, PhysicsStats, PlannerServiceStats, ServiceRun,
};
use quadvtc_shared::run::options::{Clock, ViewerMode};
use quadvtc_shared::run::params::{self, Tunable};
use std::time::Instant;

pub fn run_in_process(request: &RunRequest) -> Result<RunResult> {
    let ResolvedRun { launch, config, sources, robot, clock, controller, duration, viewer, dir, params, .. } =
        resolve(request, None, None, "-in-process")?;
    if clock != Clock::Lockstep {
        bail!("--in-process steps the nodes one after the other: it runs the lockstep clock only (got {clock}; pass --clock lockstep)");
    }
    if !launch.fault.is_empty() {
        bail!("{}: faults act on processes; --in-process runs none (remove the [[fault]] tables or run the four processes)", request.launch.display());
    }
    if viewer != ViewerMode::None {
        eprintln!("quadvtc run: --in-process has no viewer (it is a process of its own): no recording for viewer mode '{viewer}'");
    }

    let mut stack = InProcessStack::new(&robot, &config, controller)?;
    stack.pushes.log_to(&dir.join("pushes.csv"));
    stack.planner.set_script(
        quadvtc_shared::control::command::check_script(&launch.command)
            .map_err(|e| anyhow::anyhow!("{}: {e}", request.launch.display()))?,
    );
    stack.estimator.set_param_script(&params);
    stack.planner.set_param_script(&params);
    stack.controller.set_param_script(&params);
    let params_log = dir.join("params.log");
    let _ = std::fs::remove_file(&params_log);
    if request.record.unwrap_or(launch.record) {
        stack.record_into(ControlPathRecorder::create(&dir, "in-process").map_err(|e| anyhow::anyhow!("{e}"))?);
    }
    let mut truth_log = TruthLog::create(&dir.join("truth.csv"))?;
    let estimate_path = dir.join("estimate.csv");
    let mut estimate_log = open_estimate_log(&estimate_path, false)?;
    // As physics counts them.
    let ticks = (duration / config.dt()).round() as u64;
    let start = Instant::now();
    for _ in 0..ticks {
        let t = stack.step()?;
        truth_log.write(t.tick, &t.truth)?;
        estimate_log.push(t.estimate.record())?;
        let mut changes = stack.estimator.take_param_changes();
        changes.extend(stack.planner.take_param_changes());
        changes.extend(stack.controller.take_param_changes());
        params::append_log(&params_log, &changes).with_context(|| format!("cannot write {}", params_log.display()))?;
    }
    stack.finish_recording().map_err(|e| anyhow::anyhow!("{e}"))?;
    crate::launch_file::write_end_config(&dir, &config)?;
    truth_log.finish()?;
    estimate_log.finish().with_context(|| format!("cannot write {}", estimate_path.display()))?;
    let wall_s = start.elapsed().as_secs_f64();

    // The services' stats files, with what only processes count (ports, memory) left at zero.
    stats::write(
        &dir,
        &PhysicsStats {
            in_process: true,
            ticks,
            wall_s,
            mean_compute_us: stack.mean_physics_step_us(),
            pushes_applied: stack.pushes.applied.len() as u64,
            drives: *stack.drives.stats(),
            engine_health: stack.engine_health().clone(),
            ..Default::default()
        },
    )?;
    stats::write(
        &dir,
        &EstimatorServiceStats {
            run: ServiceRun { in_process: true, ..Default::default() },
            node: *stack.estimator.stats(),
            ..Default::default()
        },
    )?;
    stats::write(
        &dir,
        &PlannerServiceStats {
            run: ServiceRun { in_process: true, ..Default::default() },
            node: *stack.planner.stats(),
            ..Default::default()
        },
    )?;
    stats::write(
        &dir,
        &ControllerServiceStats {
            run: ServiceRun { in_process: true, ..Default::default() },
            node: *stack.controller.stats(),
            ..Default::default()
        },
    )?;
    let mut summary = summarise(
        &RunFacts {
            dir: &dir,
            config: &config,
            sources: &sources,
            robot: &robot,
            controller,
            clock: Clock::Lockstep,
            duration,
            wall_s,
        },
        &[],
        &[],
    );
    if let Some(e) = summary.get("figures_error").and_then(|e| e.as_str()) {
        anyhow::bail!("{e}");
    }
    if let Some(s) = summary.as_object_mut() {
        s.insert("in_process".into(), serde_json::json!(true));
    }
    std::fs::write(dir.join("summary.json"), serde_json::to_string_pretty(&summary)? + "\n")
        .with_context(|| format!("cannot write {}", dir.join("summary.json").display()))?;
    Ok(RunResult {
        dir,
        run_id: "in-process".into(),
        resources_removed: Vec::new(),
        resources_left: Vec::new(),
        summary,
        failures: Vec::new(),
    })
}
