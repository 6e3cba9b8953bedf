//! The gait planner: trot schedule, start-up phase, quintic foot trajectories and posture
//! control, turned into joint set-points by inverse kinematics.
//!
//! Time `t` (s) is simulation time. The gait starts at its origin `t0` (0, the start of the run,
//! unless [`Planner::restart_from_stand`] moved it): during the start-up phase (`[t0, t0 +
//! startup)`, the paper's first 0.5 s) the robot holds the nominal stance; then the trot runs with
//! gait time `t − t0 − startup`.
//!
//! Posture control (VTC mode): the body is to be level and to keep its heading. With positional
//! joint control the body takes the attitude that the leg-vector loop (eq. 31) is given, plus a
//! disturbance from the gait. So the planner feeds the loop a corrective attitude
//! `R_c = Rz(c_yaw)·Ry(c_pitch)·Rx(c_roll)`, a PI law on the *estimated* attitude error
//! (roll, pitch, and yaw against the heading at the start of the run):
//! `c = −(kp·e + ki·∫e dt)`, clamped to ±`max_correction`.
//! The open-loop baseline (OLC) uses the nominal attitude (`R = I`) and no velocity feed-forward.
//!
//! Steering ([`crate::control::command`]): each leg's step is the vector `T_st·(v + ω × r)` in {G} for
//! the commanded body velocity, the paper's forward step `S` being its special case at the gait's
//! own speed; the heading the posture loop holds turns at the commanded yaw rate. A stand stops
//! the gait's clock at the first moment after the velocity came down to zero when no foot is in
//! the air; a walking command starts it again where it stopped.

use crate::control::command::{BodyVelocity, CommandFollower};
use crate::control::estimator::StateEstimate;
use crate::control::stance_load::StanceLoad;
use crate::paper::kinematics::{IkError, JointAngles};
use crate::paper::posture::{foot_targets_in_leg_frames, NominalStance};
use crate::paper::trajectory::{GaitSchedule, QuinticGait};
use crate::robot::{LegId, RobotModel};
use nalgebra::{Rotation3, Vector3};

/// Posture PI gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PostureGains {
    /// rad of correction per rad of attitude error.
    pub kp: f64,
    /// rad of correction per rad·s of integrated error.
    pub ki: f64,
    /// Largest correction, rad.
    pub max_correction: f64,
}

/// One tick's plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plan {
    /// Joint angle set-points, URDF convention, rad, leg-major.
    pub q_desired: [f64; 12],
    /// Joint rate set-points, URDF convention, rad/s.
    pub rate_desired: [f64; 12],
    /// Foot targets in the body frame, m.
    pub foot_targets: [Vector3<f64>; 4],
    /// Stance-load feed-forward, URDF convention, N·m, leg-major ([`crate::control::stance_load`]).
    pub torque_ff: [f64; 12],
    /// Gait phase of the lf leg in [0, 1); 0 during start-up.
    pub phase: f64,
    pub swing: [bool; 4],
    pub walking: bool,
    /// Posture correction (roll, pitch, yaw), rad.
    pub correction: [f64; 3],
    /// The body velocity the gait steps with this tick (ramped, within the legs' reach).
    pub velocity: BodyVelocity,
    /// The command in force was scaled down to what the legs reach.
    pub clamped: bool,
    /// Standing on command: the gait's clock is stopped, every foot down.
    pub standing: bool,
    /// The heading the posture loop holds, rad.
    pub heading: f64,
    /// The command in force, where it came from, the velocity it asks (within the legs' reach),
    /// and how many commands took effect so far.
    pub command: crate::control::command::Request,
    pub command_source: crate::control::command::CommandSource,
    pub command_target: BodyVelocity,
    pub commands_applied: u64,
}

/// What the run's control law asks of the planner ([`crate::control::laws::LawSpec::needs`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlannerNeeds {
    /// The posture correction from the leg-vector loop (eq. 28–31) on the feet's targets.
    pub posture_feedback: bool,
    /// Joint-rate set-points q̇_d = J⁻¹·ṗ_d (zero otherwise).
    pub rate_feedforward: bool,
}

/// The planner's state; call [`Planner::step`] once per tick.
#[derive(Debug, Clone)]
pub struct Planner {
    needs: PlannerNeeds,
    schedule: GaitSchedule,
    stance: NominalStance,
    startup: f64,
    gains: PostureGains,
    load: StanceLoad,
    /// Simulation time at which the current gait began with its start-up stand, s: the time of
    /// the first step (0 in a run from the start; later for a planner restarted mid-run).
    origin: Option<f64>,
    integral: [f64; 3],
    /// The heading the posture loop holds, rad: the estimated heading when the planner first
    /// ran, turned since at the commanded yaw rate.
    heading: Option<f64>,
    follower: CommandFollower,
    /// Time the gait's clock stood still on command, s, and the stand under way: its gait time.
    stood_for: f64,
    standing_at: Option<f64>,
    last_gait_time: Option<f64>,
    was_standing: bool,
    last_plan: Option<Plan>,
}

impl Planner {
    pub fn new(
        needs: PlannerNeeds,
        schedule: GaitSchedule,
        stance: NominalStance,
        startup: f64,
        gains: PostureGains,
        load: StanceLoad,
        follower: CommandFollower,
    ) -> Self {
        Planner {
            needs,
            schedule,
            stance,
            startup,
            gains,
            load,
            origin: None,
            integral: [0.0; 3],
            heading: None,
            follower,
            stood_for: 0.0,
            standing_at: None,
            last_gait_time: None,
            was_standing: false,
            last_plan: None,
        }
    }

    /// Go on with other posture gains and step (a live parameter change), and with `limits`
    /// when the step changed. The posture integral is rescaled so that its share of the
    /// correction, `ki·∫e`, does not jump; the period, duty and pattern are start-up settings.
    pub fn set_params(
        &mut self,
        gains: PostureGains,
        schedule: GaitSchedule,
        limits: Option<crate::control::command::StepLimits>,
    ) {
        if gains.ki > 0.0 && self.gains.ki > 0.0 {
            for k in 0..3 {
                self.integral[k] *= self.gains.ki / gains.ki;
            }
        }
        self.gains = gains;
        self.schedule = schedule;
        if let Some(limits) = limits {
            self.follower.set_limits(limits);
        }
    }

    /// The velocity commands it follows (live ones go in here).
    pub fn follower(&mut self) -> &mut CommandFollower {
        &mut self.follower
    }

    /// Begin the gait again at time `t` (s): the start-up stand, then the trot from its first
    /// phase. Used after the stack recovered from safe mode; the posture integral starts afresh
    /// (what it had learned belongs to a body that has since sagged), the heading is kept.
    pub fn restart_from_stand(&mut self, t: f64) {
        self.origin = Some(t);
        self.integral = [0.0; 3];
        self.stood_for = 0.0;
        self.standing_at = None;
        self.last_gait_time = None;
    }

    /// Simulation time at which the current gait began, s.
    pub fn gait_origin(&self) -> Option<f64> {
        self.origin
    }

    /// The plan at time `t` (s) given the latest estimate, `dt` after the previous call. An IK
    /// failure (a target the posture made unreachable) returns the error; the caller keeps the
    /// previous plan.
    pub fn step(&mut self, robot: &RobotModel, t: f64, estimate: &StateEstimate, dt: f64) -> Result<Plan, IkError> {
        let origin = *self.origin.get_or_insert(t);
        let follow = self.follower.step(t, dt);
        let running = t - origin >= self.startup;
        let mut gait_time = t - origin - self.startup - self.stood_for;
        match self.standing_at {
            Some(held) if !follow.stand => {
                // Walk on from where the gait stopped.
                self.stood_for = t - origin - self.startup - held;
                self.standing_at = None;
                gait_time = held;
            }
            Some(held) => gait_time = held,
            None if follow.stand && running => {
                let after = self.last_gait_time.unwrap_or(gait_time - dt);
                if let Some(moment) = self.schedule.feet_down_after(after) {
                    if moment <= gait_time {
                        self.standing_at = Some(moment);
                        gait_time = moment;
                    }
                }
            }
            None => {}
        }
        let standing = self.standing_at.is_some();
        let walking = running && !standing;
        self.last_gait_time = running.then_some(gait_time);
        let (roll, pitch, yaw) = estimate.attitude.euler_angles();
        let heading = self.heading.get_or_insert(yaw);
        if walking {
            *heading += follow.velocity.yaw_rate * dt;
            self.follower.stepped(&follow.velocity, dt);
        }
        let heading = *heading;
        let entering_stand = standing && !self.was_standing;
        let leaving_stand = !standing && self.was_standing;
        self.was_standing = standing;
        let correction = match self.needs.posture_feedback {
            false => [0.0; 3],
            true => {
                let heading_error =
                    (yaw - heading + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
                let mut error = [roll, pitch, heading_error];
                // Standing on command, on its integral alone: on four feet the leg-vector loop
                // turns the body as a whole with the correction, and the proportional path (gain
                // kp ≈ 6 through the joints' lag) keeps a robot that a walk left moving bouncing
                // (docs/control.md). The proportional part is folded into the integral at the
                // change, both ways, so that the correction does not jump.
                if (entering_stand || leaving_stand) && self.gains.ki > 0.0 {
                    let sign = if entering_stand { 1.0 } else { -1.0 };
                    for (integral, e) in self.integral.iter_mut().zip(error) {
                        *integral += sign * self.gains.kp / self.gains.ki * e;
                    }
                }
                if standing {
                    // Four planted feet cannot turn the body: the heading is wherever it stands.
                    self.heading = Some(yaw);
                    error[2] = 0.0;
                }
                let mut c = [0.0; 3];
                let gains = if standing { PostureGains { kp: 0.0, ..self.gains } } else { self.gains };
                for k in 0..3 {
                    let unclamped = -(gains.kp * error[k] + gains.ki * (self.integral[k] + error[k] * dt));
                    // Anti-windup: integrate only while the correction is not saturated.
                    if unclamped.abs() < self.gains.max_correction {
                        self.integral[k] += error[k] * dt;
                    }
                    c[k] = (-(gains.kp * error[k] + gains.ki * self.integral[k]))
                        .clamp(-self.gains.max_correction, self.gains.max_correction);
                }
                c
            }
        };
        let attitude = Rotation3::from_euler_angles(correction[0], correction[1], correction[2]);

        // Foot points in the ground frame: nominal plus the trajectory (centred on nominal).
        let mut feet = self.stance.feet;
        let mut feet_velocity = [Vector3::zeros(); 4];
        let mut swing = [false; 4];
        if running {
            let along = |length: f64| GaitSchedule {
                gait: QuinticGait { step_length: length, ..self.schedule.gait },
                ..self.schedule
            };
            for id in LegId::ALL {
                // The quintic step (eq. 23, 24) along each axis of the leg's step vector.
                let step = self.follower.limits().step(id, &follow.velocity);
                let (sx, sy) = (along(step.x).sample(id, gait_time), along(step.y).sample(id, gait_time));
                feet[id as usize] += Vector3::new(sx.x.pos - step.x / 2.0, sy.x.pos - step.y / 2.0, sx.z.pos);
                feet_velocity[id as usize] = Vector3::new(sx.x.vel, sy.x.vel, sx.z.vel);
                swing[id as usize] = sx.swing && !standing;
            }
        }
        let targets = foot_targets_in_leg_frames(robot, self.stance.body_height, &attitude, &feet);
        let mut q_desired = [0.0; 12];
        let mut rate_desired = [0.0; 12];
        let mut foot_targets = [Vector3::zeros(); 4];
        let mut q_paper = [JointAngles::zeros(); 4];
        for id in LegId::ALL {
            let leg = robot.leg(id);
            let target = targets[id as usize];
            let q: JointAngles =
                crate::paper::kinematics::inverse_kinematics_in_leg_frame(&leg.lengths, &leg.limits, &target)?;
            let q_urdf = leg.urdf_from_paper(&q);
            // q̇_d = J⁻¹·ṗ_d: the foot's planned velocity relative to the hip, in the leg frame.
            let rate = if self.needs.rate_feedforward {
                let v_leg = leg.frame.vector_to_leg(&(attitude.inverse() * feet_velocity[id as usize]));
                let j = crate::paper::kinematics::foot_jacobian_in_leg_frame(&leg.lengths, &q);
                j.try_inverse().map(|ji| leg.urdf_from_paper(&(ji * v_leg))).unwrap_or_else(JointAngles::zeros)
            } else {
                JointAngles::zeros()
            };
            for k in 0..3 {
                q_desired[id as usize * 3 + k] = q_urdf[k];
                rate_desired[id as usize * 3 + k] = rate[k];
            }
            foot_targets[id as usize] = leg.frame.point_to_body(&target);
            q_paper[id as usize] = q;
        }
        let torque_ff = self.load.torques(robot, &q_paper, &foot_targets, swing.map(|s| !s), &estimate.attitude);
        let plan = Plan {
            q_desired,
            rate_desired,
            foot_targets,
            torque_ff,
            phase: if running { self.schedule.leg_phase(LegId::Lf, gait_time) } else { 0.0 },
            swing,
            walking,
            correction,
            velocity: follow.velocity,
            clamped: follow.clamped,
            standing,
            heading: self.heading.unwrap_or(yaw),
            command: self.follower.request().0,
            command_source: self.follower.request().1,
            command_target: self.follower.target(),
            commands_applied: self.follower.stats().applied,
        };
        self.last_plan = Some(plan);
        Ok(plan)
    }

    /// The most recent successful plan.
    pub fn last_plan(&self) -> Option<&Plan> {
        self.last_plan.as_ref()
    }
}
