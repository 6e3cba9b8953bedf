//! Posture control from the leg-vector loop (paper section 4.1, eq. 28–31), and the nominal stance.
//!
//! Frames: the **ground frame** {G} has its origin at `Op`, the projection of the body origin `O`
//! onto the plane of the foot(-sphere centre)s, x forward, y left, z up, turned with the body's
//! yaw. The body frame {B} is {G} turned by the attitude `R` and lifted by the body height `h`
//! (`O_pO = (0, 0, h)`). For each leg `a`:
//!
//! ```text
//! O_pB_a + B_aA_a = O_pO + O A_a                    (eq. 28)
//! B_aA_a = O_pO + R · OA_a,body − O_pB_a            (eq. 30, 31)
//! ```
//!
//! `OA_a,body` is the leg base frame's origin in {B} (the hip offset, from the URDF), `O_pB_a` the
//! foot point in {G}. The leg vector `B_aA_a` (foot to hip, in {G}) turned into the leg frame gives
//! the foot target for inverse kinematics: `p_0 = F_aᵀ · Rᵀ · (−B_aA_a)`.

use crate::paper::kinematics::{IkError, JointAngles};
use crate::robot::{LegId, RobotModel};
use nalgebra::{Rotation3, Vector3};
use std::fmt;

/// The stance the gait is planned around: body height and the four foot points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NominalStance {
    /// h, m: height of the body origin above the plane of the foot-sphere centres.
    pub body_height: f64,
    /// `O_pB_a`: foot points in the ground frame {G}, m, in [`LegId`] order.
    pub feet: [Vector3<f64>; 4],
}

impl NominalStance {
    /// Feet straight below each leg frame's origin, offset outward by L1 along the hip axis, with
    /// the body level at `body_height` (m) above them: the paper's check pose (0°, 30°, −60°) for
    /// our robot at h = 190.5256 mm.
    pub fn below_hips(robot: &RobotModel, body_height: f64) -> Self {
        let feet = LegId::ALL.map(|id| {
            let leg = robot.leg(id);
            let p = leg.frame.origin + leg.frame.axes.column(1) * leg.lengths.l1;
            Vector3::new(p.x, p.y, 0.0)
        });
        NominalStance { body_height, feet }
    }

    /// Foot point of `leg` in the body frame {B} for a level body, m.
    pub fn foot_in_body(&self, leg: LegId) -> Vector3<f64> {
        self.feet[leg as usize] - Vector3::new(0.0, 0.0, self.body_height)
    }
}

/// Which leg could not take the posture, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct PostureError {
    pub leg: LegId,
    pub cause: IkError,
}

impl fmt::Display for PostureError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "leg {}: {}", self.leg, self.cause)
    }
}

impl std::error::Error for PostureError {}

/// Eq. 31: the leg vectors `B_aA_a` (foot to leg-frame origin) in the ground frame {G}, m.
///
/// `body_height` is `h` in `O_pO = (0, 0, h)`, `attitude` the body's rotation `R` from {B} to {G},
/// `feet` the foot points `O_pB_a` in {G}.
pub fn leg_vectors(
    robot: &RobotModel,
    body_height: f64,
    attitude: &Rotation3<f64>,
    feet: &[Vector3<f64>; 4],
) -> [Vector3<f64>; 4] {
    let body_origin = Vector3::new(0.0, 0.0, body_height);
    LegId::ALL.map(|id| body_origin + attitude * robot.leg(id).frame.origin - feet[id as usize])
}

/// Foot targets in each leg's base frame {0} for the body at `body_height` and `attitude` over the
/// ground points `feet` (eq. 31 turned into the leg frames), m.
pub fn foot_targets_in_leg_frames(
    robot: &RobotModel,
    body_height: f64,
    attitude: &Rotation3<f64>,
    feet: &[Vector3<f64>; 4],
) -> [Vector3<f64>; 4] {
    let vectors = leg_vectors(robot, body_height, attitude, feet);
    LegId::ALL.map(|id| {
        let leg = robot.leg(id);
        leg.frame.vector_to_leg(&(attitude.inverse() * -vectors[id as usize]))
    })
}

/// The joint angles (paper convention, rad) that hold the body at `body_height` and `attitude`
/// with the feet on `feet` ({G}, m): eq. 31, then inverse kinematics on every leg.
pub fn joint_targets(
    robot: &RobotModel,
    body_height: f64,
    attitude: &Rotation3<f64>,
    feet: &[Vector3<f64>; 4],
) -> Result<[JointAngles; 4], PostureError> {
    let targets = foot_targets_in_leg_frames(robot, body_height, attitude, feet);
    let mut q = [JointAngles::zeros(); 4];
    for id in LegId::ALL {
        let leg = robot.leg(id);
        q[id as usize] =
            crate::paper::kinematics::inverse_kinematics_in_leg_frame(&leg.lengths, &leg.limits, &targets[id as usize])
                .map_err(|cause| PostureError { leg: id, cause })?;
    }
    Ok(q)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::paper::kinematics::foot_position_in_leg_frame;
    use std::path::Path;

    fn robot() -> RobotModel {
        RobotModel::from_urdf_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/quadvtc.urdf")).unwrap()
    }

    #[test]
    fn level_attitude_gives_the_nominal_stance() {
        let robot = robot();
        let stance = NominalStance::below_hips(&robot, 0.1905256);
        let q = joint_targets(&robot, stance.body_height, &Rotation3::identity(), &stance.feet).unwrap();
        for id in LegId::ALL {
            let expected = Vector3::new(0.0, 30.0f64.to_radians(), -60.0f64.to_radians());
            assert!((q[id as usize] - expected).abs().max() < 1e-6, "{id}: {:?}", q[id as usize]);
        }
    }

    #[test]
    fn tilted_body_keeps_the_feet_on_the_same_world_points() {
        let robot = robot();
        let stance = NominalStance::below_hips(&robot, 0.1905256);
        for (roll, pitch, yaw) in
            [(3.0, 0.0, 0.0), (0.0, -4.0, 0.0), (0.0, 0.0, 5.0), (2.0, -3.0, 4.0), (-5.0, 5.0, -2.0)]
        {
            let attitude =
                Rotation3::from_euler_angles(f64::to_radians(roll), f64::to_radians(pitch), f64::to_radians(yaw));
            let q = joint_targets(&robot, stance.body_height, &attitude, &stance.feet).unwrap();
            for id in LegId::ALL {
                let leg = robot.leg(id);
                let foot_body = leg.frame.point_to_body(&foot_position_in_leg_frame(&leg.lengths, &q[id as usize]));
                let foot_ground = Vector3::new(0.0, 0.0, stance.body_height) + attitude * foot_body;
                let error = (foot_ground - stance.feet[id as usize]).norm();
                assert!(error <= 1e-9, "{id} at rpy ({roll}, {pitch}, {yaw}): foot off by {error} m");
            }
            // A tilt must actually change the joints (the test would pass trivially otherwise).
            let level = joint_targets(&robot, stance.body_height, &Rotation3::identity(), &stance.feet).unwrap();
            assert!((q[0] - level[0]).abs().max() > 1e-3);
        }
    }

    #[test]
    fn unreachable_posture_names_the_leg() {
        let robot = robot();
        let stance = NominalStance::below_hips(&robot, 0.30);
        let e = joint_targets(&robot, stance.body_height, &Rotation3::identity(), &stance.feet).unwrap_err();
        assert_eq!(e.leg, LegId::Lf);
        assert!(e.to_string().starts_with("leg lf: foot target"), "{e}");
    }
}
