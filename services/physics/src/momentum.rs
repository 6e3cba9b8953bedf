//! A check that a simulated world stays physical: over each step, the robot's linear momentum
//! changes by gravity's impulse, the contacts' impulses and any push, and by nothing else (the
//! joints' forces are internal to the robot). A solver that pumps energy into the multibody
//! shows as a sustained unexplained change while the body is still in its stance, a few ms
//! before it flies off (docs/engines.md, "When a simulation diverges").
//!
//! Units: momentum in N·s ({W}); the unexplained change is reported in units of the robot's
//! weight times the step, m·g·dt, so that one figure fits every robot.

use nalgebra::Vector3;
use quadvtc_shared::data::stats::EngineHealth;

/// Steps the unexplained change is averaged over: a touch-down's single-step spike is not a
/// divergence, a solver pumping the multibody keeps it up.
pub const WINDOW: usize = 10;

/// The average over [`WINDOW`] steps, in weights × dt, past which the world has diverged. A
/// healthy 10-s trot stays within 0.37–1.27 on the five robots at rapier's 2 and 8 solver
/// iterations, the paper's run at 1.95 (its start-up); Solo-12's divergence at 8 iterations
/// passes 5 at its 5th ms (docs/engines.md).
pub const DIVERGED: f64 = 5.0;

/// The running balance of one robot's momentum.
#[derive(Debug, Clone)]
pub struct MomentumBalance {
    /// m·g·dt, N·s: the unit of the unexplained change.
    weight_impulse: f64,
    /// m·g·dt as a vector ({W}, N·s).
    gravity_impulse: Vector3<f64>,
    previous: Option<Vector3<f64>>,
    pending_push: Vector3<f64>,
    recent: [f64; WINDOW],
    next: usize,
    filled: usize,
    health: EngineHealth,
}

impl MomentumBalance {
    /// For a robot of `mass` kg under `gravity` ({W}, m/s²), stepped every `dt` s.
    pub fn new(mass: f64, gravity: Vector3<f64>, dt: f64) -> MomentumBalance {
        MomentumBalance {
            weight_impulse: (mass * gravity.norm() * dt).max(f64::MIN_POSITIVE),
            gravity_impulse: gravity * mass * dt,
            previous: None,
            pending_push: Vector3::zeros(),
            recent: [0.0; WINDOW],
            next: 0,
            filled: 0,
            health: EngineHealth::default(),
        }
    }

    /// A push before the next step changed the momentum by `change` ({W}, N·s).
    pub fn pushed(&mut self, change: Vector3<f64>) {
        self.pending_push += change;
    }

    /// After a step that ended at `time` s: the robot's `momentum` now and the `contact_impulse`
    /// the world's contacts gave it over the step ({W}, N·s). Returns the unexplained change of
    /// this step, in weights × dt (0 for the first step, which has nothing to compare with).
    pub fn record(&mut self, time: f64, momentum: Vector3<f64>, contact_impulse: Vector3<f64>) -> f64 {
        let push = std::mem::take(&mut self.pending_push);
        let Some(previous) = self.previous.replace(momentum) else { return 0.0 };
        let expected = previous + self.gravity_impulse + contact_impulse + push;
        let unexplained = match (momentum - expected).norm() / self.weight_impulse {
            r if r.is_finite() => r,
            _ => f64::INFINITY,
        };
        self.recent[self.next] = unexplained;
        self.next = (self.next + 1) % WINDOW;
        self.filled = (self.filled + 1).min(WINDOW);
        let mean = self.recent[..self.filled].iter().sum::<f64>() / self.filled as f64;
        if self.filled == WINDOW || !mean.is_finite() {
            self.health.max_unexplained_momentum = self.health.max_unexplained_momentum.max(mean);
        }
        if self.health.diverged_at_s.is_none() && (mean > DIVERGED || !mean.is_finite()) {
            self.health.diverged_at_s = Some(time);
            self.health.diverged_because = format!(
                "the robot's momentum changed by {mean:.1} times its weight × dt a step more than gravity, the contacts and the pushes explain, averaged over {WINDOW} steps (the limit is {DIVERGED})"
            );
        }
        unexplained
    }

    /// What the balance found so far.
    pub fn health(&self) -> &EngineHealth {
        &self.health
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const G: Vector3<f64> = Vector3::new(0.0, 0.0, -9.81);

    #[test]
    fn free_fall_contacts_and_pushes_are_explained_and_a_pump_is_not() {
        let (mass, dt) = (2.0, 1e-3);
        let mut balance = MomentumBalance::new(mass, G, dt);
        let mut p = Vector3::zeros();
        balance.record(0.0, p, Vector3::zeros());
        // Free fall, then standing on the ground (its impulse cancels gravity), then a push.
        for k in 1..=100 {
            let contact = if k > 50 { -G * mass * dt } else { Vector3::zeros() };
            if k == 70 {
                let dv = Vector3::new(0.5, 0.0, 0.0);
                balance.pushed(dv * mass);
                p += dv * mass;
            }
            p += G * mass * dt + contact;
            assert!(balance.record(k as f64 * dt, p, contact) < 1e-9, "step {k}");
        }
        assert!(balance.health().diverged_at_s.is_none());
        assert!(balance.health().max_unexplained_momentum < 1e-9);
        // One step's spike of 20 weights × dt averages to 2 over the window: not a divergence.
        p += G * mass * dt + Vector3::new(0.0, 0.0, 20.0 * 9.81 * mass * dt);
        assert!((balance.record(0.101, p, Vector3::zeros()) - 20.0).abs() < 1e-9);
        assert!(balance.health().diverged_at_s.is_none());
        assert!((balance.health().max_unexplained_momentum - 2.0).abs() < 1e-9);
        // 7 unexplained weights × dt upward, step after step: the window's mean goes 2.7, 3.4, 4.1,
        // 4.8, 5.5, and passes 5 at the 5th.
        let mut diverged = None;
        for k in 0..10 {
            p += G * mass * dt + Vector3::new(0.0, 0.0, 7.0 * 9.81 * mass * dt);
            balance.record(0.102 + k as f64 * dt, p, Vector3::zeros());
            diverged = diverged.or(balance.health().diverged_at_s);
        }
        assert_eq!(diverged, Some(0.102 + 4.0 * dt), "{:?}", balance.health());
        assert!(balance.health().diverged_because.contains("more than gravity, the contacts and the pushes explain"));
    }

    #[test]
    fn a_non_finite_momentum_is_a_divergence_at_once() {
        let mut balance = MomentumBalance::new(1.0, G, 1e-3);
        balance.record(0.0, Vector3::zeros(), Vector3::zeros());
        balance.record(0.001, Vector3::new(f64::NAN, 0.0, 0.0), Vector3::zeros());
        assert_eq!(balance.health().diverged_at_s, Some(0.001));
    }
}
