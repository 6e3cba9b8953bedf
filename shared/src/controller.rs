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

/// Tells a frozen IMU (a sensor board that keeps sending its last reading) from a live one: with
/// gyro noise, two consecutive live readings are never equal bit for bit, so `limit` repeats in a
/// row mean the sensor is stuck. Disabled when the sensor model has no noise (a still robot would
/// then read the same values honestly).
#[derive(Debug, Clone)]
pub struct FrozenSensorDetector {
    limit: u32,
    enabled: bool,
    last: Option<[f64; 6]>,
    repeats: u32,
}

impl FrozenSensorDetector {
    pub fn new(limit: u32, enabled: bool) -> Self {
        FrozenSensorDetector { limit: limit.max(1), enabled, last: None, repeats: 0 }
    }

    /// Feed one sample's IMU reading; whether the sensor is frozen.
    pub fn frozen(&mut self, gyro: &[f64; 3], accel: &[f64; 3]) -> bool {
        let now = [gyro[0], gyro[1], gyro[2], accel[0], accel[1], accel[2]];
        let same = self.last.is_some_and(|last| last.iter().zip(&now).all(|(a, b)| a.to_bits() == b.to_bits()));
        self.repeats = if same { self.repeats.saturating_add(1) } else { 0 };
        self.last = Some(now);
        self.enabled && self.repeats >= self.limit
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

    #[test]
    fn a_reading_repeated_three_times_is_frozen_and_a_new_one_is_not() {
        let mut d = FrozenSensorDetector::new(3, true);
        assert!(!d.frozen(&[0.1, 0.0, 0.0], &[0.0, 0.0, 9.8]));
        let frozen: Vec<bool> = (0..4).map(|_| d.frozen(&[0.2, 0.0, 0.0], &[0.0, 0.0, 9.8])).collect();
        assert_eq!(frozen, [false, false, false, true], "the 4th identical sample is the 3rd repeat");
        assert!(!d.frozen(&[0.2, 1e-12, 0.0], &[0.0, 0.0, 9.8]), "a live reading clears it");
        let mut off = FrozenSensorDetector::new(3, false);
        assert!((0..10).all(|_| !off.frozen(&[0.0; 3], &[0.0; 3])), "disabled without sensor noise");
    }
}
