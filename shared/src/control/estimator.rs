//! State estimation from the robot's own sensors (never from ground truth).
//!
//! - Attitude: a Mahony complementary filter. The gyro rate (body frame, rad/s) is integrated;
//!   the accelerometer's specific force (body frame, m/s²), which points up when the body is not
//!   accelerating, corrects roll and pitch through a proportional and an integral (gyro-bias)
//!   term. Yaw is integrated only (no magnetometer), so it drifts with the residual bias.
//! - Height and velocity: from leg kinematics over the feet in contact. With the attitude `R` and
//!   each stance foot's position `p_B` in the body frame, the body height is the mean of
//!   `−(R·p_B)_z` (+ foot radius, the foot centres being that high above the ground), and the
//!   body velocity the mean of `−R·(J·q̇ + ω × p_B)` (stance feet do not move), fused with the
//!   accelerometer: it propagates the velocity between the odometry's corrections.
//! - Ground: the plane through the feet's latest footholds. Each stance foot's foothold is the
//!   body position (the velocity integrated; only differences over a gait cycle matter) plus
//!   `R·p_B` down to the sphere's bottom; the plane `z = a + b·x + c·y` is the least-squares fit
//!   through the four (each foot's last one while it swings), its normal low-passed over
//!   [`GROUND_TIME_CONSTANT_S`]; until every foot has touched, the body's own z axis. The attitude's error enters the footholds and the attitude
//!   alike, so the body's attitude *to the ground* is the legs' alone.

use crate::robot::{LegId, RobotModel};
use nalgebra::{UnitQuaternion, Vector3};

/// Gravity, m/s² (the simulator's).
const GRAVITY: f64 = 9.81;

/// Time constant of the ground normal's low-pass, s: a foothold jumps by a step at each
/// touch-down; the slope under the robot changes over steps, not ticks.
pub const GROUND_TIME_CONSTANT_S: f64 = 0.1;

/// Filter gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorGains {
    /// Mahony proportional gain, rad/s per unit error.
    pub kp: f64,
    /// Mahony integral gain (bias), rad/s² per unit error.
    pub ki: f64,
    /// Time constant with which the leg odometry corrects the velocity the accelerometer
    /// propagates, s (the fusion's crossover: accelerometer above, odometry below).
    pub velocity_time_constant: f64,
    /// Time constant of the accelerometer low-pass, s: foot touch-downs put short spikes of
    /// tens of m/s² into the specific force, which average out over a few tens of ms.
    pub accel_time_constant: f64,
    /// The accelerometer corrects only while its filtered magnitude is within this of g, m/s².
    pub accel_gate: f64,
    /// Proportional gain while the filter re-converges (after a frozen IMU, or in an estimator
    /// that joined a run under way), rad/s per unit error: the normal gain takes seconds.
    pub recovery_kp: f64,
    /// How long the recovery gain applies, s.
    pub recovery_time: f64,
}

impl Default for EstimatorGains {
    fn default() -> Self {
        EstimatorGains {
            kp: 0.5,
            ki: 0.05,
            velocity_time_constant: 0.2,
            accel_time_constant: 0.2,
            accel_gate: 0.5,
            recovery_kp: 5.0,
            recovery_time: 0.5,
        }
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
    /// The ground's unit normal under the feet, world frame (`z` up on level ground).
    pub ground_normal: Vector3<f64>,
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
    /// Time left with the recovery gain, s.
    recovery_left: f64,
    last: Option<StateEstimate>,
    /// Body position, world frame, m: the velocity integrated (drifts; only its differences
    /// between footholds are used).
    position: Vector3<f64>,
    /// Each foot's latest foothold (sphere bottom), world frame, m.
    footholds: [Option<Vector3<f64>>; 4],
    ground_normal: Vector3<f64>,
    ground_known: bool,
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
            recovery_left: 0.0,
            last: None,
            position: Vector3::zeros(),
            footholds: [None; 4],
            ground_normal: Vector3::z(),
            ground_known: false,
        }
    }

    /// Go on with other gains (a live parameter change): the state is kept.
    pub fn set_gains(&mut self, gains: EstimatorGains) {
        self.gains = gains;
    }

    /// An estimator started on a robot that is already moving (a restarted estimator process)
    /// does not level itself on its first reading: in a trot that reading may be a touch-down
    /// spike, and even a 50-ms mean of the specific force was seen 19° off after a restart. It
    /// starts from a level attitude instead — the one the posture loop holds the body in, within
    /// a few degrees — and lets the gated accelerometer correction take it from there. Call
    /// before the first [`Estimator::step`].
    pub fn joining_mid_run(&mut self) {
        self.initialised = true;
        self.recovery_left = self.gains.recovery_time;
    }

    /// A reading that carries no news (the IMU repeats itself bit for bit: a hung sensor board):
    /// the attitude is held rather than turned by a stale rate, and once live readings come
    /// again the filter re-converges with the recovery gain. Returns the held estimate.
    pub fn hold_stale(&mut self) -> StateEstimate {
        self.recovery_left = self.gains.recovery_time;
        self.last.unwrap_or(StateEstimate {
            attitude: self.attitude,
            angular_rate: Vector3::zeros(),
            velocity: self.velocity,
            height: self.height,
            contacts: [false; 4],
            ground_normal: self.ground_normal,
        })
    }

    /// Whether the filter is re-converging with the recovery gain.
    pub fn recovering(&self) -> bool {
        self.recovery_left > 0.0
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
                self.attitude =
                    UnitQuaternion::rotation_between(&up_body, &Vector3::z()).unwrap_or_else(UnitQuaternion::identity);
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
            let kp = if self.recovery_left > 0.0 { self.gains.recovery_kp.max(self.gains.kp) } else { self.gains.kp };
            rate += kp * error;
        }
        self.recovery_left = (self.recovery_left - dt).max(0.0);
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
            let q_urdf =
                Vector3::new(reading.joint_angles[k], reading.joint_angles[k + 1], reading.joint_angles[k + 2]);
            let rate_urdf =
                Vector3::new(reading.joint_rates[k], reading.joint_rates[k + 1], reading.joint_rates[k + 2]);
            let q = leg.paper_from_urdf(&q_urdf);
            let q_rate = leg.paper_from_urdf(&rate_urdf);
            let p = leg.foot_position_in_body(&q);
            let foot_velocity_body = leg.foot_jacobian_in_body(&q) * q_rate + omega.cross(&p);
            height_sum += -(r * p).z + leg.foot_radius;
            velocity_sum -= r * foot_velocity_body;
            n += 1;
            self.footholds[id as usize] = Some(self.position + r * p - Vector3::new(0.0, 0.0, leg.foot_radius));
        }
        // Velocity, a steady-state Kalman filter: the accelerometer propagates it (world frame:
        // R·f − g, the touch-down jolts included: they are the body's), and the leg odometry
        // corrects it with the velocity time constant, which bounds the drift of what attitude
        // error leaks of gravity into the integral.
        let acceleration = r * reading.accel - Vector3::new(0.0, 0.0, GRAVITY);
        if acceleration.iter().all(|v| v.is_finite()) {
            self.velocity += acceleration * dt;
        }
        if n > 0 {
            self.height = height_sum / n as f64;
            let alpha = dt / (self.gains.velocity_time_constant + dt);
            self.velocity += alpha * (velocity_sum / n as f64 - self.velocity);
        }
        if self.velocity.iter().all(|v| v.is_finite()) {
            self.position += self.velocity * dt;
        }
        if let Some(normal) = ground_normal(&self.footholds) {
            // The first plane is taken whole: a robot started on a slope must not be told, for
            // the filter's first tenths of a second, that its ground is level.
            let beta = if self.ground_known { dt / (GROUND_TIME_CONSTANT_S + dt) } else { 1.0 };
            self.ground_normal = (self.ground_normal + beta * (normal - self.ground_normal)).normalize();
            self.ground_known = true;
        } else if !self.ground_known {
            // Until every foot has touched, the ground is taken to be parallel to the body (the
            // start pose's): a posture held to it does nothing rather than the unknown.
            self.ground_normal = r * Vector3::z();
        }
        let estimate = StateEstimate {
            attitude: self.attitude,
            angular_rate: omega,
            velocity: self.velocity,
            height: self.height,
            contacts: reading.contacts,
            ground_normal: self.ground_normal,
        };
        self.last = Some(estimate);
        estimate
    }
}

/// The unit normal of the least-squares plane `z = a + b·x + c·y` through the four footholds
/// (world frame), or `None` while a foot has none yet or they do not span a plane.
pub fn ground_normal(footholds: &[Option<Vector3<f64>>; 4]) -> Option<Vector3<f64>> {
    let points: Vec<Vector3<f64>> = footholds.iter().flatten().copied().collect();
    if points.len() < 4 || points.iter().any(|p| !p.iter().all(|v| v.is_finite())) {
        return None;
    }
    // About the centroid, so that the drifting position does not cost precision.
    let centroid = points.iter().sum::<Vector3<f64>>() / points.len() as f64;
    let (mut a, mut b) = (nalgebra::Matrix2::zeros(), nalgebra::Vector2::zeros());
    for p in &points {
        let d = p - centroid;
        let xy = nalgebra::Vector2::new(d.x, d.y);
        a += xy * xy.transpose();
        b += xy * d.z;
    }
    // The feet's spread squared sets the scale of "they do not span a plane".
    if a.determinant() <= 1e-9 * a.trace().powi(2) {
        return None;
    }
    let slope = a.try_inverse()? * b;
    Some(Vector3::new(-slope.x, -slope.y, 1.0).normalize())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn robot() -> RobotModel {
        RobotModel::from_urdf_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/quadvtc.urdf")).unwrap()
    }

    /// A reading of a body tilted `roll` (rad) about x, at rest but for `spike` added to the
    /// specific force, no feet in contact.
    fn tilted(roll: f64, spike: Vector3<f64>) -> SensorReading {
        let up_body = UnitQuaternion::from_euler_angles(roll, 0.0, 0.0).inverse() * Vector3::new(0.0, 0.0, 9.81);
        SensorReading {
            joint_angles: [0.0; 12],
            joint_rates: [0.0; 12],
            gyro: Vector3::zeros(),
            accel: up_body + spike,
            contacts: [false; 4],
        }
    }

    #[test]
    fn the_ground_normal_is_the_plane_through_the_footholds() {
        // Four feet on a plane rising 10° along x and falling 5° along y.
        let (tx, ty) = (10f64.to_radians().tan(), -(5f64.to_radians().tan()));
        let at = |x: f64, y: f64| Some(Vector3::new(x, y, 1.0 + tx * x + ty * y));
        let feet = [at(0.2, 0.1), at(0.2, -0.1), at(-0.2, 0.1), at(-0.2, -0.1)];
        let n = ground_normal(&feet).unwrap();
        let expected = Vector3::new(-tx, -ty, 1.0).normalize();
        assert!((n - expected).norm() < 1e-12, "{n:?}");
        // Three feet, or four in a line, give none.
        assert_eq!(ground_normal(&[feet[0], feet[1], feet[2], None]), None);
        assert_eq!(ground_normal(&[at(0.0, 0.0), at(0.1, 0.0), at(0.2, 0.0), at(0.3, 0.0)]), None);
    }

    #[test]
    fn before_the_feet_touch_the_ground_is_parallel_to_the_body() {
        let robot = robot();
        let mut estimator = Estimator::new(EstimatorGains::default(), 0.2);
        let roll = 0.1;
        let e = estimator.step(&robot, &tilted(roll, Vector3::zeros()), 1e-3);
        let body_z = UnitQuaternion::from_euler_angles(roll, 0.0, 0.0) * Vector3::z();
        assert!((e.ground_normal - body_z).norm() < 1e-9, "{:?}", e.ground_normal);
    }

    fn roll_of(e: &StateEstimate) -> f64 {
        e.attitude.euler_angles().0
    }

    #[test]
    fn without_feet_on_the_ground_the_accelerometer_carries_the_velocity() {
        let robot = robot();
        let mut estimator = Estimator::new(EstimatorGains::default(), 0.2);
        // Level at rest, then accelerating forward at 0.5 m/s² for 0.2 s: specific force (0.5, 0, g).
        estimator.step(&robot, &tilted(0.0, Vector3::zeros()), 1e-3);
        let reading = SensorReading { accel: Vector3::new(0.5, 0.0, 9.81), ..tilted(0.0, Vector3::zeros()) };
        let mut e = estimator.step(&robot, &reading, 1e-3);
        for _ in 1..200 {
            e = estimator.step(&robot, &reading, 1e-3);
        }
        // 0.1 m/s, less what the slow attitude correction has taken for tilt meanwhile.
        assert!(
            (e.velocity.x - 0.1).abs() < 0.005 && e.velocity.y.abs() < 1e-6 && e.velocity.z.abs() < 1e-3,
            "{:?}",
            e.velocity
        );
    }

    #[test]
    fn at_rest_the_first_reading_levels_the_filter() {
        let robot = robot();
        let mut estimator = Estimator::new(EstimatorGains::default(), 0.2);
        let e = estimator.step(&robot, &tilted(0.05, Vector3::zeros()), 1e-3);
        assert!((roll_of(&e) - 0.05).abs() < 1e-9, "{}", roll_of(&e));
    }

    #[test]
    fn joining_a_moving_robot_starts_level_not_on_a_spike_and_converges() {
        let robot = robot();
        let roll = 3f64.to_radians();
        // Touch-down spikes of ±25 m/s² sideways and up, alternating: zero mean, every reading wrong.
        let spike = |k: usize| {
            if k.is_multiple_of(2) {
                Vector3::new(0.0, 25.0, 15.0)
            } else {
                Vector3::new(0.0, -25.0, -15.0)
            }
        };
        let run = |estimator: &mut Estimator, ticks: usize, spiky: bool| {
            let mut last = None;
            for k in 0..ticks {
                let s = if spiky { spike(k) } else { Vector3::zeros() };
                last = Some(estimator.step(&robot, &tilted(roll, s), 1e-3));
            }
            last.unwrap()
        };
        let mut naive = Estimator::new(EstimatorGains::default(), 0.2);
        let wrong = run(&mut naive, 60, true);
        assert!(
            (roll_of(&wrong) - roll).abs() > 20f64.to_radians(),
            "levelled on the first spike: {}",
            roll_of(&wrong).to_degrees()
        );
        let mut joining = Estimator::new(EstimatorGains::default(), 0.2);
        joining.joining_mid_run();
        let early = run(&mut joining, 60, true);
        assert!(
            roll_of(&early).abs() <= roll + 1e-3,
            "no worse than the level prior: {} deg",
            roll_of(&early).to_degrees()
        );
        // The recovery gain (5 rad/s for 0.5 s) takes most of the rest out quickly; the normal
        // gain then finishes (the slow pole of s² + kp·s + ki is at 0.14 /s: 40 s is plenty).
        let soon = run(&mut joining, 500, false);
        assert!((roll_of(&soon) - roll).abs() < 0.3 * roll, "{} deg after 0.5 s", roll_of(&soon).to_degrees());
        let later = run(&mut joining, 40_000, false);
        assert!((roll_of(&later) - roll).abs() < 0.05f64.to_radians(), "{} deg", roll_of(&later).to_degrees());
    }

    #[test]
    fn a_frozen_imu_holds_the_attitude_then_the_filter_reconverges_fast() {
        let robot = robot();
        let mut estimator = Estimator::new(EstimatorGains::default(), 0.2);
        let level = estimator.step(&robot, &tilted(0.0, Vector3::zeros()), 1e-3);
        // A frozen board repeating a roll rate of 1 rad/s for 100 ticks: integrated, that would be 5.7°.
        for _ in 0..100 {
            let held = estimator.hold_stale();
            assert_eq!(held.attitude, level.attitude);
        }
        assert!(estimator.recovering());
        // Meanwhile the body really rolled 4°: live readings bring the estimate there within 0.5 s.
        let roll = 4f64.to_radians();
        let mut e = level;
        for _ in 0..500 {
            e = estimator.step(&robot, &tilted(roll, Vector3::zeros()), 1e-3);
        }
        assert!(!estimator.recovering());
        assert!((roll_of(&e) - roll).abs() < 0.3 * roll, "{} deg", roll_of(&e).to_degrees());
        let mut slow = Estimator::new(EstimatorGains::default(), 0.2);
        slow.step(&robot, &tilted(0.0, Vector3::zeros()), 1e-3);
        let mut e_slow = level;
        for _ in 0..500 {
            e_slow = slow.step(&robot, &tilted(roll, Vector3::zeros()), 1e-3);
        }
        assert!(
            (roll_of(&e_slow) - roll).abs() > 0.7 * roll,
            "the normal gain alone is slow: {} deg",
            roll_of(&e_slow).to_degrees()
        );
    }
}
