//! `quadvtc robustness --targets [--all-phases]`: each axis with a target once at it, per law,
//! pushes at the first gait phase or at all of them: pass or fail, not the map's bisection.

use crate::launch_file::resolve_config;
use crate::request::RunRequest;
use crate::robustness_cmd::{baseline, outcome, parallel, run_trial, scales, RobustnessPlan};
use anyhow::{Context, Result};
use quadvtc_shared::config::Config;
use quadvtc_shared::robot::RobotModel;
use quadvtc_shared::run::options::ControllerKind;
use quadvtc_shared::run::robustness::{self, apply, push_time, Axis, Baseline, Scales};
use quadvtc_shared::run::targets::{TargetRun, TargetTrial};

/// `--targets`: each axis with a target, once at it, per law; each push at the first `phases`
/// of the gait's push phases.
pub fn at_targets(request: &RunRequest, plan: &RobustnessPlan, phases: usize) -> Result<()> {
    let mut config = resolve_config(request)?;
    if let Some(d) = plan.duration {
        config.duration = d;
    }
    let robot = config.load_robot()?;
    let scales = scales(&config, &robot);
    std::fs::create_dir_all(&plan.out).with_context(|| format!("creating {}", plan.out.display()))?;
    let started = std::time::Instant::now();
    let baselines: Vec<(String, Baseline)> =
        parallel(plan.jobs, &plan.controllers, |&mode| (mode.to_string(), baseline(&robot, &config, mode)));
    let mut runs = Vec::new();
    for (k, mode) in plan.controllers.iter().enumerate() {
        for &axis in &plan.axes {
            if let Some(target) = robustness::target(axis) {
                for phase in 0..if axis.is_push() { phases } else { 1 } {
                    runs.push((k, *mode, axis, target, phase));
                }
            }
        }
    }
    let trials = parallel(plan.jobs, &runs, |&(k, mode, axis, target, phase)| {
        let band = (baselines[k].1.roll_band_deg, baselines[k].1.pitch_band_deg);
        target_trial(&robot, &config, &scales, mode, axis, target, phase, band)
    });
    let run = TargetRun {
        robot: format!("{} ({})", robot.name, robot.source.file_name().map_or("?".into(), |f| f.to_string_lossy())),
        config_crc32: crc32fast::hash(config.text.as_bytes()),
        scales,
        baselines: baselines.into_iter().collect(),
        trials,
    };
    let json = plan.out.join("targets.json");
    std::fs::write(&json, serde_json::to_string_pretty(&run)?)
        .with_context(|| format!("writing {}", json.display()))?;
    std::fs::write(plan.out.join("targets.md"), run.markdown())
        .with_context(|| format!("writing {}", plan.out.join("targets.md").display()))?;
    let passed = run.trials.iter().filter(|t| t.verdict == robustness::Verdict::Survived).count();
    println!(
        "quadvtc robustness --targets: {passed} of {} runs met their target in {:.0} s; wrote {}",
        run.trials.len(),
        started.elapsed().as_secs_f64(),
        json.display()
    );
    Ok(())
}

/// `axis` once at `target` (dimensionless) under `mode`, a push at `phase`; `band` is the
/// undisturbed run's (roll, pitch) band, deg, against which a push is judged.
#[allow(clippy::too_many_arguments)]
pub(crate) fn target_trial(
    robot: &RobotModel,
    config: &Config,
    scales: &Scales,
    mode: ControllerKind,
    axis: Axis,
    target: f64,
    phase: usize,
    band: ([f64; 2], [f64; 2]),
) -> TargetTrial {
    let magnitude = scales.si(axis, target);
    let trial_config = apply(config, scales, axis, magnitude, phase);
    let trace = run_trial(robot, &trial_config, mode);
    let o = outcome(&trace, &trial_config, robot, Some(axis), axis.is_push().then_some(band));
    let verdict = o.judge(axis.is_push().then(|| push_time(config, phase)));
    TargetTrial { axis, controller: mode.to_string(), phase, magnitude, dimensionless: target, verdict, outcome: o }
}
