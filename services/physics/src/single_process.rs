//! The trot in one process, for tests and tuning sweeps: the stack's own nodes
//! ([`crate::in_process::InProcessStack`]), with the posture gains and world settings open to
//! change, recording the truth and the estimate of every tick.

use crate::in_process::InProcessStack;
use crate::sim::{BuildError, TruthState, WorldSettings};
use quadvtc_shared::config::Config;
use quadvtc_shared::estimator::StateEstimate;
use quadvtc_shared::nodes::ControllerKind;
use quadvtc_shared::planner::PostureGains;
use quadvtc_shared::robot::RobotModel;

/// Everything one run produced, one entry per tick.
pub struct RunRecord {
    pub truth: Vec<TruthState>,
    pub estimates: Vec<StateEstimate>,
    /// Legs the planner had in the air (lf, rf, lh, rh).
    pub planned_swing: Vec<[bool; 4]>,
}

/// Run the configured trot for `config.duration` with the given controller.
pub fn run(robot: &RobotModel, config: &Config, mode: ControllerKind) -> Result<RunRecord, BuildError> {
    run_with(robot, config, mode, config.posture)
}

/// [`run`] with explicit posture gains.
pub fn run_with(robot: &RobotModel, config: &Config, mode: ControllerKind, posture: PostureGains) -> Result<RunRecord, BuildError> {
    run_custom(robot, config, mode, posture, WorldSettings::of(config))
}

/// [`run`] with explicit posture gains and world settings.
pub fn run_custom(robot: &RobotModel, config: &Config, mode: ControllerKind, posture: PostureGains, world: WorldSettings) -> Result<RunRecord, BuildError> {
    let config = Config { posture, ..config.clone() };
    let mut stack = InProcessStack::with_world(robot, &config, mode, world)?;
    let ticks = (config.duration / (1.0 / config.control_rate)).round() as usize;
    let mut record = RunRecord { truth: Vec::with_capacity(ticks), estimates: Vec::with_capacity(ticks), planned_swing: Vec::with_capacity(ticks) };
    for _ in 0..ticks {
        let t = stack.step().map_err(|e| BuildError(e.to_string()))?;
        record.truth.push(t.truth);
        record.planned_swing.push(t.setpoint.swing.map(|s| s != 0));
        record.estimates.push(t.estimate.estimate.to_state().map_err(|e| BuildError(format!("tick {}: {e}", t.tick)))?);
    }
    Ok(record)
}
