//! The sensor model: what an encoder, an IMU and foot switches would report of the true state.
//!
//! - encoders: the true angle quantised to `counts_per_rev`, plus Gaussian noise; rates are the
//!   true rates plus noise scaled by the control rate (a differentiated encoder's noise);
//! - gyro: the body rate in the body frame, plus a constant bias (drawn once per axis, of the
//!   configured magnitude and a random sign) and white noise;
//! - accelerometer: specific force `Rᵀ·(a + g·ẑ)` in the body frame plus white noise;
//! - contact: the ground's normal force on the foot above a threshold.
//!
//! Every random draw comes from one seeded generator, so a run is reproducible.

use crate::sim::TruthState;
use nalgebra::Vector3;
use quadvtc_shared::config::SensorConfig;
use quadvtc_shared::control::estimator::SensorReading;
use quadvtc_shared::paper::rng::SplitMix64;

pub struct SensorModel {
    config: SensorConfig,
    rng: SplitMix64,
    gyro_bias: Vector3<f64>,
    /// Control period, s (for the rate noise).
    dt: f64,
}

impl SensorModel {
    pub fn new(config: SensorConfig, dt: f64) -> Self {
        let mut rng = SplitMix64::new(config.seed);
        let gyro_bias =
            Vector3::from_fn(|_, _| if rng.next_f64() < 0.5 { -config.gyro_bias } else { config.gyro_bias });
        SensorModel { config, rng, gyro_bias, dt }
    }

    /// One reading of the true state.
    pub fn read(&mut self, truth: &TruthState) -> SensorReading {
        let c = self.config;
        let step = std::f64::consts::TAU / c.encoder_counts_per_rev as f64;
        let mut joint_angles = [0.0; 12];
        let mut joint_rates = [0.0; 12];
        for k in 0..12 {
            let noisy = truth.joint_angles[k] + c.encoder_noise * self.rng.gaussian();
            joint_angles[k] = (noisy / step).round() * step;
            // A rate differentiated from such an encoder carries noise ~ sqrt(2)·σ/dt; we keep
            // a tenth of that, as a filtered servo rate would.
            joint_rates[k] =
                truth.joint_rates[k] + 0.1 * std::f64::consts::SQRT_2 * c.encoder_noise / self.dt * self.rng.gaussian();
        }
        let r_inv = truth.body_attitude.inverse();
        let gyro = r_inv * truth.body_angular_velocity
            + self.gyro_bias
            + Vector3::from_fn(|_, _| c.gyro_noise * self.rng.gaussian());
        let specific_force = r_inv * (truth.body_linear_acceleration + Vector3::new(0.0, 0.0, 9.81));
        let accel = specific_force + Vector3::from_fn(|_, _| c.accel_noise * self.rng.gaussian());
        let contacts = truth.foot_normal_forces.map(|f| f > c.contact_force_threshold);
        SensorReading { joint_angles, joint_rates, gyro, accel, contacts }
    }
}
