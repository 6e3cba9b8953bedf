//! The body's velocity without the trot's sway, for the landing points.
//!
//! A trot sways the body from side to side at the gait's period (±0.3 m/s on the shipped robot),
//! and a landing point that followed the raw velocity drove the sway on. The estimate is the mean
//! over the last period, which has no sway but is half a period late after a push, plus the
//! change since one period ago, which brings a push in at once (the sway repeats and drops out).
//! Once the body has braked, that change is taken against the speed just after the push, and the
//! estimate swings past zero for a period (docs/robustness.md, "The velocity error after a push").

use nalgebra::Vector2;
use std::collections::VecDeque;

/// The velocity samples of the last gait period and their sum.
#[derive(Clone, Debug, Default)]
pub struct SwayFilter {
    window: VecDeque<Vector2<f64>>,
    sum: Vector2<f64>,
}

impl SwayFilter {
    /// Forget the samples (the gait stopped), keeping the window's memory for the next walk.
    pub fn reset(&mut self) {
        self.window.clear();
        self.sum = Vector2::zeros();
    }

    /// Take the tick's velocity `v` (m/s, heading frame) into a window of `period_ticks` samples
    /// and return the velocity without the sway.
    pub fn update(&mut self, v: Vector2<f64>, period_ticks: usize) -> Vector2<f64> {
        self.window.push_back(v);
        self.sum += v;
        let mut a_period_ago = None;
        while self.window.len() > period_ticks.max(1) {
            let old = self.window.pop_front().unwrap_or_default();
            self.sum -= old;
            a_period_ago = Some(old);
        }
        let mean = self.sum / self.window.len() as f64;
        mean + a_period_ago.map_or(Vector2::zeros(), |old| v - old)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    const PERIOD: usize = 400;

    fn sway(tick: usize) -> f64 {
        0.3 * (TAU * tick as f64 / PERIOD as f64).sin()
    }

    #[test]
    fn a_steady_sway_drops_out() {
        let mut filter = SwayFilter::default();
        let mut worst: f64 = 0.0;
        for tick in 0..4 * PERIOD {
            let out = filter.update(Vector2::new(0.5, sway(tick)), PERIOD);
            if tick >= 2 * PERIOD {
                worst = worst.max((out.x - 0.5).abs()).max(out.y.abs());
            }
        }
        assert!(worst < 1e-9, "the sway leaked through by {worst} m/s");
    }

    #[test]
    fn a_push_is_seen_at_once_and_its_braking_one_period_later_as_a_swing_past_zero() {
        // A sideways push of 0.6 m/s at tick 1000, braked away linearly over 0.3 of a period.
        let brake = 3 * PERIOD / 10;
        let push = |tick: usize| match tick {
            t if t < 1000 => 0.0,
            t if t < 1000 + brake => 0.6 * (1.0 - (t - 1000) as f64 / brake as f64),
            _ => 0.0,
        };
        let mut filter = SwayFilter::default();
        let (mut lowest, mut at_push) = (0.0_f64, 0.0);
        for tick in 0..1000 + 3 * PERIOD {
            let out = filter.update(Vector2::new(0.0, push(tick) + sway(tick)), PERIOD).y;
            if tick == 1000 {
                at_push = out;
            }
            lowest = lowest.min(out);
        }
        assert!((at_push - 0.6).abs() < 0.01, "seen as {at_push} m/s at the push");
        // One period on, the change is taken against the speed just after the push: the mean of
        // the braking (0.09 m/s) less 0.6. docs/robustness.md has the measured swing.
        assert!((lowest - (0.09 - 0.6)).abs() < 0.01, "swung to {lowest} m/s");
    }
}
