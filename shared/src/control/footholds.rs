//! Where each foot goes, tick by tick, once the gait's clock has said which legs swing.
//!
//! Two ways, chosen by `gait.placement.mode` ([`PlacementMode`]):
//! - **paper**: the quintic of eq. 23/24 on the clock alone. Each swing ends at its planned point
//!   at its planned time, each stance starts and ends at zero speed relative to the hip (the
//!   paper's run keeps this, so its figures stay reproducible);
//! - **placed**: each foot lands where the body's *estimated* velocity needs it, stands at the
//!   body's speed and touches down on contact (docs/control.md, "Foot placement").
//!
//! Positions are offsets from the leg's nominal foot point in the ground frame {G} (x forward,
//! y left, z along the ground's normal, m); velocities are their rates in {G}, m/s.
//!
//! Placed, per leg:
//! - **swing** (the clock's): from the lift-off point to the landing point, horizontally a
//!   quintic leaving and arriving at the stance's speed, vertically the blend between the two
//!   heights with the paper's bump of eq. 26 on top. The landing point is the neutral point of
//!   the commanded step, `step/2`, plus `(T_st/2 + k)·(v − v_cmd)`: the neutral point of the
//!   body's estimated velocity `v` and Raibert's feedback `k·(v − v_cmd)`, `k` a fraction of the
//!   body's pendulum time `√(h/g)`. It is worked out again every tick, so a push moves it while
//!   the foot is in the air (the planner hands in `v` without the trot's sway). Once the swing
//!   is under way its landing point moves along the heading at most at `landing_rate`; sideways
//!   at once;
//! - **early touch-down**: a swing foot in contact in its falling half is a stance foot from
//!   then on, where it is;
//! - **reaching down**: a swing that reaches its end without contact is given
//!   `touch_down_grace` (the joints' lag), then goes on down at `reach_down_speed` to
//!   `reach_down_limit` below its landing point, and stands once in contact;
//! - **stance**: the foot moves at the commanded body velocity's step rate, `−step/T_st`, less
//!   `stance_follow` times the velocity error, from wherever it touched down (no zero-speed
//!   ends: the body does not stop every half period),
//!   taken up over the first stance after a stand; a swing leaves at the speed its foot had;
//! - **height and level**: the stance feet move together along the ground's normal at
//!   `(h_est − h)/height_time_constant`, so that the body stands at its nominal height `h` over
//!   the ground the estimator measures, and each goes to the stance feet's common level within a
//!   quarter stance: the feet stay on the plane of {G}, where the posture loop's correction
//!   turns the body (a foot left where it met a step would take the correction up instead). A
//!   swing lands at that level.

use crate::paper::trajectory::{quintic_blend, GaitSchedule};
use crate::robot::LegId;
use nalgebra::{Vector2, Vector3};

/// How the feet are placed (`gait.placement.mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlacementMode {
    /// Eq. 23/24 on the gait's clock.
    Paper,
    /// Landing from the velocity error, stance at the body's speed, touch-down on contact.
    Placed,
}

impl PlacementMode {
    pub fn name(self) -> &'static str {
        match self {
            PlacementMode::Paper => "paper",
            PlacementMode::Placed => "placed",
        }
    }
}

/// `gait.placement`: SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlacementSettings {
    pub mode: PlacementMode,
    /// Raibert's `k`, s: landing offset per m/s of velocity error, besides the neutral point's
    /// `T_st/2`.
    pub feedback: f64,
    /// How fast a swing that found no ground goes on down, m/s.
    pub reach_down_speed: f64,
    /// How far below its landing point it goes at most, m.
    pub reach_down_limit: f64,
    /// How long after the swing's end a foot not yet in contact is given before it reaches
    /// down, s: the joints' tracking lag (a swing foot lands a few tens of ms after its target).
    pub touch_down_grace: f64,
    /// Time constant with which the body's height over the ground returns to the nominal one
    /// through the stance feet, s.
    pub height_time_constant: f64,
    /// Largest horizontal landing offset from the nominal foot point, m (the inverse kinematics
    /// still shortens a target the joints do not reach).
    pub max_offset: f64,
    /// How fast a swing's landing point may move along the heading once the swing is under way,
    /// m/s (a swing takes the correction of its lift-off whole; sideways it follows at once).
    pub landing_rate: f64,
    /// The share of the velocity error `v − v_cmd` the stance feet follow, 0–1: they move at
    /// `−(v_cmd + stance_follow·(v − v_cmd))` relative to the hip instead of holding the
    /// commanded speed against a push.
    pub stance_follow: f64,
}

impl PlacementSettings {
    /// The paper's feet.
    pub const PAPER: PlacementSettings = PlacementSettings {
        mode: PlacementMode::Paper,
        feedback: 0.0,
        reach_down_speed: 0.0,
        reach_down_limit: 0.0,
        touch_down_grace: 0.0,
        height_time_constant: 1.0,
        max_offset: 0.0,
        landing_rate: 0.0,
        stance_follow: 0.0,
    };
}

/// What a leg is doing.
#[derive(Debug, Clone, Copy, PartialEq)]
enum LegPhase {
    /// On the ground (or, before the first swing, standing where it was put).
    Stance,
    /// In the air from `lift_off` (offset, {G}), which it left at `lift_velocity` (horizontal,
    /// m/s in {G}: the stance's rate, or zero after a stand).
    Swing { lift_off: Vector3<f64>, lift_velocity: Vector3<f64> },
    /// The clock's swing is over and the foot has not found the ground: going on down from
    /// height `from` (m, {G}).
    Reaching { from: f64 },
}

/// One leg's input for a tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegInput {
    /// The leg's step vector for the commanded velocity, m in {G} ([`crate::control::command::StepLimits::step`]).
    pub step: Vector2<f64>,
    /// The estimator's contact for this foot.
    pub contact: bool,
}

/// What a tick gives each foot.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FootPlan {
    /// Offset from the nominal foot point, m in {G}.
    pub offset: Vector3<f64>,
    /// Its rate, m/s in {G}.
    pub velocity: Vector3<f64>,
    /// In the air (the clock's swing, or reaching down for the ground).
    pub swing: bool,
    /// Where this swing is to land (offset, from the hip where it is now: the point on the
    /// ground), for the viewer; the current offset in stance.
    pub landing: Vector3<f64>,
}

/// Counters over the run.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct FootholdStats {
    /// Swings that met the ground before their end.
    pub early_touch_downs: u64,
    /// Swings that found no ground at their end and reached down.
    pub late_touch_downs: u64,
    /// Reaches that went to their limit without finding the ground.
    pub reach_limits: u64,
    /// Stance feet that lost contact for good (the clock's stance, no contact for 20 ms).
    pub lost_contacts: u64,
}

/// A stance foot counts as lost after this long without contact, s: the stance force flickers
/// across the contact threshold for a few ms (docs/robustness.md).
const LOST_CONTACT_S: f64 = 0.020;

/// The time constant with which a stance foot goes to the stance feet's level, in stance times.
const LEVEL_PER_STANCE: f64 = 0.25;

/// Weight of each touch-down in the running mean of how far above its landing point a foot
/// meets flat ground.
const GIVE_WEIGHT: f64 = 0.25;

/// A touch-down counts as late when the foot reached this far below its landing point, m.
const LATE_BY_M: f64 = 0.001;

/// The feet's state; call [`Footholds::step`] once per tick while walking.
#[derive(Debug, Clone)]
pub struct Footholds {
    settings: PlacementSettings,
    phase: [LegPhase; 4],
    offset: [Vector3<f64>; 4],
    /// How long each stance foot has been without contact, s.
    no_contact: [f64; 4],
    lost: [bool; 4],
    stats: FootholdStats,
    /// How far above its landing point each swing foot meets the ground, m: its leg's
    /// give under load (a running mean over touch-downs).
    give: [f64; 4],
    /// Each foot's planned velocity at the last tick, m/s in {G}.
    last_velocity: [Vector3<f64>; 4],
    /// Time walked since the last stand, s.
    walked: f64,
    /// Each leg's landing correction as its swing has it so far, m in {G}.
    landing_correction: [Vector2<f64>; 4],
}

impl Footholds {
    pub fn new(settings: PlacementSettings) -> Self {
        Footholds {
            settings,
            phase: [LegPhase::Stance; 4],
            offset: [Vector3::zeros(); 4],
            no_contact: [0.0; 4],
            lost: [false; 4],
            stats: FootholdStats::default(),
            give: [0.0; 4],
            last_velocity: [Vector3::zeros(); 4],
            walked: 0.0,
            landing_correction: [Vector2::zeros(); 4],
        }
    }

    pub fn settings(&self) -> &PlacementSettings {
        &self.settings
    }

    pub fn stats(&self) -> &FootholdStats {
        &self.stats
    }

    /// Every foot back on its nominal point (a gait that begins again from a stand).
    pub fn reset(&mut self) {
        self.phase = [LegPhase::Stance; 4];
        self.offset = [Vector3::zeros(); 4];
        self.no_contact = [0.0; 4];
        self.lost = [false; 4];
        self.last_velocity = [Vector3::zeros(); 4];
        self.walked = 0.0;
        self.landing_correction = [Vector2::zeros(); 4];
    }

    /// One tick of `schedule` at gait time `gait_time` (s), `dt` after the last, with the body's
    /// velocity error `velocity_error = v − v_cmd` in the heading frame (m/s) and its height
    /// error `height_error = h_est − h` (m).
    pub fn step(
        &mut self,
        schedule: &GaitSchedule,
        gait_time: f64,
        legs: &[LegInput; 4],
        velocity_error: Vector2<f64>,
        height_error: f64,
        dt: f64,
    ) -> [FootPlan; 4] {
        let gait = schedule.gait;
        let (t_swing, t_stance) = (gait.swing_time(), gait.stance_time());
        self.walked += dt;
        let s = &self.settings;
        let lead = t_stance / 2.0 + s.feedback;
        let mut correction = velocity_error * lead;
        if correction.norm() > s.max_offset {
            correction *= s.max_offset / correction.norm();
        }
        // Where the ground is in {G}: the stance feet's mean height.
        let ground = self.stance_level().unwrap_or(0.0);
        let mut plans = [FootPlan::default(); 4];
        for id in LegId::ALL {
            let i = id as usize;
            let input = legs[i];
            let cycle = schedule.leg_cycle_time(id, gait_time);
            let clock_swing = cycle < t_swing;
            // From a stand the stance feet take up the body's speed over the first stance: at
            // once, the stance pair's jolt threw the first swing 40 % higher than the rest.
            // The stance legs held at the commanded speed brake the body against a push as hard
            // as their joints can; a share of the body's velocity error may be given way to.
            let stance_rate =
                -input.step / t_stance * (self.walked / t_stance).min(1.0) - velocity_error * s.stance_follow;
            let lifting = clock_swing && !matches!(self.phase[i], LegPhase::Swing { .. }) && cycle < t_swing / 2.0;
            // A swing's target moves with its landing point, by nearly the whole of a change late
            // in the swing. Along the heading an unlimited change puts the target a landing offset
            // ahead of the foot in one tick after a push; the foot meets the ground behind it and
            // stands pressing on to it, which throws the body off all four feet (docs/control.md,
            // "Foot placement"). Sideways that same jump is what catches the roll.
            let c = &mut self.landing_correction[i];
            if lifting {
                *c = correction;
            } else {
                let most = s.landing_rate * dt;
                *c = Vector2::new(c.x + (correction.x - c.x).clamp(-most, most), correction.y);
            }
            let landing = Vector3::new(input.step.x / 2.0 + c.x, input.step.y / 2.0 + c.y, ground);
            // The clock's swing began: lift off from wherever the foot is.
            if lifting {
                if matches!(self.phase[i], LegPhase::Reaching { .. }) {
                    self.stats.reach_limits += 1;
                }
                let v = self.last_velocity[i];
                self.phase[i] =
                    LegPhase::Swing { lift_off: self.offset[i], lift_velocity: Vector3::new(v.x, v.y, 0.0) };
                self.lost[i] = false;
                self.no_contact[i] = 0.0;
            }
            let mut plan = FootPlan { landing, ..FootPlan::default() };
            match self.phase[i] {
                LegPhase::Swing { lift_off, lift_velocity } if clock_swing => {
                    let progress = cycle / t_swing;
                    if input.contact && progress > 0.5 {
                        // The stance legs give under load, so on flat ground a foot meets the
                        // ground about that much above its landing point (learned from the
                        // touch-downs): only what is above that counts as early. The foot stands
                        // where it met the ground and goes to the stance feet's level from there.
                        let above = self.offset[i].z - landing.z;
                        if above - self.give[i] > (0.25 * gait.step_height).max(LATE_BY_M) {
                            self.stats.early_touch_downs += 1;
                        }
                        self.give[i] += GIVE_WEIGHT * (above.max(0.0) - self.give[i]);
                        self.phase[i] = LegPhase::Stance;
                        plan.velocity = Vector3::new(stance_rate.x, stance_rate.y, 0.0);
                        self.offset[i] += plan.velocity * dt;
                    } else {
                        // Horizontally from lift-off to landing at the stance's rate at both ends
                        // (so the foot lands moving with the ground under it); vertically the
                        // blend between the two heights and the paper's bump.
                        let rate = Vector3::new(stance_rate.x, stance_rate.y, 0.0);
                        let (xy, vxy) = hermite(lift_off, lift_velocity, landing, rate, progress, t_swing);
                        let (b, db, _) = quintic_blend(progress);
                        let bump = gait.sample(cycle).z;
                        let z = lift_off.z + (landing.z - lift_off.z) * b + bump.pos;
                        let vz = (landing.z - lift_off.z) * db / t_swing + bump.vel;
                        self.offset[i] = Vector3::new(xy.x, xy.y, z);
                        plan.velocity = Vector3::new(vxy.x, vxy.y, vz);
                        plan.swing = true;
                        // The landing point moves against the hip at the stance's rate until the
                        // touch-down: where it lies now.
                        plan.landing = landing - rate * (t_swing - cycle);
                    }
                }
                LegPhase::Swing { .. } => {
                    // The clock's stance began with the foot not yet on the ground: it is given
                    // the joints' tracking lag before it reaches down for it.
                    if input.contact {
                        self.phase[i] = LegPhase::Stance;
                    } else if cycle - t_swing >= s.touch_down_grace {
                        self.phase[i] = LegPhase::Reaching { from: self.offset[i].z };
                    } else {
                        plan.velocity = Vector3::new(stance_rate.x, stance_rate.y, 0.0);
                        self.offset[i] += plan.velocity * dt;
                    }
                }
                _ => {}
            }
            match self.phase[i] {
                LegPhase::Reaching { from } => {
                    let floor = -s.reach_down_limit;
                    let down = if self.offset[i].z > floor { s.reach_down_speed } else { 0.0 };
                    plan.velocity = Vector3::new(stance_rate.x, stance_rate.y, -down);
                    self.offset[i] += plan.velocity * dt;
                    self.offset[i].z = self.offset[i].z.max(floor);
                    plan.swing = !input.contact;
                    if input.contact {
                        // The joints lag the target: the foot met the ground about the lag's
                        // worth of travel above where the target has got to.
                        self.offset[i].z = (self.offset[i].z + s.reach_down_speed * s.touch_down_grace).min(from);
                        // A foot that had to reach more than a millimetre found the ground late
                        // (at the swing's end the contact force takes a tick or two to build).
                        if from - self.offset[i].z > LATE_BY_M {
                            self.stats.late_touch_downs += 1;
                        }
                        self.phase[i] = LegPhase::Stance;
                    }
                }
                LegPhase::Stance if !plan.swing && plan.velocity == Vector3::zeros() => {
                    plan.velocity = Vector3::new(stance_rate.x, stance_rate.y, 0.0);
                    self.offset[i] += plan.velocity * dt;
                    self.no_contact[i] = if input.contact { 0.0 } else { self.no_contact[i] + dt };
                    if self.no_contact[i] >= LOST_CONTACT_S && !self.lost[i] {
                        self.lost[i] = true;
                        self.stats.lost_contacts += 1;
                    }
                }
                _ => {}
            }
            plan.offset = self.offset[i];
            if !plan.swing {
                plan.landing = plan.offset;
            }
            plans[i] = plan;
        }
        // The body to its height over the ground, through the stance feet together; and each
        // stance foot to their common level, so that the feet stay on the plane of {G}: a
        // foot kept where it met a step tilts {G} against the ground, and the posture loop's
        // correction, which turns the body in {G}, would be taken up by the feet instead.
        if let (Some(level), true) = (self.stance_level(), s.height_time_constant > 0.0 && height_error.is_finite()) {
            for i in (0..4).filter(|&i| self.phase[i] == LegPhase::Stance) {
                let rate =
                    height_error / s.height_time_constant + (level - self.offset[i].z) / (t_stance * LEVEL_PER_STANCE);
                self.offset[i].z += rate * dt;
                plans[i].offset.z = self.offset[i].z;
                plans[i].velocity.z += rate;
                plans[i].landing = plans[i].offset;
            }
        }
        self.last_velocity = plans.map(|p| p.velocity);
        plans
    }

    /// The stance feet's mean height in {G}, m (`None` with every foot in the air).
    fn stance_level(&self) -> Option<f64> {
        let (mut sum, mut n) = (0.0, 0usize);
        for i in (0..4).filter(|&i| self.phase[i] == LegPhase::Stance) {
            sum += self.offset[i].z;
            n += 1;
        }
        (n > 0).then(|| sum / n as f64)
    }

    /// The start-up stand, every foot down: only the height loop acts, so that the trot's first
    /// swing lifts from the height the others will (a body left to sag over the stand lifted
    /// its first swing a third higher than the rest).
    pub fn stand(&mut self, height_error: f64, dt: f64) -> [FootPlan; 4] {
        self.phase = [LegPhase::Stance; 4];
        let rate = if self.settings.height_time_constant > 0.0 && height_error.is_finite() {
            height_error / self.settings.height_time_constant
        } else {
            0.0
        };
        for offset in &mut self.offset {
            offset.z += rate * dt;
        }
        self.last_velocity = [Vector3::zeros(); 4];
        self.walked = 0.0;
        self.offset.map(|offset| FootPlan {
            offset,
            velocity: Vector3::new(0.0, 0.0, rate),
            swing: false,
            landing: offset,
        })
    }

    /// The feet held where they are (a stand on command: the gait's clock stopped).
    pub fn holding(&mut self) -> [FootPlan; 4] {
        self.last_velocity = [Vector3::zeros(); 4];
        self.walked = 0.0;
        self.offset.map(|offset| FootPlan { offset, velocity: Vector3::zeros(), swing: false, landing: offset })
    }

    /// Whether `leg`'s stance foot has lost contact (reported in the stats; its swing starts on
    /// the clock as usual).
    pub fn lost_contact(&self, leg: LegId) -> bool {
        self.lost[leg as usize]
    }
}

/// The quintic from `p0` moving at `v0` to `p1` moving at `v1` over `duration` (s), at rest in
/// acceleration at both ends, at `s` in [0, 1] of it: position and velocity.
pub fn hermite(
    p0: Vector3<f64>,
    v0: Vector3<f64>,
    p1: Vector3<f64>,
    v1: Vector3<f64>,
    s: f64,
    duration: f64,
) -> (Vector3<f64>, Vector3<f64>) {
    let (s2, s3, s4, s5) = (s * s, s * s * s, s.powi(4), s.powi(5));
    let h0 = 1.0 - 10.0 * s3 + 15.0 * s4 - 6.0 * s5;
    let h1 = s - 6.0 * s3 + 8.0 * s4 - 3.0 * s5;
    let h4 = -4.0 * s3 + 7.0 * s4 - 3.0 * s5;
    let h5 = 10.0 * s3 - 15.0 * s4 + 6.0 * s5;
    let d0 = -30.0 * s2 + 60.0 * s3 - 30.0 * s4;
    let d1 = 1.0 - 18.0 * s2 + 32.0 * s3 - 15.0 * s4;
    let d4 = -12.0 * s2 + 28.0 * s3 - 15.0 * s4;
    let d5 = 30.0 * s2 - 60.0 * s3 + 30.0 * s4;
    let position = p0 * h0 + v0 * (duration * h1) + v1 * (duration * h4) + p1 * h5;
    let velocity = (p0 * d0 + p1 * d5) / duration + v0 * d1 + v1 * d4;
    (position, velocity)
}

#[cfg(test)]
#[path = "footholds_tests.rs"]
mod tests;
