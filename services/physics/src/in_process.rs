//! The stack's nodes stepped in one process, in lockstep, in the order the four processes run
//! them: physics reads the world and the sensors; the [`EstimatorNode`], the [`PlannerNode`]
//! (with the Commands it has seen, up to the previous tick's) and the [`ControllerNode`] answer
//! the tick; the [`Drives`] apply the Command and rapier steps. No IPC: samples are handed over
//! as the processes would receive them, with their headers stamped the same way, so a lockstep
//! run of the four processes writes the same `truth.csv`, byte for byte.

use crate::engine::PhysicsEngine;
use crate::pushes::PushDriver;
use crate::sensors::SensorModel;
use crate::sim::{BuildError, TruthState, WorldSettings};
use quadvtc_shared::config::Config;
use quadvtc_shared::data::messages::{Command, Sensors, SeqStamp, Setpoint, Stamped};
use quadvtc_shared::data::record::{ControlPathRecorder, RecordError};
use quadvtc_shared::nodes::ControllerKind;
use quadvtc_shared::nodes::{
    Clock, ControllerAnswer, ControllerNode, Drives, EstimatorAnswer, EstimatorNode, PlannerNode,
};
use quadvtc_shared::robot::RobotModel;

/// Why a tick could not be answered (in the four-process stack the loop would stall on it).
#[derive(Debug, Clone, PartialEq)]
pub enum InProcessError {
    /// The sensors gave the estimator nothing to start from (a non-finite first sample).
    NoEstimate { tick: u64 },
    /// The planner's first plan is unreachable, or it had no answer.
    NoSetpoint { tick: u64, why: String },
    /// The recording could not be written.
    Record(String),
}

impl std::fmt::Display for InProcessError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            InProcessError::NoEstimate { tick } => {
                write!(f, "tick {tick}: the estimator had no estimate (no finite sensor sample yet)")
            }
            InProcessError::NoSetpoint { tick, why } => write!(f, "tick {tick}: the planner had no set-point: {why}"),
            InProcessError::Record(why) => write!(f, "the recording: {why}"),
        }
    }
}

impl std::error::Error for InProcessError {}

/// One tick: the world before the step, the estimator's answer and the planner's set-point.
pub struct Tick {
    pub tick: u64,
    pub truth: TruthState,
    pub estimate: EstimatorAnswer,
    pub setpoint: Setpoint,
}

/// See the module documentation.
pub struct InProcessStack {
    sim: Box<dyn PhysicsEngine>,
    sensor_model: SensorModel,
    pub estimator: EstimatorNode,
    pub planner: PlannerNode,
    pub controller: ControllerNode,
    pub drives: Drives,
    /// Commands the planner has not seen yet (it reads them when the next estimate comes).
    commands_for_planner: Vec<Command>,
    /// The controller's answers of the tick (kept: no allocation per tick).
    answers: Vec<ControllerAnswer>,
    /// Stamping per topic: Sensors, Estimate, Setpoint, Command.
    stamps: [SeqStamp; 4],
    tick: u64,
    /// Wall time spent in the physics steps, ns.
    physics_ns: u64,
    /// Where the control path is recorded, if anywhere.
    recorder: Option<ControlPathRecorder>,
    /// The world's pushes, applied at their ticks.
    pub pushes: PushDriver,
}

impl InProcessStack {
    /// The stack at its start-up stand, with `mode`'s controller (and its gains).
    pub fn new(robot: &RobotModel, config: &Config, mode: ControllerKind) -> Result<Self, BuildError> {
        Self::with_world(robot, config, mode, WorldSettings::of(config))
    }

    /// [`new`](Self::new) in a world of other settings (solver, start position: tuning aids).
    pub fn with_world(
        robot: &RobotModel,
        config: &Config,
        mode: ControllerKind,
        world: WorldSettings,
    ) -> Result<Self, BuildError> {
        let dt = config.dt();
        let q0 = crate::start_pose(robot, config.body_height, &world.world.terrain, world.start_xy)?.joint_angles;
        let pushes_of = world.world.clone();
        let sim = crate::engine::build(config.physics.engine.name(), robot, world, config.body_height, &q0)?;
        Ok(InProcessStack {
            pushes: PushDriver::new(&pushes_of, dt, sim.mass()),
            sim,
            sensor_model: SensorModel::new(config.sensors, dt),
            estimator: EstimatorNode::new(config, robot),
            planner: PlannerNode::new(config, robot, mode),
            controller: ControllerNode::new(config, robot, mode, Clock::Lockstep),
            drives: Drives::new(config, robot),
            commands_for_planner: Vec::with_capacity(1),
            answers: Vec::with_capacity(1),
            stamps: [SeqStamp::default(); 4],
            tick: 0,
            physics_ns: 0,
            recorder: None,
        })
    }

    /// Record the control path from now on, as the four processes record it.
    pub fn record_into(&mut self, recorder: ControlPathRecorder) {
        self.recorder = Some(recorder);
    }

    /// Write out what the recording has buffered.
    pub fn finish_recording(&mut self) -> Result<(), RecordError> {
        self.recorder.as_mut().map_or(Ok(()), |r| r.finish())
    }

    /// Whether the engine's world has stayed physical so far.
    pub fn engine_health(&self) -> &quadvtc_shared::data::stats::EngineHealth {
        self.sim.health()
    }

    /// The mean wall time of one physics (rapier) step so far, µs.
    pub fn mean_physics_step_us(&self) -> f64 {
        if self.tick == 0 {
            0.0
        } else {
            self.physics_ns as f64 / 1e3 / self.tick as f64
        }
    }

    /// Stamp `sample` as the topic's next one for the current tick (as `Outbox::send` does).
    fn stamp<T: Stamped>(&mut self, topic: usize, sample: T, sim_time: f64) -> T {
        self.stamps[topic].stamp(sample, self.tick, sim_time, 0)
    }

    /// Answer the current tick and step the world by one period.
    pub fn step(&mut self) -> Result<Tick, InProcessError> {
        self.step_with(true)
    }

    /// Step the world by one period with a dead controller: no Command comes, and the drives do
    /// what they do then (hold the last one, damp once the watchdog finds commands missing).
    pub fn step_without_controller(&mut self) -> Result<Tick, InProcessError> {
        self.step_with(false)
    }

    fn step_with(&mut self, controller_alive: bool) -> Result<Tick, InProcessError> {
        let tick = self.tick;
        let truth = self.sim.truth();
        let reading = self.sensor_model.read(&truth);
        let mut sensors = Sensors::from_reading(Default::default(), &reading);
        sensors.drives_damping_ticks = self.drives.damped_in_a_row();
        let sensors = self.stamp(0, sensors, truth.time);

        let answer = self.estimator.step(&sensors).ok_or(InProcessError::NoEstimate { tick })?;
        let estimate = self.stamp(1, answer.sample, truth.time);
        for c in self.commands_for_planner.drain(..) {
            self.planner.command(&c);
        }
        let planned =
            self.planner.step(&estimate).map_err(|e| InProcessError::NoSetpoint { tick, why: e.to_string() })?;
        let planned = planned.ok_or_else(|| InProcessError::NoSetpoint { tick, why: "an invalid estimate".into() })?;
        let setpoint = self.stamp(2, planned.sample, truth.time);
        let applied: Vec<_> = self.planner.drain_applied_commands().collect();
        if let Some(r) = &mut self.recorder {
            r.sensors
                .write(&sensors)
                .and_then(|_| r.estimate.write(&estimate))
                .and_then(|_| r.setpoint.write(&setpoint))
                .map_err(|e| InProcessError::Record(e.to_string()))?;
            applied
                .iter()
                .try_for_each(|v| r.velocity_command.write(v))
                .map_err(|e| InProcessError::Record(e.to_string()))?;
        }

        if controller_alive {
            self.controller.sensors(sensors);
            self.controller.setpoint(setpoint);
            self.answers.clear();
            self.controller.step(0, &mut self.answers, &mut |_, _| {});
            // Lockstep: the matching set-point is there, so the controller answers this tick.
            let command = self.stamp(3, self.answers[0].sample, truth.time);
            if let Some(r) = &mut self.recorder {
                r.command.write(&command).map_err(|e| InProcessError::Record(e.to_string()))?;
            }
            self.commands_for_planner.push(command);
            self.drives.command(&command);
        }
        // The watchdog only when a command can be missing (a dead controller).
        let (torques, _) = self.drives.torques(tick, controller_alive, &truth.joint_rates, !controller_alive);
        self.pushes
            .apply(tick, &truth, self.sim.as_mut())
            .map_err(|e| InProcessError::Record(format!("pushes.csv: {e}")))?;
        let started = std::time::Instant::now();
        self.sim.step(&torques);
        self.physics_ns += started.elapsed().as_nanos() as u64;
        self.tick += 1;
        Ok(Tick { tick, truth, estimate: answer, setpoint })
    }
}
