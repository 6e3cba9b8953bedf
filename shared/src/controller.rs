//! The controller's step: the VTC law (eq. 32–34) on one sensor sample and one set-point, with
//! the safe damping torque whenever an input is not finite.

use crate::vtc::{safe_damping_torque, virtual_torque, VtcGains, JOINT_COUNT};

/// What the controller did this tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControllerMode {
    /// Tracking the set-point.
    Tracking,
    /// Safe damping (`τ = −K_d·q̇`): an input was not finite, or inputs are stale.
    SafeDamping,
}

/// Gains of the tracking law and of the safe mode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Controller {
    pub gains: VtcGains,
    /// N·m·s/rad per joint.
    pub safe_kd: [f64; JOINT_COUNT],
    /// Ticks answered with the safe torque because an input was not finite.
    pub non_finite_ticks: u64,
}

impl Controller {
    pub fn new(gains: VtcGains, safe_kd: [f64; JOINT_COUNT]) -> Self {
        Controller { gains, safe_kd, non_finite_ticks: 0 }
    }

    /// Torques (N·m, URDF convention) for measured `q`, `rate` and set-points `q_d`, `rate_d`.
    pub fn step(
        &mut self,
        q_desired: &[f64; JOINT_COUNT],
        rate_desired: &[f64; JOINT_COUNT],
        q: &[f64; JOINT_COUNT],
        rate: &[f64; JOINT_COUNT],
    ) -> ([f64; JOINT_COUNT], ControllerMode) {
        match virtual_torque(&self.gains, q_desired, rate_desired, q, rate) {
            Ok(tau) => (tau, ControllerMode::Tracking),
            Err(_) => {
                self.non_finite_ticks += 1;
                (self.safe_torque(rate), ControllerMode::SafeDamping)
            }
        }
    }

    /// The safe damping torque for measured rates.
    pub fn safe_torque(&self, rate: &[f64; JOINT_COUNT]) -> [f64; JOINT_COUNT] {
        safe_damping_torque(&self.safe_kd, &self.gains.effort_limit, rate)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_measurement_gives_safe_finite_torque_and_is_counted() {
        let mut c = Controller::new(VtcGains::per_joint_kind([10.0; 3], [0.1; 3], [2.4; 12]), [0.2; 12]);
        let mut q = [0.0; 12];
        q[2] = f64::NAN;
        let (tau, mode) = c.step(&[0.1; 12], &[0.0; 12], &q, &[1.0; 12]);
        assert_eq!(mode, ControllerMode::SafeDamping);
        assert!(tau.iter().all(|t| (*t + 0.2).abs() < 1e-12));
        assert_eq!(c.non_finite_ticks, 1);
        let (tau, mode) = c.step(&[0.1; 12], &[0.0; 12], &[0.0; 12], &[0.0; 12]);
        assert_eq!(mode, ControllerMode::Tracking);
        assert!((tau[0] - 1.0).abs() < 1e-12);
    }
}
