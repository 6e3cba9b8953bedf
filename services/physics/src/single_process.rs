//! The whole loop — physics, sensors, estimator, planner, controller — stepped in one process
//! with no IPC. It exists for tests and as the benchmark baseline of the multiprocess stack; the
//! services run the very same library code, one step per sample.

use crate::sensors::SensorModel;
use crate::sim::{BuildError, Simulation, TruthState, WorldSettings};
use quadvtc_shared::config::Config;
use quadvtc_shared::controller::Controller;
use quadvtc_shared::estimator::{Estimator, StateEstimate};
use quadvtc_shared::planner::{ControlMode, Planner, PostureGains};
use quadvtc_shared::posture::NominalStance;
use quadvtc_shared::robot::RobotModel;
use quadvtc_shared::trajectory::TrotSchedule;
use quadvtc_shared::vtc::VtcGains;

/// Everything one run produced, one entry per tick.
pub struct RunRecord {
    pub truth: Vec<TruthState>,
    pub estimates: Vec<StateEstimate>,
}

/// Run the configured trot for `config.duration` with the given controller.
pub fn run(robot: &RobotModel, config: &Config, mode: ControlMode) -> Result<RunRecord, BuildError> {
    run_with(robot, config, mode, config.posture)
}

/// [`run`] with explicit posture gains.
pub fn run_with(robot: &RobotModel, config: &Config, mode: ControlMode, posture: PostureGains) -> Result<RunRecord, BuildError> {
    run_custom(robot, config, mode, posture, WorldSettings { dt: 1.0 / config.control_rate, ..WorldSettings::default() })
}

/// [`run`] with explicit posture gains and world settings.
pub fn run_custom(robot: &RobotModel, config: &Config, mode: ControlMode, posture: PostureGains, world: WorldSettings) -> Result<RunRecord, BuildError> {
    let dt = 1.0 / config.control_rate;
    let stance = NominalStance::below_hips(robot, config.body_height);
    let q0 = crate::nominal_joint_angles(robot, config.body_height)?;
    let mut sim = Simulation::new(robot, world, config.body_height, &q0)?;
    let mut sensors = SensorModel::new(config.sensors, dt);
    let mut estimator = Estimator::new(config.estimator, config.body_height);
    let mut planner = Planner::new(mode, TrotSchedule { gait: config.gait }, stance, config.startup, posture);
    let effort: [f64; 12] = std::array::from_fn(|i| robot.legs[i / 3].effort_limit[i % 3]);
    let gains = match mode {
        ControlMode::Vtc => config.vtc,
        ControlMode::Olc => config.olc,
    };
    let mut controller = Controller::new(VtcGains::per_joint_kind(gains.kp, gains.kd, effort), std::array::from_fn(|i| config.safe_kd[i % 3]));
    let ticks = (config.duration / dt).round() as usize;
    let mut record = RunRecord { truth: Vec::with_capacity(ticks), estimates: Vec::with_capacity(ticks) };
    for _ in 0..ticks {
        let truth = sim.truth();
        let reading = sensors.read(&truth);
        let estimate = estimator.step(robot, &reading, dt);
        let plan = match planner.step(robot, truth.time, &estimate, dt) {
            Ok(plan) => plan,
            Err(_) => *planner.last_plan().expect("the first plan is the reachable nominal stance"),
        };
        let (tau, _) = controller.step(&plan.q_desired, &plan.rate_desired, &reading.joint_angles, &reading.joint_rates);
        record.truth.push(truth);
        record.estimates.push(estimate);
        sim.step(&tau);
    }
    Ok(record)
}
