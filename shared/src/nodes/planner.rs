//! The planner node: Estimate in, one Setpoint per Estimate tick out; it also watches the
//! controller's Commands.
//!
//! Per tick: a repeated tick is answered from the cache; an estimate with a non-finite value is
//! counted and skipped (the controller's watchdog covers the gap); the gait supervisor
//! ([`GaitSupervisor`]) decides whether the stack is tracking or the gait must begin again from a
//! stand; then the trot schedule, quintic feet, posture control and IK ([`Planner`]). A target
//! the posture made unreachable keeps the previous plan (counted); an unreachable first plan is
//! an error. Once the estimates say the robot has fallen ([`FallDetector`]), the gait is over for
//! the run: the set-points fold the legs into the crouch, then ask for damping only.

use super::{LastAnswer, Seen};
use crate::config::Config;
use crate::control::command::{CommandEvent, CommandFollower, CommandStats, ScriptedCommand, StepLimits};
use crate::control::fall::{Crouch, CrouchStage, Fall, FallDetector};
use crate::control::planner::Planner;
use crate::control::recovery::{GaitAction, GaitSupervisor};
use crate::control::stance_load::StanceLoad;
use crate::data::messages::{Command, Estimate, Mode, Setpoint, VelocityCommand};
use crate::nodes::ControllerKind;
use crate::paper::kinematics::IkError;
use crate::paper::posture::{joint_targets, NominalStance};
use crate::robot::RobotModel;
use crate::run::params::{NodeParams, Owner, ParamError, ScriptedParam};

/// The answer to one Estimate.
pub type PlannerAnswer = super::Answer<Setpoint>;

/// Something worth a line in the service's log.
#[derive(Debug, Clone, PartialEq)]
pub enum PlannerEvent {
    /// An estimate with a non-finite value (the first three are reported).
    InvalidSample(String),
    /// The first estimate was `tick`, not 0: a restarted planner; the gait starts from a stand.
    JoinedMidRun { tick: u64 },
    /// The stack is not tracking: the stand is held.
    HoldingStand { tick: u64 },
    /// Tracking again: the gait starts from a stand.
    TrackingAgain { tick: u64 },
    /// A target the posture made unreachable; the previous plan is kept (the first three).
    Unreachable { tick: u64, why: String },
    /// A velocity command applied, clamped, timed out or refused.
    Command(CommandEvent),
    /// A scripted parameter change its rules refused (skipped).
    ParamRefused(ParamError),
    /// The robot has fallen: the crouch, then damping, for the rest of the run.
    Fell(Fall),
}

impl std::fmt::Display for PlannerEvent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PlannerEvent::InvalidSample(why) => f.write_str(why),
            PlannerEvent::JoinedMidRun { tick } => {
                write!(f, "joined the run at tick {tick}: the gait starts from a stand")
            }
            PlannerEvent::HoldingStand { tick } => {
                write!(f, "tick {tick}: the stack is not tracking; holding the stand")
            }
            PlannerEvent::TrackingAgain { tick } => {
                write!(f, "tick {tick}: tracking again; the gait starts from a stand")
            }
            PlannerEvent::Unreachable { tick, why } => write!(f, "tick {tick}: {why}"),
            PlannerEvent::Command(e) => e.fmt(f),
            PlannerEvent::ParamRefused(e) => write!(f, "a scripted parameter change is refused: {e}"),
            PlannerEvent::Fell(fall) => fall.fmt(f),
        }
    }
}

/// The node's counters (the service adds its ports' counts in `planner.stats.json`).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PlannerStats {
    /// Estimates with a non-finite value, skipped.
    pub invalid_samples: u64,
    /// Ticks whose target was unreachable (the previous plan kept).
    pub ik_failures: u64,
    /// Re-sent ticks answered from the cache.
    pub repeated_inputs: u64,
    /// Times the gait began again from a stand.
    pub gait_restarts: u64,
    /// Velocity commands followed.
    pub commands: CommandStats,
    /// Touch-downs early and late, reaches to their limit, stance feet that lost contact.
    #[serde(default)]
    pub footholds: crate::control::footholds::FootholdStats,
    /// Ticks on which a foot target was pulled back to what its joints reach.
    #[serde(default)]
    pub reach_limited_ticks: u64,
    /// The fall, if the robot fell ([`crate::control::fall`]).
    #[serde(default)]
    pub fall: Option<Fall>,
}

/// See the module documentation.
pub struct PlannerNode {
    robot: RobotModel,
    planner: Planner,
    supervisor: GaitSupervisor,
    /// Control period, s.
    dt: f64,
    last_answer: LastAnswer<Setpoint>,
    stats: PlannerStats,
    events: Vec<PlannerEvent>,
    /// Live velocity commands not yet applied (they take effect at the next tick).
    live: Vec<VelocityCommand>,
    /// Live velocity commands applied, each stamped with the tick and time it took effect at
    /// (what a replay hands the planner again).
    applied: Vec<VelocityCommand>,
    params: NodeParams,
    stance: NominalStance,
    /// The step planned with (its length decides the legs' reach).
    gait: crate::paper::trajectory::QuinticGait,
    fall: FallDetector,
    /// The crouch's joint angles, URDF convention, rad.
    crouch_q: [f64; 12],
    /// Folding into it, or in it: since the fall.
    crouch: Option<Crouch>,
}

impl PlannerNode {
    pub fn new(config: &Config, robot: &RobotModel, mode: ControllerKind) -> Self {
        let stance = NominalStance::below_hips(robot, config.body_height);
        // The centre of mass at the nominal stance (an unreachable stance fails at the first plan).
        let q0 = joint_targets(robot, stance.body_height, &nalgebra::Rotation3::identity(), &stance.feet)
            .map(|q| robot.urdf_angles(&q))
            .unwrap_or([0.0; 12]);
        let load = StanceLoad::new(robot, &q0, config.stance_load);
        // Feet under the hips, the body as low as the joints allow down to the crouch's height.
        let crouch_q = crate::control::fall::crouch_pose(robot, &stance, config.fall.crouch_height).map_or(q0, |c| c.0);
        let follower = CommandFollower::new(config.command, step_limits(config, robot, &stance), Vec::new());
        PlannerNode {
            robot: robot.clone(),
            planner: Planner::new(
                mode.law().needs,
                config.gait_schedule(),
                stance,
                config.startup,
                config.posture,
                load,
                follower,
            )
            .with_placement(config.placement),
            supervisor: GaitSupervisor::new(),
            dt: config.dt(),
            last_answer: LastAnswer::default(),
            stats: PlannerStats::default(),
            events: Vec::new(),
            live: Vec::new(),
            applied: Vec::new(),
            params: NodeParams::new(Owner::Planner, config),
            stance,
            gait: config.gait,
            fall: FallDetector::new(config.fall),
            crouch_q,
            crouch: None,
        }
    }

    /// The same node following `script` (a launch file's `[[command]]` tables, in time order).
    pub fn with_script(mut self, script: Vec<ScriptedCommand>) -> Self {
        self.set_script(script);
        self
    }

    /// Follow `script` from the start (before the first tick).
    pub fn set_script(&mut self, script: Vec<ScriptedCommand>) {
        let follower = self.planner.follower();
        *follower = CommandFollower::new(follower.settings(), *follower.limits(), script);
    }

    /// A live velocity command (from the `quadvtc/velocity_command` topic): it takes effect at the
    /// next tick.
    pub fn velocity_command(&mut self, command: &VelocityCommand) {
        self.live.push(*command);
    }

    /// A Command seen from the controller (its mode tells whether the stack tracks).
    pub fn command(&mut self, command: &Command) {
        self.supervisor.command(command.header.seq, command.header.tick, Mode::from_wire(command.mode));
    }

    /// The answer to `estimate`: none for an old tick or an invalid estimate; an error when the
    /// very first plan is unreachable (there is no previous plan to keep).
    pub fn step(&mut self, estimate: &Estimate) -> Result<Option<PlannerAnswer>, IkError> {
        let (tick, sim_time) = (estimate.header.tick, estimate.header.sim_time);
        match self.last_answer.check(tick) {
            Seen::Repeat(setpoint) => {
                self.stats.repeated_inputs += 1;
                return Ok(Some(PlannerAnswer { sample: setpoint, tick, sim_time, repeat: true, compute_ns: 0 }));
            }
            Seen::Old => return Ok(None),
            Seen::New => {}
        }
        let state = match estimate.to_state() {
            Ok(s) => s,
            Err(e) => {
                self.stats.invalid_samples += 1;
                if self.stats.invalid_samples <= 3 {
                    self.events.push(PlannerEvent::InvalidSample(e.to_string()));
                }
                return Ok(None);
            }
        };
        let start = std::time::Instant::now();
        if self.planner.gait_origin().is_none() && tick > 0 {
            self.events.push(PlannerEvent::JoinedMidRun { tick });
        }
        let was_holding = self.supervisor.holding();
        if self.supervisor.estimate(estimate.header.seq, tick, estimate.drives_damping_ticks) == GaitAction::HoldStand {
            if !was_holding {
                self.events.push(PlannerEvent::HoldingStand { tick });
            }
            self.planner.restart_from_stand(sim_time);
        } else if was_holding {
            self.events.push(PlannerEvent::TrackingAgain { tick });
        }
        self.stats.gait_restarts = self.supervisor.restarts;
        let (roll, pitch, _) = state.attitude.euler_angles();
        let tracking = !self.supervisor.holding();
        if let Some(fall) = self.fall.check(tick, sim_time, roll, pitch, state.height, tracking) {
            self.stats.fall = Some(fall);
            self.events.push(PlannerEvent::Fell(fall));
            let from = self.planner.last_plan().map_or(self.crouch_q, |p| p.q_desired);
            self.crouch = Some(Crouch::new(from, self.crouch_q, sim_time, self.fall.settings().crouch_time));
        }
        if let Some(crouch) = &self.crouch {
            // Velocity commands after a fall are not followed (nor kept).
            self.live.clear();
            let setpoint = crouched(crouch, sim_time, self.planner.last_plan());
            self.last_answer.record(tick, setpoint);
            return Ok(Some(PlannerAnswer {
                sample: setpoint,
                tick,
                sim_time,
                repeat: false,
                compute_ns: start.elapsed().as_nanos() as u64,
            }));
        }
        let (changed, refused) = self.params.take_due(tick, sim_time);
        if let Some(config) = changed {
            // The legs' reach is worked out again only for another step (it takes milliseconds).
            let limits = (config.gait != self.gait).then(|| step_limits(config, &self.robot, &self.stance));
            self.gait = config.gait;
            self.planner.set_params(config.posture, config.gait_schedule(), limits);
        }
        self.events.extend(refused.into_iter().map(PlannerEvent::ParamRefused));
        for mut command in self.live.drain(..) {
            self.planner.follower().live(sim_time, command.request());
            (command.header.tick, command.header.sim_time) = (tick, sim_time);
            self.applied.push(command);
        }
        // A target the posture made unreachable keeps the previous plan (counted).
        let plan = match self.planner.step(&self.robot, sim_time, &state, self.dt) {
            Ok(plan) => plan,
            Err(e) => {
                self.stats.ik_failures += 1;
                if self.stats.ik_failures <= 3 {
                    self.events.push(PlannerEvent::Unreachable { tick, why: e.to_string() });
                }
                match self.planner.last_plan() {
                    Some(p) => *p,
                    None => return Err(e),
                }
            }
        };
        self.stats.commands = *self.planner.follower().stats();
        self.stats.footholds = *self.planner.foothold_stats();
        self.stats.reach_limited_ticks = self.planner.reach_limited_ticks();
        self.events.extend(self.planner.follower().drain_events().map(PlannerEvent::Command));
        let setpoint = Setpoint::from_plan(Default::default(), &plan);
        self.last_answer.record(tick, setpoint);
        Ok(Some(PlannerAnswer {
            sample: setpoint,
            tick,
            sim_time,
            repeat: false,
            compute_ns: start.elapsed().as_nanos() as u64,
        }))
    }

    /// Follow a launch file's `[[param]]` entries (this node's keys among them).
    pub fn set_param_script(&mut self, script: &[ScriptedParam]) {
        self.params.set_script(script);
    }

    /// The live velocity commands applied since the last call, oldest first, each with the tick
    /// and simulation time it took effect at in its header (sender's sequence number and send
    /// time kept).
    pub fn drain_applied_commands(&mut self) -> std::vec::Drain<'_, VelocityCommand> {
        self.applied.drain(..)
    }

    /// The events since the last call, oldest first.
    pub fn drain_events(&mut self) -> std::vec::Drain<'_, PlannerEvent> {
        self.events.drain(..)
    }

    pub fn stats(&self) -> &PlannerStats {
        &self.stats
    }
}

/// The set-point at `t` (s) after a fall: the crouch's joints, no feed-forward, no leg in the
/// air, no posture correction; the last plan's other fields (heading, velocity) as they were.
fn crouched(crouch: &Crouch, t: f64, last: Option<&crate::control::planner::Plan>) -> Setpoint {
    let (q_desired, rate_desired, stage) = crouch.sample(t);
    let mut setpoint = last.map_or_else(Setpoint::default, |p| Setpoint::from_plan(Default::default(), p));
    setpoint.q_desired = q_desired;
    setpoint.rate_desired = rate_desired;
    setpoint.torque_ff = [0.0; 12];
    setpoint.swing = [0; 4];
    setpoint.posture_correction = [0.0; 3];
    setpoint.mode = match stage {
        CrouchStage::Folding => Mode::Crouch,
        CrouchStage::Damping => Mode::Damp,
    }
    .wire();
    setpoint
}

/// What the legs of `robot` allow at `stance` with `config`'s gait: steps up to
/// `command.max_step_scale` times the step length, or as long as the joint limits allow in every
/// direction if that is less.
pub fn step_limits(config: &Config, robot: &RobotModel, stance: &NominalStance) -> StepLimits {
    let schedule = config.gait_schedule();
    let cap = config.command.max_step_scale * config.gait.step_length;
    let max_step = crate::paper::workspace::longest_step(robot, stance, &schedule, cap, 200);
    StepLimits {
        max_step,
        step_length: config.gait.step_length,
        nominal_speed: config.gait.ideal_speed(),
        stance_time: config.gait.stance_time(),
        feet: stance.feet.map(|f| f.xy()),
    }
}

super::tunable!(PlannerNode, Planner);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::messages::Header;
    use std::path::Path;

    fn node() -> (PlannerNode, Config) {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let config = Config::load(&root.join("assets/quadvtc.toml")).unwrap();
        let robot = RobotModel::from_urdf_file(&config.urdf).unwrap();
        (PlannerNode::new(&config, &robot, ControllerKind::VTC), config)
    }

    /// A level, still body at the configured height.
    fn level(seq: u64, tick: u64, height: f64) -> Estimate {
        let header = Header { seq, tick, sim_time: tick as f64 * 1e-3, send_time_ns: 0 };
        Estimate {
            header,
            attitude_xyzw: [0.0, 0.0, 0.0, 1.0],
            body_height: height,
            contacts: [1; 4],
            ..Default::default()
        }
    }

    fn tracking(tick: u64) -> Command {
        Command {
            header: Header { seq: tick, tick, ..Default::default() },
            mode: Mode::Stand.wire(),
            ..Default::default()
        }
    }

    #[test]
    fn a_level_stand_plans_the_nominal_stance_and_a_repeat_comes_from_the_cache() {
        let (mut n, config) = node();
        let first = n.step(&level(0, 0, config.body_height)).unwrap().unwrap();
        assert_eq!(first.sample.mode, Mode::Stand.wire());
        assert!(first.sample.q_desired.iter().all(|q| q.is_finite()));
        let again = n.step(&level(1, 0, config.body_height)).unwrap().unwrap();
        assert!(again.repeat);
        assert_eq!(again.sample, first.sample);
        assert_eq!(n.stats().repeated_inputs, 1);
    }

    #[test]
    fn an_invalid_estimate_is_skipped_and_reported() {
        let (mut n, config) = node();
        let mut e = level(0, 0, config.body_height);
        e.body_height = f64::NAN;
        assert_eq!(n.step(&e).unwrap(), None);
        assert_eq!(n.stats().invalid_samples, 1);
        assert!(matches!(n.drain_events().next(), Some(PlannerEvent::InvalidSample(_))));
    }

    #[test]
    fn an_estimator_that_started_again_makes_the_gait_start_from_a_stand() {
        let (mut n, config) = node();
        for tick in 0..5 {
            n.command(&tracking(tick));
            n.step(&level(tick, tick, config.body_height)).unwrap();
        }
        // The estimator's sequence numbers begin again at 0: a restarted estimator.
        n.step(&level(0, 5, config.body_height)).unwrap();
        assert_eq!(n.stats().gait_restarts, 1);
        assert!(n.drain_events().any(|e| e == PlannerEvent::HoldingStand { tick: 5 }));
        // Released once the controller tracks a tick planned since the hold began.
        n.command(&tracking(5));
        n.step(&level(1, 6, config.body_height)).unwrap();
        assert_eq!(n.drain_events().collect::<Vec<_>>(), vec![PlannerEvent::TrackingAgain { tick: 6 }]);
    }

    #[test]
    fn a_planner_joining_a_run_says_so() {
        let (mut n, config) = node();
        n.step(&level(0, 900, config.body_height)).unwrap().unwrap();
        assert_eq!(n.drain_events().next(), Some(PlannerEvent::JoinedMidRun { tick: 900 }));
    }

    /// A still body pitched `pitch` (rad, nose up negative) on ground of normal `normal`.
    fn tilted(tick: u64, height: f64, pitch: f64, normal: [f64; 3]) -> Estimate {
        let q = nalgebra::UnitQuaternion::from_euler_angles(0.0, pitch, 0.0).coords;
        Estimate { attitude_xyzw: [q.x, q.y, q.z, q.w], ground_normal: normal, ..level(tick, tick, height) }
    }

    #[test]
    fn on_a_slope_the_terrain_reference_holds_the_body_to_it_and_the_level_one_levels_it() {
        let (_, mut config) = node();
        let robot = RobotModel::from_urdf_file(&config.urdf).unwrap();
        let a = 10f64.to_radians();
        // Rising along +x: the body lying on it is nose up 10°.
        let slope = [-a.sin(), 0.0, a.cos()];
        let first = |config: &Config| {
            let mut n = PlannerNode::new(config, &robot, ControllerKind::VTC);
            n.step(&tilted(0, config.body_height, -a, slope)).unwrap().unwrap().sample
        };
        config.posture.reference = crate::control::planner::PostureReference::Terrain;
        let terrain = first(&config);
        assert!(terrain.posture_correction.iter().all(|c| c.abs() < 1e-9), "{:?}", terrain.posture_correction);
        config.posture.reference = crate::control::planner::PostureReference::Level;
        let level = first(&config);
        // kp·10° is past the 8° clamp: the whole clamp, nose down.
        assert!(
            (level.posture_correction[1] - config.posture.max_correction).abs() < 1e-9,
            "{:?}",
            level.posture_correction
        );
    }

    #[test]
    fn a_posture_beyond_the_joints_is_pulled_back_to_them_not_refused() {
        let (_, mut config) = node();
        // A 30° correction asked at the first tick: no knee reaches it.
        config.posture.max_correction = 30f64.to_radians();
        let robot = RobotModel::from_urdf_file(&config.urdf).unwrap();
        let mut n = PlannerNode::new(&config, &robot, ControllerKind::VTC);
        let answer = n.step(&tilted(0, config.body_height, -30f64.to_radians(), [0.0, 0.0, 1.0])).unwrap().unwrap();
        assert_eq!(n.stats().ik_failures, 0);
        assert_eq!(n.stats().reach_limited_ticks, 1);
        // Every set-point within its joint's limits (the paper's convention).
        for (k, q) in answer.sample.q_desired.iter().enumerate() {
            let leg = robot.leg(crate::robot::LegId::ALL[k / 3]);
            let paper = leg.paper_from_urdf(&nalgebra::Vector3::new(
                answer.sample.q_desired[k / 3 * 3],
                answer.sample.q_desired[k / 3 * 3 + 1],
                answer.sample.q_desired[k / 3 * 3 + 2],
            ));
            let (lo, hi) = (leg.limits.lower[k % 3], leg.limits.upper[k % 3]);
            assert!(paper[k % 3] >= lo - 1e-9 && paper[k % 3] <= hi + 1e-9, "joint {k}: {q} outside [{lo}, {hi}]");
        }
    }

    /// Roll `roll` (rad) at height `height`, otherwise [`level`].
    fn rolled(tick: u64, height: f64, roll: f64) -> Estimate {
        let q = nalgebra::UnitQuaternion::from_euler_angles(roll, 0.0, 0.0).coords;
        Estimate { attitude_xyzw: [q.x, q.y, q.z, q.w], ..level(tick, tick, height) }
    }

    #[test]
    fn a_robot_on_its_side_stops_the_gait_folds_into_the_crouch_and_is_damped_for_good() {
        let (_, config) = node();
        let robot = RobotModel::from_urdf_file(&config.urdf).unwrap();
        let mut n = PlannerNode::new(&config, &robot, ControllerKind::VTC);
        let fall = config.fall;
        let h = config.body_height;
        // Walking, tilted below the limit: the gait goes on.
        let walk_from = (config.startup * 1e3) as u64 + 10;
        let mut last = None;
        for tick in 0..walk_from {
            n.command(&tracking(tick));
            last = n.step(&rolled(tick, h, fall.max_tilt - 0.05)).unwrap();
        }
        let before = last.unwrap().sample;
        assert_eq!(before.mode, Mode::Walk.wire());
        assert!(before.swing.contains(&1));
        assert_eq!(n.stats().fall, None);
        // Rolled 80°: a fall once it has held `confirm_time`.
        let confirm = (fall.confirm_time * 1e3).round() as u64;
        let mut modes = Vec::new();
        let crouch_ticks = (fall.crouch_time * 1e3).round() as u64;
        for tick in walk_from..walk_from + confirm + crouch_ticks + 50 {
            n.command(&tracking(tick));
            let answer = n.step(&rolled(tick, h, 80f64.to_radians())).unwrap().unwrap().sample;
            modes.push((tick, Mode::from_wire(answer.mode), answer));
        }
        let detected = n.stats().fall.expect("a fall");
        assert_eq!((detected.tick, detected.why), (walk_from + confirm, crate::control::fall::FallReason::Tilted));
        assert!((detected.roll_deg - 80.0).abs() < 1e-6);
        assert!(n.drain_events().any(|e| matches!(e, PlannerEvent::Fell(f) if f == detected)));
        let (_, first_crouch, first) = modes.iter().find(|(t, ..)| *t == detected.tick).unwrap();
        // The crouch starts from the last plan's joints and puts no leg in the air.
        assert_eq!(*first_crouch, Mode::Crouch);
        assert_eq!(first.swing, [0; 4]);
        assert_eq!(first.torque_ff, [0.0; 12]);
        let (_, last_mode, last) = modes.last().unwrap();
        assert_eq!(*last_mode, Mode::Damp);
        // The crouch: each foot under its hip as in the stance, the body at least 0.15·h lower
        // (the shipped robot's −90° knee stops it at 0.81·h), by the legs' forward kinematics.
        let h_stance = n.stance.body_height;
        for id in crate::robot::LegId::ALL {
            let leg = robot.leg(id);
            let foot = |q: &[f64; 12]| {
                let i = id as usize * 3;
                let paper = leg.paper_from_urdf(&nalgebra::Vector3::new(q[i], q[i + 1], q[i + 2]));
                leg.frame.point_to_body(&crate::paper::kinematics::foot_position_in_leg_frame(&leg.lengths, &paper))
            };
            let crouched = foot(&last.q_desired);
            let nominal = n.stance.feet[id as usize];
            assert!(
                (crouched.x - nominal.x).abs() < 1e-6 && (crouched.y - nominal.y).abs() < 1e-6,
                "{id:?}: {crouched}"
            );
            assert!(crouched.z > -0.85 * h_stance && crouched.z < -0.5 * h_stance, "{id:?}: {crouched}");
        }
        // Crouching, then damping, never walking again: back upright is still fallen.
        let damp_from = detected.tick + crouch_ticks;
        for (tick, mode, _) in &modes {
            let want = if *tick < detected.tick {
                Mode::Walk
            } else if *tick < damp_from {
                Mode::Crouch
            } else {
                Mode::Damp
            };
            assert_eq!(*mode, want, "tick {tick}");
        }
        let upright = n.step(&level(10_000, 10_000, h)).unwrap().unwrap().sample;
        assert_eq!(Mode::from_wire(upright.mode), Mode::Damp);
    }

    #[test]
    fn a_body_sagging_while_the_stack_does_not_track_is_not_a_fall() {
        let (mut n, config) = node();
        let low = 0.5 * config.fall.min_height;
        for tick in 0..5 {
            n.command(&tracking(tick));
            n.step(&level(tick, tick, config.body_height)).unwrap();
        }
        // No commands for 400 ticks: the stand is held, however low the body.
        for tick in 5..405 {
            n.step(&level(tick, tick, low)).unwrap();
        }
        assert_eq!(n.stats().fall, None);
        assert!(n.stats().gait_restarts >= 1);
    }

    #[test]
    fn an_unreachable_first_plan_is_an_error() {
        let (_, mut config) = node();
        // A stance 10 m below the hips: no foot reaches its target, and there is no earlier plan.
        config.body_height = 10.0;
        let robot = RobotModel::from_urdf_file(&config.urdf).unwrap();
        let mut n = PlannerNode::new(&config, &robot, ControllerKind::VTC);
        assert!(n.step(&level(0, 0, 10.0)).is_err());
    }
}
