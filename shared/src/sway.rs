//! Keeping a trot's zero-moment point on its support line: the body's sway.
//!
//! In a trot two diagonal feet carry the robot. Point feet on a line can push the body any way
//! but cannot turn it about that line: only gravity and the body's own acceleration can, as soon
//! as the zero-moment point (ZMP) — the centre of mass less `h/g` times its horizontal
//! acceleration — is off the line. With the paper's plan the body stays over the middle of its
//! footprint: each stance begins with the centre of mass behind the new diagonal (its feet are
//! ahead of the hips) and ends ahead of it, and the quintic stance of eq. 24 accelerates the body
//! forward in its first half and slows it in its second, which moves the ZMP farther the same
//! way. The robot tips about the diagonal toward the hind swing foot all through the swing, and
//! that foot lands early and low (`docs/control.md`).
//!
//! The sway moves the body in the ground frame {G}: once along x, so that the centre of mass is
//! over the middle of the footprint, and sideways, periodically, so that the ZMP stays on the
//! line through the stance feet. With the body's height constant this is the cart-table model:
//! the sideways offset `s` obeys `s − (h/g)·s̈ = f(t)`, `f` the sideways place of the line where
//! the ZMP is along x; its one periodic solution is the convolution of `f` with the periodic
//! Green's function `G(u) = cosh((|u| − T/2)/τ) / (2τ·sinh(T/2τ))`, `τ = √(h/g)`, computed once
//! over a period. Where both pairs are down (duty above 0.5) `f` moves from the ending pair's
//! line to the starting pair's at a steady rate. Gaits other than the trot get the x offset only.
//! Lengths in m, times in s, in {G} axes.

use crate::robot::LegId;
use crate::trajectory::{GaitPattern, GaitSchedule};
use nalgebra::Vector3;

/// Standard gravity, m/s².
const GRAVITY: f64 = 9.81;
/// Samples of the sideways path over one period.
const SAMPLES: usize = 1000;

/// The body's offset from its nominal place in {G} and its rate (m, m/s).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SwayOffset {
    pub position: Vector3<f64>,
    pub velocity: Vector3<f64>,
}

/// The sway of one robot's gait, planned over one period.
#[derive(Debug, Clone, PartialEq)]
pub struct Sway {
    /// The constant offset along x, m.
    x: f64,
    /// The sideways offset at `SAMPLES` instants of the period, m (empty: none).
    sideways: Vec<f64>,
    period: f64,
}

/// The line through two stance feet `a`, `b` (in {G}, m): its y at `x`; `None` when it runs
/// along y (a line the body cannot be put over by moving sideways).
fn line_y_at(a: &Vector3<f64>, b: &Vector3<f64>, x: f64) -> Option<f64> {
    let dx = b.x - a.x;
    (dx.abs() > 1e-9).then(|| a.y + (b.y - a.y) / dx * (x - a.x))
}

impl Sway {
    /// No sway at all: the paper's plan.
    pub fn none() -> Sway {
        Sway { x: 0.0, sideways: Vec::new(), period: 1.0 }
    }

    /// The sway for `schedule` with the nominal feet `feet` (in {G}, relative to the body
    /// origin), the centre of mass `com` (body frame) at `com_height` above the ground (m).
    /// `gain` scales it: 0 none, 1 the ZMP on the line.
    pub fn plan(schedule: &GaitSchedule, feet: &[Vector3<f64>; 4], com: Vector3<f64>, com_height: f64, gain: f64) -> Sway {
        if gain == 0.0 {
            return Sway::none();
        }
        let middle_x = feet.iter().map(|f| f.x).sum::<f64>() / 4.0;
        // The whole sway is planned, then scaled by the gain.
        let x = middle_x - com.x;
        let period = schedule.gait.period;
        if schedule.pattern != GaitPattern::Trot || !(com_height > 0.0) {
            return Sway { x: x * gain, sideways: Vec::new(), period };
        }
        let tau = (com_height / GRAVITY).sqrt();
        let dt = period / SAMPLES as f64;
        // f: where the stance line is sideways, at the ZMP's x, relative to the centre of mass.
        let f: Vec<f64> = (0..SAMPLES).map(|k| Self::line_offset(schedule, feet, com, x, tau, k as f64 * dt).unwrap_or(0.0)).collect();
        let half = period / 2.0;
        let green: Vec<f64> = (0..SAMPLES)
            .map(|k| {
                let u = (k as f64 * dt).min(period - k as f64 * dt);
                ((u - half) / tau).cosh() / (2.0 * tau * (half / tau).sinh())
            })
            .collect();
        let sideways = (0..SAMPLES).map(|k| (0..SAMPLES).map(|j| green[(k + SAMPLES - j) % SAMPLES] * f[j]).sum::<f64>() * dt * gain).collect();
        Sway { x: x * gain, sideways, period }
    }

    /// `f(t)` of the module's equation: the stance line's y at the ZMP's x, less the centre of
    /// mass's y, for the planned feet at gait time `t`, the body moved `x` forward.
    fn line_offset(schedule: &GaitSchedule, feet: &[Vector3<f64>; 4], com: Vector3<f64>, x: f64, tau: f64, t: f64) -> Option<f64> {
        let half_step = schedule.gait.step_length / 2.0;
        let samples = LegId::ALL.map(|id| schedule.sample(id, t));
        let place = |i: usize| feet[i] + Vector3::new(samples[i].x.pos - half_step, 0.0, 0.0);
        // The ZMP along x: the body accelerates against its stance feet (a_body = −a_foot).
        let zmp_y_of_pair = |a: usize, b: usize| {
            let foot_acc = (samples[a].x.acc + samples[b].x.acc) / 2.0;
            let zmp_x = com.x + x + tau * tau * foot_acc;
            line_y_at(&place(a), &place(b), zmp_x).map(|y| y - com.y)
        };
        let down = samples.map(|s| !s.swing);
        match down {
            [true, false, false, true] => zmp_y_of_pair(0, 3),
            [false, true, true, false] => zmp_y_of_pair(1, 2),
            [true, true, true, true] => {
                // Both pairs down: from the ending pair's line to the starting one's.
                let swing = schedule.gait.swing_time();
                let into = |leg: LegId| schedule.leg_cycle_time(leg, t) - swing;
                let overlap = (schedule.gait.duty - 0.5) * schedule.gait.period;
                let (lf_rh, rf_lh) = (into(LegId::Lf), into(LegId::Rf));
                let ((from, to), into) = if lf_rh < rf_lh { (((1, 2), (0, 3)), lf_rh) } else { (((0, 3), (1, 2)), rf_lh) };
                let w = if overlap > 0.0 { (into / overlap).clamp(0.0, 1.0) } else { 1.0 };
                Some(zmp_y_of_pair(from.0, from.1)? * (1.0 - w) + zmp_y_of_pair(to.0, to.1)? * w)
            }
            _ => None,
        }
    }

    /// Standing: the offset along x alone (the centre of mass over the middle of the footprint).
    pub fn standing(&self) -> SwayOffset {
        SwayOffset { position: Vector3::new(self.x, 0.0, 0.0), velocity: Vector3::zeros() }
    }

    /// Walking, at gait time `t` (s since walking began).
    pub fn at(&self, t: f64) -> SwayOffset {
        let mut offset = self.standing();
        if self.sideways.is_empty() {
            return offset;
        }
        let n = self.sideways.len();
        let dt = self.period / n as f64;
        let s = t.rem_euclid(self.period) / dt;
        let k = (s.floor() as usize).min(n - 1);
        let frac = s - k as f64;
        let (y0, y1) = (self.sideways[k], self.sideways[(k + 1) % n]);
        offset.position.y = y0 + (y1 - y0) * frac;
        offset.velocity.y = (y1 - y0) / dt;
        offset
    }

    /// Whether it moves the body at all.
    pub fn is_none(&self) -> bool {
        self.x == 0.0 && self.sideways.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::QuinticGait;

    /// The shipped robot's footprint, 0.2 m long, 0.188 m wide.
    fn feet() -> [Vector3<f64>; 4] {
        [Vector3::new(0.1, 0.0939, 0.0), Vector3::new(0.1, -0.0939, 0.0), Vector3::new(-0.1, 0.0939, 0.0), Vector3::new(-0.1, -0.0939, 0.0)]
    }

    fn trot(duty: f64) -> GaitSchedule {
        GaitSchedule::trot(QuinticGait { step_length: 0.03, step_height: 0.01, period: 1.0, duty })
    }

    /// The ZMP of the planned body path, by finite differences of the sway and the feet, is on
    /// the stance line at every instant of a duty-0.5 trot (to the discretisation's accuracy).
    #[test]
    fn the_zmp_stays_on_the_stance_diagonal() {
        let (com, h) = (Vector3::new(-0.011, 0.002, 0.0), 0.19);
        let schedule = trot(0.5);
        let sway = Sway::plan(&schedule, &feet(), com, h, 1.0);
        let tau2 = h / GRAVITY;
        let mut worst = 0.0f64;
        let dt = 1e-3;
        for k in 1..999 {
            let t = k as f64 * 1e-3 + 0.0005;
            let s = |t: f64| sway.at(t).position;
            let accel = (s(t + dt) - 2.0 * s(t) + s(t - dt)) / (dt * dt);
            let samples = LegId::ALL.map(|id| schedule.sample(id, t));
            let (a, b) = if samples[0].swing { (1, 2) } else { (0, 3) };
            let place = |i: usize| feet()[i] + Vector3::new(samples[i].x.pos - 0.015, 0.0, 0.0);
            let foot_acc = samples[a].x.acc;
            // ZMP in {G}: c + s − τ²(s̈ − p̈).
            let zmp = com + s(t) - (accel - Vector3::new(foot_acc, 0.0, 0.0)) * tau2;
            let (pa, pb) = (place(a), place(b));
            let off_line = ((pb.x - pa.x) * (zmp.y - pa.y) - (pb.y - pa.y) * (zmp.x - pa.x)) / (pb - pa).xy().norm();
            // Away from the changes of diagonal, where s̈ jumps.
            if (t % 0.5) > 0.01 && (t % 0.5) < 0.49 {
                worst = worst.max(off_line.abs());
            }
        }
        assert!(worst < 2e-4, "the ZMP is {worst} m off the stance line");
        // The centre of mass is over the middle of the footprint along x.
        assert!((sway.standing().position.x - 0.011).abs() < 1e-15);
    }

    #[test]
    fn the_path_is_periodic_and_continuous_and_follows_the_gain() {
        let schedule = trot(0.5);
        let com = Vector3::new(-0.011, 0.0, 0.0);
        let full = Sway::plan(&schedule, &feet(), com, 0.19, 1.0);
        let half = Sway::plan(&schedule, &feet(), com, 0.19, 0.5);
        let mut largest_step = 0.0f64;
        for k in 0..2000 {
            let t = k as f64 * 5e-4;
            largest_step = largest_step.max((full.at(t + 5e-4).position.y - full.at(t).position.y).abs());
            assert!((full.at(t).position.y - full.at(t + 1.0).position.y).abs() < 1e-15);
            assert!((half.at(t).position.y - 0.5 * full.at(t).position.y).abs() < 1e-15);
        }
        // Sideways by about the line's run over the step (0.94 × 15 mm) at most, never by a jump.
        let amplitude = (0..1000).map(|k| full.at(k as f64 * 1e-3).position.y.abs()).fold(0.0, f64::max);
        assert!(amplitude > 0.005 && amplitude < 0.03, "{amplitude}");
        assert!(largest_step < 1e-4, "{largest_step}");
        assert!(Sway::plan(&schedule, &feet(), com, 0.19, 0.0).is_none());
    }

    #[test]
    fn other_gaits_and_overlapping_trots() {
        let com = Vector3::new(-0.011, 0.0, 0.0);
        let walk = GaitSchedule { pattern: GaitPattern::Walk, ..trot(0.75) };
        let sway = Sway::plan(&walk, &feet(), com, 0.19, 1.0);
        assert_eq!(sway.at(0.3), sway.standing(), "the walk gets the x offset only");
        // A trot with duty 0.6: the path stays continuous through the four-foot phases.
        let overlapping = Sway::plan(&trot(0.6), &feet(), com, 0.19, 1.0);
        let largest_step = (0..2000).map(|k| (overlapping.at((k + 1) as f64 * 5e-4).position.y - overlapping.at(k as f64 * 5e-4).position.y).abs()).fold(0.0, f64::max);
        assert!(largest_step < 1e-4, "{largest_step}");
    }
}
