//! The stance legs carry the body: a load feed-forward added to the joint PD law.
//!
//! Under eq. 34 alone a stance leg holds the robot's weight only through its position error: it
//! sags until `K_p·Δq` balances the load, and a leg that should swing stays loaded (on the
//! shipped robot the hind feet dragged; heavier robots did not lift a foot). What legged stacks
//! add to joint PD is the torque that holds the load: each stance foot pushes the ground with its
//! share `f_i` of the weight, `τ_i = −J_i(q)ᵀ·F_i` with `F_i = f_i·ẑ` the ground's reaction
//! on the foot, expressed in the body frame through the estimated attitude.
//!
//! The shares put the resultant of the stance feet's forces under the centre of mass when the
//! stance feet allow it (three or four feet), and as close as they allow when not (a diagonal
//! pair): the least-squares solution of "the forces sum to the weight" and "their moment about
//! the centre of mass is zero", with a small pull toward equal shares that keeps it unique.

use crate::paper::kinematics::JointAngles;
use crate::robot::RobotModel;
use nalgebra::{Matrix3, SMatrix, SVector, UnitQuaternion, Vector3};

/// Standard gravity, m/s².
pub const GRAVITY: f64 = 9.81;

/// What the feed-forward needs to know of the robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StanceLoad {
    /// The weight the stance feet carry, N (`fraction · m · g`).
    pub weight: f64,
    /// The centre of mass in the body frame at the nominal stance, m.
    pub com_in_body: Vector3<f64>,
}

impl StanceLoad {
    /// `fraction` of the robot's weight (1: all of it; 0: the paper's PD alone), with the centre
    /// of mass at the joint angles `q_urdf` (the nominal stance).
    pub fn new(robot: &RobotModel, q_urdf: &[f64; 12], fraction: f64) -> Self {
        StanceLoad { weight: fraction * robot.total_mass * GRAVITY, com_in_body: robot.center_of_mass(q_urdf) }
    }

    /// The vertical force each foot carries, N, for the feet at `feet_in_body` ({B}, m) of
    /// which `stance` are on the ground, with `up_in_body` the world's vertical in {B} (unit).
    /// Swing feet carry nothing; no foot pulls.
    ///
    /// The moment is taken about the line of gravity through the centre of mass, not about the
    /// body's z: on a slope, with the body held parallel to the ground, the centre of mass lies
    /// `h·tan(slope)` downhill of its foot in {B}, and balancing in {B} loads the uphill feet with
    /// weight the downhill ones carry (the difference a pitching moment the posture loop fights).
    pub fn shares(&self, feet_in_body: &[Vector3<f64>; 4], stance: [bool; 4], up_in_body: &Vector3<f64>) -> [f64; 4] {
        let n = stance.iter().filter(|&&s| s).count();
        if n == 0 || self.weight == 0.0 {
            return [0.0; 4];
        }
        // Rows: the force sum, the moment of each foot's force `up·f_i` about the centre of mass
        // (scaled by the feet's spread, so that the conditions weigh alike; its component along
        // `up` is zero). Unknowns: the four shares; a swing foot's column is zero and its share
        // pinned to zero by the regularisation.
        let up = up_in_body.normalize();
        let spread = feet_in_body.iter().map(|p| (p - self.com_in_body).cross(&up).norm()).fold(1e-3, f64::max);
        let mut a = SMatrix::<f64, 4, 4>::zeros();
        for (i, p) in feet_in_body.iter().enumerate().filter(|(i, _)| stance[*i]) {
            let moment = (p - self.com_in_body).cross(&up) / spread;
            a[(0, i)] = 1.0;
            a[(1, i)] = moment.x;
            a[(2, i)] = moment.y;
            a[(3, i)] = moment.z;
        }
        let b = SVector::<f64, 4>::new(self.weight, 0.0, 0.0, 0.0);
        // min |A·f − b|² + ε·|f − f_equal|², f_equal the equal split among the stance feet.
        let epsilon = 1e-3;
        let equal = SVector::<f64, 4>::from_fn(|i, _| if stance[i] { self.weight / n as f64 } else { 0.0 });
        let mut normal = a.transpose() * a;
        let mut rhs = a.transpose() * b + equal * epsilon;
        for i in 0..4 {
            normal[(i, i)] += if stance[i] { epsilon } else { 1.0 };
            if !stance[i] {
                rhs[i] = 0.0;
            }
        }
        let f = normal.cholesky().map(|c| c.solve(&rhs)).unwrap_or(equal);
        // No foot pulls on the ground: clamp, then restore the total.
        let clamped: [f64; 4] = std::array::from_fn(|i| if stance[i] { f[i].max(0.0) } else { 0.0 });
        let total: f64 = clamped.iter().sum();
        if total <= 0.0 {
            return equal.into();
        }
        clamped.map(|x| x * self.weight / total)
    }

    /// Joint torques (URDF convention, N·m, leg-major) that make each stance foot push its share:
    /// `τ = −Jᵀ·F` per leg, at the paper angles `q` of each leg, with the body's attitude
    /// `attitude` (body → world) turning the vertical into the body frame.
    pub fn torques(
        &self,
        robot: &RobotModel,
        q: &[JointAngles; 4],
        feet_in_body: &[Vector3<f64>; 4],
        stance: [bool; 4],
        attitude: &UnitQuaternion<f64>,
    ) -> [f64; 12] {
        let up_in_body = attitude.inverse() * Vector3::z();
        let shares = self.shares(feet_in_body, stance, &up_in_body);
        let mut tau = [0.0; 12];
        for (i, leg) in robot.legs.iter().enumerate() {
            if shares[i] == 0.0 {
                continue;
            }
            let j: Matrix3<f64> = leg.foot_jacobian_in_body(&q[i]);
            let paper = -(j.transpose() * (up_in_body * shares[i]));
            let urdf = leg.urdf_from_paper(&paper);
            tau[i * 3..i * 3 + 3].copy_from_slice(urdf.as_slice());
        }
        tau
    }
}

/// How much of each joint's effort limit the stance load takes in the trot, by role (side swing,
/// hip, knee): the largest `|τ| / effort` over the legs when a diagonal pair carries the whole
/// weight, the feet below the hips at `body_height` (m), the body level. `None` if the stance
/// is out of the legs' reach.
pub fn trot_stance_effort_share(robot: &RobotModel, body_height: f64) -> Option<[f64; 3]> {
    use crate::paper::posture::{joint_targets, NominalStance};
    let stance = NominalStance::below_hips(robot, body_height);
    let q = joint_targets(robot, body_height, &nalgebra::Rotation3::identity(), &stance.feet).ok()?;
    let load = StanceLoad::new(robot, &robot.urdf_angles(&q), 1.0);
    let feet: [Vector3<f64>; 4] = std::array::from_fn(|i| robot.legs[i].foot_position_in_body(&q[i]));
    let mut share = [0.0f64; 3];
    // Legs in LegId order (lf, rf, lh, rh): the trot's pairs are lf+rh and rf+lh.
    for pair in [[true, false, false, true], [false, true, true, false]] {
        let tau = load.torques(robot, &q, &feet, pair, &UnitQuaternion::identity());
        for (i, leg) in robot.legs.iter().enumerate() {
            for role in 0..3 {
                share[role] = share[role].max(tau[i * 3 + role].abs() / leg.effort_limit[role]);
            }
        }
    }
    Some(share)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::paper::posture::{joint_targets, NominalStance};
    use crate::robot::LegId;
    use nalgebra::Rotation3;
    use std::path::Path;

    fn shipped() -> (RobotModel, NominalStance, [JointAngles; 4], [f64; 12]) {
        let robot =
            RobotModel::from_urdf_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/quadvtc.urdf")).unwrap();
        let stance = NominalStance::below_hips(&robot, 0.1905256);
        let q = joint_targets(&robot, stance.body_height, &Rotation3::identity(), &stance.feet).unwrap();
        let q_urdf = robot.urdf_angles(&q);
        (robot, stance, q, q_urdf)
    }

    fn feet_in_body(robot: &RobotModel, q: &[JointAngles; 4]) -> [Vector3<f64>; 4] {
        LegId::ALL.map(|id| robot.leg(id).foot_position_in_body(&q[id as usize]))
    }

    #[test]
    fn four_feet_share_the_weight_with_its_resultant_under_the_centre_of_mass() {
        let (robot, _, q, q_urdf) = shipped();
        let load = StanceLoad::new(&robot, &q_urdf, 1.0);
        let feet = feet_in_body(&robot, &q);
        let f = load.shares(&feet, [true; 4], &Vector3::z());
        assert!((f.iter().sum::<f64>() - robot.total_mass * GRAVITY).abs() < 1e-9 * load.weight);
        let moment: Vector3<f64> = (0..4).map(|i| (feet[i] - load.com_in_body).cross(&(Vector3::z() * f[i]))).sum();
        assert!(moment.xy().norm() < 1e-3 * load.weight * 0.1, "moment about the CoM {moment:?} for shares {f:?}");
        // The shipped robot's centre of mass is behind the hips' middle: the hind feet carry more.
        let middle = feet.iter().sum::<Vector3<f64>>() / 4.0;
        assert!(load.com_in_body.x < middle.x, "CoM {:?}, feet's middle {middle:?}", load.com_in_body);
        assert!(
            f[LegId::Lh as usize] > f[LegId::Lf as usize] && f[LegId::Rh as usize] > f[LegId::Rf as usize],
            "{f:?}"
        );
    }

    /// Uphill, with the body parallel to a 10° slope: the weight's line through the centre of
    /// mass meets the ground behind the centre of mass's foot in {B}, so the hind feet carry more
    /// than on the level, and the vertical forces have no moment about the centre of mass.
    #[test]
    fn on_a_slope_the_shares_balance_about_the_line_of_gravity() {
        let (robot, _, q, q_urdf) = shipped();
        let load = StanceLoad::new(&robot, &q_urdf, 1.0);
        let feet = feet_in_body(&robot, &q);
        // Nose up by 10°: body → world is a rotation of −10° about y (x forward, z up).
        let attitude = UnitQuaternion::from_euler_angles(0.0, -10f64.to_radians(), 0.0);
        let up = attitude.inverse() * Vector3::z();
        let level = load.shares(&feet, [true; 4], &Vector3::z());
        let uphill = load.shares(&feet, [true; 4], &up);
        let moment: Vector3<f64> = (0..4).map(|i| (feet[i] - load.com_in_body).cross(&(up * uphill[i]))).sum();
        assert!(moment.norm() < 1e-3 * load.weight * 0.1, "moment about the CoM {moment:?} for shares {uphill:?}");
        assert!((uphill.iter().sum::<f64>() - load.weight).abs() < 1e-9 * load.weight);
        // The hind pair's share grows by about h·tan(10°) over the hips' spacing.
        let hind = |f: &[f64; 4]| f[LegId::Lh as usize] + f[LegId::Rh as usize];
        let spacing = feet[LegId::Lf as usize].x - feet[LegId::Lh as usize].x;
        let shift = (load.com_in_body.z - feet[0].z) * 10f64.to_radians().tan() / spacing;
        assert!(
            ((hind(&uphill) - hind(&level)) / load.weight - shift).abs() < 0.02,
            "{level:?} -> {uphill:?}, shift {shift}"
        );
    }

    #[test]
    fn a_diagonal_pair_carries_everything_and_a_swing_foot_nothing() {
        let (robot, _, q, q_urdf) = shipped();
        let load = StanceLoad::new(&robot, &q_urdf, 1.0);
        let feet = feet_in_body(&robot, &q);
        let f = load.shares(&feet, [true, false, false, true], &Vector3::z());
        assert_eq!((f[1], f[2]), (0.0, 0.0));
        assert!((f[0] + f[3] - load.weight).abs() < 1e-9 * load.weight && f[0] > 0.0 && f[3] > 0.0, "{f:?}");
        assert_eq!(load.shares(&feet, [false; 4], &Vector3::z()), [0.0; 4]);
        assert_eq!(StanceLoad::new(&robot, &q_urdf, 0.0).shares(&feet, [true; 4], &Vector3::z()), [0.0; 4]);
    }

    /// The torques are those of the stance legs pushing their shares: checked by virtual work
    /// against a finite-difference Jacobian of the URDF chain itself (independent of the D-H fit).
    #[test]
    fn the_torques_push_each_foot_down_by_its_share() {
        let (robot, _, q, q_urdf) = shipped();
        let load = StanceLoad::new(&robot, &q_urdf, 1.0);
        let feet = feet_in_body(&robot, &q);
        let stance = [true, false, true, true];
        let attitude = UnitQuaternion::from_euler_angles(0.05, -0.08, 0.3);
        let tau = load.torques(&robot, &q, &feet, stance, &attitude);
        let up = attitude.inverse() * Vector3::z();
        let shares = load.shares(&feet, stance, &up);
        for leg in LegId::ALL {
            let i = leg as usize;
            let q_leg = JointAngles::new(q_urdf[i * 3], q_urdf[i * 3 + 1], q_urdf[i * 3 + 2]);
            for k in 0..3 {
                let h = 1e-6;
                let mut plus = q_leg;
                plus[k] += h;
                let mut minus = q_leg;
                minus[k] -= h;
                let dp = (robot.foot_position_by_urdf_chain(leg, &plus)
                    - robot.foot_position_by_urdf_chain(leg, &minus))
                    / (2.0 * h);
                // Virtual work: τ_k = (force the foot applies to the ground) · ∂p/∂q_k.
                let expected = (-up * shares[i]).dot(&dp);
                assert!((tau[i * 3 + k] - expected).abs() < 1e-5, "{leg} joint {k}: {} vs {expected}", tau[i * 3 + k]);
            }
        }
        assert_eq!(&tau[3..6], &[0.0; 3], "rf swings");
    }
}
