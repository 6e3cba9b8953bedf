//! State estimation from the robot's own sensors (never from ground truth).
//!
//! - Attitude: a Mahony complementary filter. The gyro rate (body frame, rad/s) is integrated;
//!   the accelerometer's specific force (body frame, m/s²), which points up when the body is not
//!   accelerating, corrects roll and pitch through a proportional and an integral (gyro-bias)
//!   term. Yaw is integrated only (no magnetometer), so it drifts with the residual bias.
//! - Height and velocity: from leg kinematics over the feet in contact. With the attitude `R` and
//!   each stance foot's position `p_B` in the body frame, the body height is the mean of
//!   `−(R·p_B)_z` (+ foot radius, the foot centres being that high above the ground), and the
//!   body velocity the mean of `−R·(J·q̇ + ω × p_B)` (stance feet do not move), low-pass filtered.

use crate::robot::{LegId, RobotModel};
use nalgebra::{UnitQuaternion, Vector3};

/// Filter gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorGains {
    /// Mahony proportional gain, rad/s per unit error.
    pub kp: f64,
    /// Mahony integral gain (bias), rad/s² per unit error.
    pub ki: f64,
    /// Time constant of the velocity low-pass, s.
    pub velocity_time_constant: f64,
    /// Time constant of the accelerometer low-pass, s: foot touch-downs put short spikes of
    /// tens of m/s² into the specific force, which average out over a few tens of ms.
    pub accel_time_constant: f64,
    /// The accelerometer corrects only while its filtered magnitude is within this of g, m/s².
    pub accel_gate: f64,
}

impl Default for EstimatorGains {
    fn default() -> Self {
        EstimatorGains { kp: 0.5, ki: 0.05, velocity_time_constant: 0.05, accel_time_constant: 0.2, accel_gate: 0.5 }
    }
}

/// One tick of sensor data, as the estimator sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorReading {
    /// Joint angles and rates, URDF convention, rad and rad/s, leg-major.
    pub joint_angles: [f64; 12],
    pub joint_rates: [f64; 12],
    /// IMU angular rate, body frame, rad/s.
    pub gyro: Vector3<f64>,
    /// IMU specific force, body frame, m/s².
    pub accel: Vector3<f64>,
    pub contacts: [bool; 4],
}

/// What the estimator believes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateEstimate {
    /// Body → world.
    pub attitude: UnitQuaternion<f64>,
    /// Body rate, body frame, rad/s (bias-corrected gyro).
    pub angular_rate: Vector3<f64>,
    /// World frame, m/s.
    pub velocity: Vector3<f64>,
    /// Body origin above the ground, m.
    pub height: f64,
    pub contacts: [bool; 4],
}

/// The estimator's state; call [`Estimator::step`] once per sensor sample.
#[derive(Debug, Clone)]
pub struct Estimator {
    gains: EstimatorGains,
    attitude: UnitQuaternion<f64>,
    gyro_bias: Vector3<f64>,
    velocity: Vector3<f64>,
    height: f64,
    /// Low-passed specific force, body frame, m/s².
    filtered_accel: Vector3<f64>,
    initialised: bool,
}

impl Estimator {
    pub fn new(gains: EstimatorGains, initial_height: f64) -> Self {
        Estimator {
            gains,
            attitude: UnitQuaternion::identity(),
            gyro_bias: Vector3::zeros(),
            velocity: Vector3::zeros(),
            height: initial_height,
            filtered_accel: Vector3::new(0.0, 0.0, 9.81),
            initialised: false,
        }
    }

    /// Fold in one reading taken `dt` seconds after the previous one.
    pub fn step(&mut self, robot: &RobotModel, reading: &SensorReading, dt: f64) -> StateEstimate {
        if reading.accel.iter().all(|v| v.is_finite()) {
            let beta = dt / (self.gains.accel_time_constant + dt);
            self.filtered_accel += beta * (reading.accel - self.filtered_accel);
        }
        let accel_norm = reading.accel.norm();
        if !self.initialised {
            // Level the filter on the first reading from gravity alone: no transient at start.
            if accel_norm > 1e-6 && accel_norm.is_finite() {
                self.filtered_accel = reading.accel;
                let up_body = reading.accel / accel_norm;
                self.attitude = UnitQuaternion::rotation_between(&up_body, &Vector3::z()).unwrap_or_else(UnitQuaternion::identity);
            }
            self.initialised = true;
        }
        let mut rate = reading.gyro - self.gyro_bias;
        // Accelerometer correction only near 1 g, where it measures gravity rather than motion.
        let filtered_norm = self.filtered_accel.norm();
        if filtered_norm.is_finite() && (filtered_norm - 9.81).abs() < self.gains.accel_gate {
            let up_measured = self.filtered_accel / filtered_norm;
            let up_predicted = self.attitude.inverse() * Vector3::z();
            let error = up_measured.cross(&up_predicted);
            self.gyro_bias -= self.gains.ki * error * dt;
            rate += self.gains.kp * error;
        }
        if rate.iter().all(|v| v.is_finite()) {
            self.attitude *= UnitQuaternion::from_scaled_axis(rate * dt);
            self.attitude.renormalize();
        }

        // Leg odometry over the stance feet.
        let r = self.attitude;
        let omega = reading.gyro - self.gyro_bias;
        let (mut height_sum, mut velocity_sum, mut n) = (0.0, Vector3::zeros(), 0usize);
        for id in LegId::ALL {
            if !reading.contacts[id as usize] {
                continue;
            }
            let leg = robot.leg(id);
            let k = id as usize * 3;
            let q_urdf = Vector3::new(reading.joint_angles[k], reading.joint_angles[k + 1], reading.joint_angles[k + 2]);
            let rate_urdf = Vector3::new(reading.joint_rates[k], reading.joint_rates[k + 1], reading.joint_rates[k + 2]);
            let q = leg.paper_from_urdf(&q_urdf);
            let q_rate = leg.paper_from_urdf(&rate_urdf);
            let p = leg.foot_position_in_body(&q);
            let foot_velocity_body = leg.foot_jacobian_in_body(&q) * q_rate + omega.cross(&p);
            height_sum += -(r * p).z + leg.foot_radius;
            velocity_sum -= r * foot_velocity_body;
            n += 1;
        }
        if n > 0 {
            self.height = height_sum / n as f64;
            let alpha = dt / (self.gains.velocity_time_constant + dt);
            self.velocity += alpha * (velocity_sum / n as f64 - self.velocity);
        }
        StateEstimate { attitude: self.attitude, angular_rate: omega, velocity: self.velocity, height: self.height, contacts: reading.contacts }
    }
}
