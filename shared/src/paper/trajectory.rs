//! Quintic foot trajectories (paper section 3, eq. 20–27) and the gait schedule (which leg swings
//! when: the paper's trot by default, a pace, a walk or any phase pattern from the config).
//!
//! A foot's trajectory is given in its **hip-aligned gait frame**: `x` forward along the body's x
//! axis, `z` up along the body's z axis, both relative to the foot's lift-off point (m). Over one
//! gait period `T` the foot swings (in the air) for `(1 − duty)·T`, then stands for `duty·T`:
//! - swing: `x` from 0 to `S` (eq. 23), `z` up to `H` at mid-swing and back to 0 (eq. 26);
//! - stance: `x` from `S` back to 0 (eq. 24, with the `S` the paper's second term drops), `z = 0`
//!   (eq. 27).
//!
//! Every piece is the quintic `s ↦ 10s³ − 15s⁴ + 6s⁵`, the unique quintic with zero velocity and
//! acceleration at both ends, so position, velocity and acceleration are continuous over the
//! cycle and vanish at lift-off and touch-down. The paper writes the pieces for duty 0.5 with
//! `t/(T/2)` and `t/(T/4)`; with another duty the swing time `(1 − duty)·T` replaces `T/2`.
//!
//! The paper's text swaps the labels: it substitutes the x conditions (eq. 22) into eq. 21 and
//! the z conditions (eq. 25) into eq. 20. We use eq. 20 for x and eq. 21 for z, as the equations'
//! own variables say.

use crate::robot::LegId;

/// Position, velocity and acceleration of one coordinate (m, m/s, m/s²).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Kinematic1 {
    pub pos: f64,
    pub vel: f64,
    pub acc: f64,
}

/// One sample of a foot trajectory in the gait frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FootSample {
    /// Forward coordinate relative to lift-off, m.
    pub x: Kinematic1,
    /// Height above the ground contact, m.
    pub z: Kinematic1,
    /// True while the foot is in the air.
    pub swing: bool,
}

/// The quintic blend `b(s) = 10s³ − 15s⁴ + 6s⁵` and its first two derivatives in `s`.
pub fn quintic_blend(s: f64) -> (f64, f64, f64) {
    let s2 = s * s;
    let s3 = s2 * s;
    (s3 * (10.0 - 15.0 * s + 6.0 * s2), 30.0 * s2 * (1.0 - 2.0 * s + s2), 60.0 * s * (1.0 - 3.0 * s + 2.0 * s2))
}

/// `amplitude · b((t − t0)/duration)` with time derivatives; `reverse` runs the blend backwards
/// in time, `b((t_end − t)/duration)`, as eq. 24 and the falling half of eq. 26 do.
fn blend_piece(amplitude: f64, t_from_start: f64, duration: f64, reverse: bool) -> Kinematic1 {
    let s = if reverse { 1.0 - t_from_start / duration } else { t_from_start / duration };
    let (b, db, ddb) = quintic_blend(s);
    let direction = if reverse { -1.0 } else { 1.0 };
    Kinematic1 {
        pos: amplitude * b,
        vel: direction * amplitude * db / duration,
        acc: amplitude * ddb / (duration * duration),
    }
}

/// The paper's quintic gait: step length `S`, step height `H`, period `T`, duty factor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuinticGait {
    /// S, m: how far the foot moves forward relative to the hip in one swing.
    pub step_length: f64,
    /// H, m: peak foot height at mid-swing.
    pub step_height: f64,
    /// T, s.
    pub period: f64,
    /// Fraction of the period in stance (0.5 for the paper's trot).
    pub duty: f64,
}

impl QuinticGait {
    /// Swing time, s: `T/2` at duty 0.5.
    pub fn swing_time(&self) -> f64 {
        (1.0 - self.duty) * self.period
    }

    /// Stance time, s.
    pub fn stance_time(&self) -> f64 {
        self.duty * self.period
    }

    /// Body speed the gait produces when the stance feet do not slip: `S / (duty·T)`, m/s
    /// (`2S/T` = 0.06 m/s for the paper's S = 30 mm, T = 1 s).
    pub fn ideal_speed(&self) -> f64 {
        self.step_length / self.stance_time()
    }

    /// The foot's trajectory at time `t` into its own cycle (any real `t`; wrapped to `[0, T)`).
    pub fn sample(&self, t: f64) -> FootSample {
        let t = t.rem_euclid(self.period);
        let t_swing = self.swing_time();
        if t < t_swing {
            let half = t_swing / 2.0;
            let z = if t < half {
                blend_piece(self.step_height, t, half, false) // eq. 26, rising
            } else {
                blend_piece(self.step_height, t - half, half, true) // eq. 26, falling
            };
            FootSample { x: blend_piece(self.step_length, t, t_swing, false), z, swing: true }
        // eq. 23
        } else {
            FootSample {
                x: blend_piece(self.step_length, t - t_swing, self.stance_time(), true), // eq. 24
                z: Kinematic1::default(),                                                // eq. 27
                swing: false,
            }
        }
    }
}

/// Which leg swings when: each leg's cycle start as a fraction of the period (`lf, rf, lh, rh`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GaitPattern {
    /// The paper's trot: diagonal pairs (lf+rh, rf+lh) half a period apart.
    Trot,
    /// Lateral pairs (lf+lh, rf+rh) half a period apart.
    Pace,
    /// One leg at a time, a quarter period apart, in the order lh, lf, rh, rf (needs a duty of at
    /// least 0.75 to keep three feet down).
    Walk,
    /// Phase offsets given in the config.
    Custom([f64; 4]),
}

impl GaitPattern {
    /// Where each leg's cycle (its swing) starts, as a fraction of the period, in `LegId` order.
    pub fn phase_offsets(self) -> [f64; 4] {
        match self {
            GaitPattern::Trot => [0.0, 0.5, 0.5, 0.0],
            GaitPattern::Pace => [0.0, 0.5, 0.0, 0.5],
            GaitPattern::Walk => [0.75, 0.25, 0.0, 0.5],
            GaitPattern::Custom(offsets) => offsets,
        }
    }

    /// The name the config uses.
    pub fn name(self) -> &'static str {
        match self {
            GaitPattern::Trot => "trot",
            GaitPattern::Pace => "pace",
            GaitPattern::Walk => "walk",
            GaitPattern::Custom(_) => "custom",
        }
    }
}

/// The gait's timing for all four legs: one quintic cycle per leg, shifted by its phase offset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitSchedule {
    pub gait: QuinticGait,
    pub pattern: GaitPattern,
}

impl GaitSchedule {
    /// The paper's trot with `gait`'s step, period and duty.
    pub fn trot(gait: QuinticGait) -> Self {
        GaitSchedule { gait, pattern: GaitPattern::Trot }
    }

    /// Where `leg`'s cycle starts, as a fraction of the period (at offset 0 it swings first).
    pub fn phase_offset(&self, leg: LegId) -> f64 {
        self.pattern.phase_offsets()[leg as usize]
    }

    /// Time into `leg`'s own cycle at gait time `t` (s since walking began), in `[0, T)`.
    pub fn leg_cycle_time(&self, leg: LegId, t: f64) -> f64 {
        (t + self.phase_offset(leg) * self.gait.period).rem_euclid(self.gait.period)
    }

    /// Gait phase of `leg` at gait time `t`, in `[0, 1)`.
    pub fn leg_phase(&self, leg: LegId, t: f64) -> f64 {
        self.leg_cycle_time(leg, t) / self.gait.period
    }

    /// Foot trajectory sample of `leg` at gait time `t`.
    pub fn sample(&self, leg: LegId, t: f64) -> FootSample {
        self.gait.sample(self.leg_cycle_time(leg, t))
    }

    /// The first gait time at or after `t` (s) at which no foot is in the air: a swing's start
    /// or end with every other leg in stance. `None` for a pattern that never has one (every
    /// moment of its cycle has a foot in the air).
    pub fn feet_down_after(&self, t: f64) -> Option<f64> {
        const TOLERANCE: f64 = 1e-9;
        let (period, swing) = (self.gait.period, self.gait.swing_time());
        let in_air = |m: f64| {
            LegId::ALL.iter().any(|&leg| {
                let c = self.leg_cycle_time(leg, m);
                c > TOLERANCE && c < swing - TOLERANCE
            })
        };
        // Every leg's swing starts and ends over the next cycle, in time order.
        let mut moments: Vec<f64> = Vec::with_capacity(16);
        for leg in LegId::ALL {
            let start = (t / period + self.phase_offset(leg)).ceil() * period - self.phase_offset(leg) * period;
            for m in [start - period, start, start + swing - period, start + swing, start + period] {
                if m >= t - TOLERANCE {
                    moments.push(m.max(t));
                }
            }
        }
        moments.sort_by(f64::total_cmp);
        moments.into_iter().find(|&m| !in_air(m))
    }

    /// The fewest feet on the ground at any time of the cycle (checked at `samples` instants) and
    /// the gait time at which it first occurs, s.
    pub fn fewest_in_stance(&self, samples: usize) -> (usize, f64) {
        let mut fewest = (usize::MAX, 0.0);
        for k in 0..samples.max(1) {
            let t = self.gait.period * k as f64 / samples.max(1) as f64;
            let standing = LegId::ALL.iter().filter(|&&leg| !self.sample(leg, t).swing).count();
            if standing < fewest.0 {
                fewest = (standing, t);
            }
        }
        fewest
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper_gait() -> QuinticGait {
        QuinticGait { step_length: 0.030, step_height: 0.010, period: 1.0, duty: 0.5 }
    }

    #[test]
    fn boundary_conditions_at_quarter_points() {
        let g = paper_gait();
        let (s, h, t) = (g.step_length, g.step_height, g.period);
        // (time, x, z, x velocity); all accelerations and z velocities are zero there.
        let cases = [(0.0, 0.0, 0.0, 0.0), (t / 4.0, s / 2.0, h, 1.875 * s / (t / 2.0)), (t / 2.0, s, 0.0, 0.0)];
        for (time, x, z, vx) in cases {
            let sample = g.sample(time);
            assert!((sample.x.pos - x).abs() <= 1e-12, "x at {time}: {sample:?}");
            assert!((sample.z.pos - z).abs() <= 1e-12, "z at {time}: {sample:?}");
            assert!((sample.x.vel - vx).abs() <= 1e-12, "x' at {time}: {sample:?}");
            assert!(sample.x.acc.abs() <= 1e-12, "x'' at {time}: {sample:?}");
            assert!(sample.z.vel.abs() <= 1e-12 && sample.z.acc.abs() <= 1e-12, "z' z'' at {time}: {sample:?}");
        }
        // t = T: the end of the stance piece (eq. 24 at t = T) is back at lift-off, at rest.
        let end = blend_piece(s, g.stance_time(), g.stance_time(), true);
        assert!(end.pos.abs() <= 1e-12 && end.vel.abs() <= 1e-12 && end.acc.abs() <= 1e-12, "{end:?}");
        // ... and the cycle wraps there onto the start of the next swing.
        let wrapped = g.sample(t);
        assert!(wrapped.x.pos.abs() <= 1e-12 && wrapped.swing);
    }

    #[test]
    fn matches_the_papers_printed_polynomials() {
        let g = paper_gait();
        let (s, h, t) = (g.step_length, g.step_height, g.period);
        let half = t / 2.0;
        let quarter = t / 4.0;
        for k in 0..=1000 {
            let time = k as f64 * t / 1000.0;
            if time >= t {
                continue;
            }
            let sample = g.sample(time);
            let (x, z) = if time <= half {
                let x = 6.0 * s / half.powi(5) * time.powi(5) - 15.0 * s / half.powi(4) * time.powi(4)
                    + 10.0 * s / half.powi(3) * time.powi(3);
                let tz = if time <= quarter { time } else { half - time };
                let z = 6.0 * h / quarter.powi(5) * tz.powi(5) - 15.0 * h / quarter.powi(4) * tz.powi(4)
                    + 10.0 * h / quarter.powi(3) * tz.powi(3);
                (x, z)
            } else {
                // Eq. 24 with the S restored in its second term.
                let r = t - time;
                (
                    6.0 * s / half.powi(5) * r.powi(5) - 15.0 * s / half.powi(4) * r.powi(4)
                        + 10.0 * s / half.powi(3) * r.powi(3),
                    0.0,
                )
            };
            assert!((sample.x.pos - x).abs() < 1e-12, "x at {time}");
            assert!((sample.z.pos - z).abs() < 1e-12, "z at {time}");
        }
    }

    #[test]
    fn cycle_is_continuous_with_consistent_derivatives() {
        let g = paper_gait();
        // Over a step dt a continuous signal changes by at most (bound of its derivative)·dt.
        // Bounds of the blend: |b'| <= 1.875, |b''| <= 5.78, |b'''| <= 60, scaled by the durations.
        let (s, h) = (g.step_length, g.step_height);
        let (ts, tq) = (g.swing_time(), g.swing_time() / 2.0);
        let max_vel = (1.875 * s / ts).max(1.875 * h / tq);
        let max_acc = (5.78 * s / ts.powi(2)).max(5.78 * h / tq.powi(2));
        let max_jerk = (60.0 * s / ts.powi(3)).max(60.0 * h / tq.powi(3));
        let dt = 1e-5;
        let mut previous = g.sample(0.0);
        for k in 1..=(2.0 * g.period / dt) as usize {
            let t = k as f64 * dt;
            let now = g.sample(t);
            for (a, b) in [(now.x, previous.x), (now.z, previous.z)] {
                assert!((a.pos - b.pos).abs() <= max_vel * dt * 1.01, "position jump at {t}");
                assert!((a.vel - b.vel).abs() <= max_acc * dt * 1.01, "velocity jump at {t}");
                assert!((a.acc - b.acc).abs() <= max_jerk * dt * 1.01, "acceleration jump at {t}");
            }
            previous = now;
        }
        // Velocity is the derivative of position.
        for k in 1..100 {
            let t = k as f64 * 0.0101;
            let h = 1e-6;
            let numeric = (g.sample(t + h).x.pos - g.sample(t - h).x.pos) / (2.0 * h);
            assert!((numeric - g.sample(t).x.vel).abs() < 1e-6, "x' at {t}");
            let numeric = (g.sample(t + h).z.vel - g.sample(t - h).z.vel) / (2.0 * h);
            assert!((numeric - g.sample(t).z.acc).abs() < 1e-4, "z'' at {t}");
        }
    }

    #[test]
    fn diagonal_legs_are_half_a_period_apart() {
        let trot = GaitSchedule::trot(paper_gait());
        for k in 0..200 {
            let t = k as f64 * 0.013;
            let lf = trot.sample(LegId::Lf, t);
            let rh = trot.sample(LegId::Rh, t);
            let rf = trot.sample(LegId::Rf, t);
            let lh = trot.sample(LegId::Lh, t);
            assert_eq!(lf, rh, "diagonal pair lf+rh moves together");
            assert_eq!(rf, lh, "diagonal pair rf+lh moves together");
            let shifted = trot.sample(LegId::Lf, t + 0.5 * trot.gait.period);
            assert!((shifted.x.pos - rf.x.pos).abs() < 1e-12 && (shifted.z.pos - rf.z.pos).abs() < 1e-12);
            assert_ne!(lf.swing, rf.swing, "exactly one pair swings at {t}");
        }
        assert_eq!(trot.fewest_in_stance(1000).0, 2);
    }

    #[test]
    fn a_pace_swings_lateral_pairs_and_a_walk_one_leg_at_a_time() {
        let pace = GaitSchedule { gait: paper_gait(), pattern: GaitPattern::Pace };
        let walk = GaitSchedule { gait: QuinticGait { duty: 0.75, ..paper_gait() }, pattern: GaitPattern::Walk };
        let mut walk_order = Vec::new();
        for k in 0..1000 {
            let t = k as f64 * 1e-3;
            let swinging =
                |s: &GaitSchedule| LegId::ALL.iter().filter(|&&l| s.sample(l, t).swing).copied().collect::<Vec<_>>();
            let p = swinging(&pace);
            assert!(p == [LegId::Lf, LegId::Lh] || p == [LegId::Rf, LegId::Rh], "pace at {t}: {p:?}");
            let w = swinging(&walk);
            assert!(w.len() == 1, "walk at {t}: {w:?}");
            if walk_order.last() != Some(&w[0]) {
                walk_order.push(w[0]);
            }
        }
        assert_eq!(walk_order, [LegId::Lh, LegId::Lf, LegId::Rh, LegId::Rf]);
        assert_eq!(walk.fewest_in_stance(1000).0, 3);
        // A walk at the trot's duty has moments with two legs in the air on one side.
        let short = GaitSchedule { gait: paper_gait(), pattern: GaitPattern::Walk };
        assert_eq!(short.fewest_in_stance(1000).0, 2);
    }

    #[test]
    fn ideal_speed_is_2s_over_t() {
        assert!((paper_gait().ideal_speed() - 0.06).abs() < 1e-15);
    }

    #[test]
    fn every_foot_is_down_at_the_trots_half_periods_and_never_in_an_overlapping_pattern() {
        let trot = GaitSchedule::trot(paper_gait());
        assert_eq!(trot.feet_down_after(0.0), Some(0.0));
        let m = trot.feet_down_after(0.2).unwrap();
        assert!((m - 0.5).abs() < 1e-12, "{m}");
        assert!((trot.feet_down_after(0.5 + 1e-6).unwrap() - 1.0).abs() < 1e-12);
        assert!((trot.feet_down_after(7.3).unwrap() - 7.5).abs() < 1e-9);
        for m in [0.5, 1.0, 7.5] {
            assert!(LegId::ALL.iter().all(|&leg| trot.sample(leg, m).z.pos.abs() < 1e-12), "at {m}");
        }
        let walk = GaitSchedule { gait: QuinticGait { duty: 0.75, ..paper_gait() }, pattern: GaitPattern::Walk };
        let m = walk.feet_down_after(0.1).unwrap();
        assert!((m - 0.25).abs() < 1e-12, "{m}");
        // Swings overlapping by half of each: some foot is always up.
        let overlap = GaitSchedule { gait: paper_gait(), pattern: GaitPattern::Custom([0.0, 0.25, 0.5, 0.75]) };
        assert_eq!(overlap.feet_down_after(0.1), None);
    }
}
