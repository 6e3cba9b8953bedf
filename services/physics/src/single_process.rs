//! The trot in one process, for tests and tuning sweeps: the stack's own nodes
//! ([`crate::in_process::InProcessStack`]), with the posture gains and world settings open to
//! change, recording the truth and the estimate of every tick.

use crate::in_process::InProcessStack;
use crate::sim::{BuildError, TruthState, WorldSettings};
use quadvtc_shared::config::Config;
use quadvtc_shared::control::estimator::StateEstimate;
use quadvtc_shared::control::planner::PostureGains;
use quadvtc_shared::nodes::ControllerKind;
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
pub fn run_with(
    robot: &RobotModel,
    config: &Config,
    mode: ControllerKind,
    posture: PostureGains,
) -> Result<RunRecord, BuildError> {
    run_custom(robot, config, mode, posture, WorldSettings::of(config))
}

/// [`run`] with explicit posture gains and world settings.
pub fn run_custom(
    robot: &RobotModel,
    config: &Config,
    mode: ControllerKind,
    posture: PostureGains,
    world: WorldSettings,
) -> Result<RunRecord, BuildError> {
    let config = Config { posture, ..config.clone() };
    let mut stack = InProcessStack::with_world(robot, &config, mode, world)?;
    let ticks = (config.duration / config.dt()).round() as usize;
    let mut record = RunRecord {
        truth: Vec::with_capacity(ticks),
        estimates: Vec::with_capacity(ticks),
        planned_swing: Vec::with_capacity(ticks),
    };
    for _ in 0..ticks {
        let t = stack.step().map_err(|e| BuildError(e.to_string()))?;
        record.truth.push(t.truth);
        record.planned_swing.push(t.setpoint.swing.map(|s| s != 0));
        record.estimates.push(t.estimate.sample.to_state().map_err(|e| BuildError(format!("tick {}: {e}", t.tick)))?);
    }
    Ok(record)
}

/// A run's attitude and travel once walking (from `startup` s on), in degrees and metres: what
/// the tests assert and the tuning examples print.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WalkFigures {
    pub pitch_peak_to_peak_deg: f64,
    pub roll_peak_to_peak_deg: f64,
    pub pitch_max_deg: f64,
    pub roll_max_deg: f64,
    /// Heading at the end less heading at `startup`.
    pub yaw_drift_deg: f64,
    /// Forward (world x) distance walked, m.
    pub travel_m: f64,
    /// The estimator's roll and pitch against the truth, root mean square.
    pub estimator_rmse_deg: f64,
}

impl WalkFigures {
    /// The figures of `record` from `startup` s on (`None` for a run that ends before).
    pub fn of(record: &RunRecord, startup: f64) -> Option<WalkFigures> {
        let walking: Vec<_> = record.truth.iter().zip(&record.estimates).filter(|(t, _)| t.time >= startup).collect();
        let (first, last) = (walking.first()?, walking.last()?);
        let rpy: Vec<(f64, f64, f64)> = walking.iter().map(|(t, _)| t.body_attitude.euler_angles()).collect();
        let peak_to_peak = |f: fn(&(f64, f64, f64)) -> f64| {
            let (lo, hi) =
                rpy.iter().map(f).fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
            (hi - lo).to_degrees()
        };
        let max_abs = |f: fn(&(f64, f64, f64)) -> f64| rpy.iter().map(|r| f(r).abs()).fold(0.0, f64::max).to_degrees();
        let squared: f64 = walking
            .iter()
            .map(|(t, e)| {
                let (r1, p1, _) = t.body_attitude.euler_angles();
                let (r2, p2, _) = e.attitude.euler_angles();
                (r1 - r2).powi(2) + (p1 - p2).powi(2)
            })
            .sum();
        Some(WalkFigures {
            pitch_peak_to_peak_deg: peak_to_peak(|r| r.1),
            roll_peak_to_peak_deg: peak_to_peak(|r| r.0),
            pitch_max_deg: max_abs(|r| r.1),
            roll_max_deg: max_abs(|r| r.0),
            yaw_drift_deg: (rpy[rpy.len() - 1].2 - rpy[0].2).to_degrees(),
            travel_m: last.0.body_position.x - first.0.body_position.x,
            estimator_rmse_deg: (squared / (2.0 * walking.len() as f64)).sqrt().to_degrees(),
        })
    }
}

impl std::fmt::Display for WalkFigures {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "pitch p2p {:.3} max {:.3}, roll p2p {:.3} max {:.3}, yaw drift {:.3} deg, travel {:.4} m, estimator rmse {:.3} deg",
            self.pitch_peak_to_peak_deg, self.pitch_max_deg, self.roll_peak_to_peak_deg, self.roll_max_deg, self.yaw_drift_deg, self.travel_m, self.estimator_rmse_deg
        )
    }
}

/// The shipped configuration (`assets/quadvtc.toml` under `repo_root`) and its robot, for a run
/// of `duration` s.
pub fn shipped_for(repo_root: &std::path::Path, duration: f64) -> Result<(Config, RobotModel), String> {
    let mut config = Config::load(&repo_root.join("assets/quadvtc.toml")).map_err(|e| e.to_string())?;
    config.duration = duration;
    let robot = config.load_robot().map_err(|e| e.to_string())?;
    Ok((config, robot))
}
