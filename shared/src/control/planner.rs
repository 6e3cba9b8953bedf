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
use crate::control::footholds::{FootPlan, Footholds, LegInput, PlacementMode, PlacementSettings};
use crate::control::lean::SlopeLean;
use crate::control::stance_load::StanceLoad;
use crate::control::sway::SwayFilter;
use crate::paper::kinematics::{IkError, JointAngles};
use crate::paper::posture::{foot_targets_in_leg_frames, NominalStance};
use crate::paper::trajectory::{GaitSchedule, QuinticGait};
use crate::robot::{LegId, RobotModel};
use nalgebra::{Rotation3, Vector2, Vector3};

/// What the posture loop holds the body to (`control.posture.reference`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PostureReference {
    /// Level against gravity (the paper's).
    Level,
    /// Parallel to the ground under the feet, as the estimator fits it.
    Terrain,
}

/// Posture PI gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PostureGains {
    /// rad of correction per rad of attitude error.
    pub kp: f64,
    /// rad of correction per rad·s of integrated error.
    pub ki: f64,
    /// Largest correction, rad.
    pub max_correction: f64,
    pub reference: PostureReference,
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
    /// Where each swing foot is to land, body frame, m (on the ground where the body is now; the
    /// foot target in stance).
    pub landings: [Vector3<f64>; 4],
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
    /// Feet placed from the estimated velocity and contacts when `gait.placement.mode` is
    /// `placed` ([`crate::control::footholds`]); on the gait's clock otherwise (open loop).
    pub foot_placement: bool,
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
    footholds: Footholds,
    /// The estimated velocity over the last gait period, for the landing points.
    sway: SwayFilter,
    /// Ticks on which a foot target was pulled back toward the nominal stance to what its joints
    /// reach.
    reach_limited_ticks: u64,
    lean: SlopeLean,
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
            footholds: Footholds::new(PlacementSettings::PAPER),
            sway: SwayFilter::default(),
            reach_limited_ticks: 0,
            // The slope under the robot changes over strides, not ticks.
            lean: SlopeLean::new(schedule.gait.period),
        }
    }

    /// The same planner placing its feet with `settings` (the paper's eq. 23/24 by default).
    pub fn with_placement(mut self, settings: PlacementSettings) -> Self {
        self.footholds = Footholds::new(settings);
        self
    }

    /// The feet's counters.
    pub fn foothold_stats(&self) -> &crate::control::footholds::FootholdStats {
        self.footholds.stats()
    }

    /// Ticks on which a target was pulled back to what the joints reach.
    pub fn reach_limited_ticks(&self) -> u64 {
        self.reach_limited_ticks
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
        self.footholds.reset();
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
                let (roll_ref, pitch_ref) = match self.gains.reference {
                    PostureReference::Level => (0.0, 0.0),
                    PostureReference::Terrain => ground_roll_pitch(&estimate.ground_normal, yaw),
                };
                let mut error = [roll - roll_ref, pitch - pitch_ref, heading_error];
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
        let mut landings = self.stance.feet;
        let placed = self.needs.foot_placement && self.footholds.settings().mode == PlacementMode::Placed;
        // The estimate is over the ground, the stance over the foot spheres' centres.
        let radius = LegId::ALL.iter().map(|&id| robot.leg(id).foot_radius).sum::<f64>() / 4.0;
        let height_error = estimate.height - radius - self.stance.body_height;
        if placed {
            let plans: [FootPlan; 4] = if !running {
                self.footholds.stand(height_error, dt)
            } else if standing {
                self.footholds.holding()
            } else {
                let legs = LegId::ALL.map(|id| LegInput {
                    step: self.follower.limits().step(id, &follow.velocity),
                    contact: estimate.contacts[id as usize],
                });
                // The body's estimated velocity in the heading frame against the commanded one,
                // without the trot's sway (`sway.rs`).
                let (c, s) = (yaw.cos(), yaw.sin());
                let v = estimate.velocity;
                let v_heading = Vector2::new(c * v.x + s * v.y, -s * v.x + c * v.y);
                let period_ticks = (self.schedule.gait.period / dt).round() as usize;
                let error =
                    self.sway.update(v_heading, period_ticks) - Vector2::new(follow.velocity.vx, follow.velocity.vy);
                self.footholds.step(&self.schedule, gait_time, &legs, error, height_error, dt)
            };
            for id in LegId::ALL {
                let i = id as usize;
                feet[i] += plans[i].offset;
                landings[i] += plans[i].landing;
                feet_velocity[i] = plans[i].velocity;
                swing[i] = plans[i].swing;
            }
        } else if running {
            let along = |length: f64| GaitSchedule {
                gait: QuinticGait { step_length: length, ..self.schedule.gait },
                ..self.schedule
            };
            for id in LegId::ALL {
                // The quintic step (eq. 23, 24) along each axis of the leg's step vector.
                let step = self.follower.limits().step(id, &follow.velocity);
                let (sx, sy) = (along(step.x).sample(id, gait_time), along(step.y).sample(id, gait_time));
                feet[id as usize] += Vector3::new(sx.x.pos - step.x / 2.0, sy.x.pos - step.y / 2.0, sx.z.pos);
                // Eq. 23's end: step/2 ahead of the hip (at the touch-down).
                landings[id as usize] += if sx.swing {
                    Vector3::new(step.x / 2.0, step.y / 2.0, 0.0)
                } else {
                    feet[id as usize] - landings[id as usize]
                };
                feet_velocity[id as usize] = Vector3::new(sx.x.vel, sy.x.vel, sx.z.vel);
                swing[id as usize] = sx.swing && !standing;
            }
        }
        if !running {
            self.sway.reset();
            landings = feet;
        }
        if self.needs.posture_feedback && self.gains.reference == PostureReference::Terrain {
            // Lean into the slope (crate::control::lean).
            let com_height = self.stance.body_height + self.load.com_in_body.z;
            let shift = self.lean.offset(ground_roll_pitch(&estimate.ground_normal, yaw), com_height, dt);
            for point in feet.iter_mut().chain(landings.iter_mut()) {
                point.x += shift.x;
                point.y += shift.y;
            }
        }
        let landings = foot_targets_in_leg_frames(robot, self.stance.body_height, &attitude, &landings);
        let mut targets = foot_targets_in_leg_frames(robot, self.stance.body_height, &attitude, &feet);
        let mut limited = false;
        let mut q_desired = [0.0; 12];
        let mut rate_desired = [0.0; 12];
        let mut foot_targets = [Vector3::zeros(); 4];
        let mut q_paper = [JointAngles::zeros(); 4];
        for id in LegId::ALL {
            let leg = robot.leg(id);
            let ik = |t: &Vector3<f64>| {
                crate::paper::kinematics::inverse_kinematics_in_leg_frame(&leg.lengths, &leg.limits, t)
            };
            let mut pulled_back = false;
            let q: JointAngles = match ik(&targets[id as usize]) {
                Ok(q) => q,
                Err(e) => {
                    // Pulled back toward the nominal stance's target (no correction, no step)
                    // as far as the joints need: the posture and the placement are limited by
                    // the legs' reach, not refused.
                    let nominal = foot_targets_in_leg_frames(
                        robot,
                        self.stance.body_height,
                        &Rotation3::identity(),
                        &self.stance.feet,
                    )[id as usize];
                    let wanted = targets[id as usize];
                    let (mut reach, mut best) = (0.0, ik(&nominal).map_err(|_| e)?);
                    let mut span = 0.5;
                    for _ in 0..12 {
                        let trial = reach + span;
                        if let Ok(q) = ik(&(nominal + (wanted - nominal) * trial)) {
                            (reach, best) = (trial, q);
                        }
                        span /= 2.0;
                    }
                    targets[id as usize] = nominal + (wanted - nominal) * reach;
                    pulled_back = true;
                    limited = true;
                    best
                }
            };
            let target = targets[id as usize];
            let q_urdf = leg.urdf_from_paper(&q);
            // q̇_d = J⁻¹·ṗ_d: the foot's planned velocity relative to the hip, in the leg frame.
            // Not for a target pulled back to the joints' reach: it is not on the planned path,
            // and at the edge of the workspace J is near singular (Solo-12's 1000-N·m drives
            // threw the robot off a slope on such a rate).
            let rate = if self.needs.rate_feedforward && !pulled_back {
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
        self.reach_limited_ticks += limited as u64;
        let torque_ff = self.load.torques(robot, &q_paper, &foot_targets, swing.map(|s| !s), &estimate.attitude);
        let plan = Plan {
            q_desired,
            rate_desired,
            foot_targets,
            landings: LegId::ALL.map(|id| robot.leg(id).frame.point_to_body(&landings[id as usize])),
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

/// Roll and pitch (rad, the body's Euler convention) of a body with heading `yaw` lying parallel
/// to the ground of unit normal `normal` (world frame): `Ry(pitch)·Rx(roll)·ẑ` is the normal in
/// the heading frame.
pub fn ground_roll_pitch(normal: &Vector3<f64>, yaw: f64) -> (f64, f64) {
    let (c, s) = (yaw.cos(), yaw.sin());
    let n = Vector3::new(c * normal.x + s * normal.y, -s * normal.x + c * normal.y, normal.z);
    let pitch = n.x.atan2(n.z);
    let roll = (-n.y).atan2((n.x * n.x + n.z * n.z).sqrt());
    (roll, pitch)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ground_attitude_of_a_slope_is_the_body_lying_on_it() {
        // Rising 10° along +x: the body lying on it is nose up (negative pitch).
        let a = 10f64.to_radians();
        let (roll, pitch) = ground_roll_pitch(&Vector3::new(-a.sin(), 0.0, a.cos()), 0.0);
        assert!(roll.abs() < 1e-12 && (pitch + a).abs() < 1e-12, "{roll} {pitch}");
        // The same slope seen with the body turned 90° left: it rises to the body's right.
        let (roll, pitch) = ground_roll_pitch(&Vector3::new(-a.sin(), 0.0, a.cos()), std::f64::consts::FRAC_PI_2);
        assert!(pitch.abs() < 1e-12, "{pitch}");
        // The body's ZYX attitude (yaw, pitch 0, roll) maps its z onto the normal.
        let r = Rotation3::from_euler_angles(roll, 0.0, std::f64::consts::FRAC_PI_2);
        assert!((r * Vector3::z() - Vector3::new(-a.sin(), 0.0, a.cos())).norm() < 1e-12);
    }
}
