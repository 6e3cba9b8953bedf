//! A hung sensor board: one that keeps sending its last reading. Used by the controller (which
//! then damps) and the estimator (which then holds its attitude).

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
