//! The robot model, derived from a URDF loaded with urdf-rs.
//!
//! The loader does not know our link or joint names. It finds the **root link** (the body; its
//! frame is the body frame {B}: x forward, y left, z up), then every chain of movable joints
//! that starts at the root: a leg is a chain of exactly three revolute (or continuous) joints (side swing, hip,
//! knee, in that order from the body), fixed joints anywhere in between. The foot is the farthest
//! point below the knee: a link attached by fixed joints (a foot frame) or the centre of a sphere
//! collision. Legs are named by where their hips are: x > 0 front, y > 0 left.
//!
//! From the joint origins and axes at zero angles it derives, per leg, the paper's leg base frame
//! {0} (`docs/frames.md`), the lengths L1, L2, L3, and the sign between each URDF joint angle and
//! the paper's angle; a URDF whose legs do not fit the paper's chain gets a [`RobotError`] naming
//! the file, the joint and what was expected. Meshes are never loaded: kinematics and dynamics
//! need none, and a viewer that lacks a mesh file is warned once, in [`RobotModel::warnings`].
//!
//! The model's types are here; `loader` derives them from the URDF (`urdf_lint` checks its
//! numbers first), [`poses`] composes the URDF's own chain (link poses for the viewer, a
//! cross-check of the D-H fit) and finds mesh files.

pub mod joint_ranges;
mod loader;
pub mod mesh_bounds;
pub mod poses;
mod urdf_lint;

pub use joint_ranges::RangeSource;
pub use poses::{origin_pose, resolve_mesh_path_in, ros_package_path, MeshFormat, VisualMesh};

use crate::paper::kinematics::{
    foot_jacobian_in_leg_frame, foot_position_in_leg_frame, inverse_kinematics_in_leg_frame, IkError, JointAngles,
    JointLimits, LegLengths,
};
use nalgebra::{Matrix3, Vector3};

use std::fmt;
use std::path::PathBuf;

/// The four legs, in the order used by every array in quadvtc.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum LegId {
    /// Left front.
    Lf = 0,
    /// Right front.
    Rf = 1,
    /// Left hind.
    Lh = 2,
    /// Right hind.
    Rh = 3,
}

impl LegId {
    pub const ALL: [LegId; 4] = [LegId::Lf, LegId::Rf, LegId::Lh, LegId::Rh];

    /// Short lower-case name: `lf`, `rf`, `lh`, `rh`.
    pub fn name(self) -> &'static str {
        ["lf", "rf", "lh", "rh"][self as usize]
    }

    /// Parse `lf|rf|lh|rh` (case-insensitive).
    pub fn parse(text: &str) -> Option<LegId> {
        LegId::ALL.into_iter().find(|l| l.name().eq_ignore_ascii_case(text))
    }

    pub fn is_left(self) -> bool {
        matches!(self, LegId::Lf | LegId::Lh)
    }
}

impl fmt::Display for LegId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The leg base frame {0} of one leg, expressed in the body frame {B}.
///
/// `axes` has the unit vectors x0, y0, z0 as columns. For a right leg the frame is the mirror
/// image of the left leg's (determinant −1): the same paper angles give mirror-image poses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegFrame {
    /// Origin of {0} in {B}, m: on the side-swing axis, level with the hip joint.
    pub origin: Vector3<f64>,
    /// Columns x0, y0, z0 in {B}; orthonormal, determinant ±1.
    pub axes: Matrix3<f64>,
}

impl LegFrame {
    /// A point given in {0} expressed in {B}, m.
    pub fn point_to_body(&self, p_leg: &Vector3<f64>) -> Vector3<f64> {
        self.origin + self.axes * p_leg
    }

    /// A point given in {B} expressed in {0}, m.
    pub fn point_to_leg(&self, p_body: &Vector3<f64>) -> Vector3<f64> {
        self.axes.transpose() * (p_body - self.origin)
    }

    /// A free vector (velocity, displacement) in {0} expressed in {B}.
    pub fn vector_to_body(&self, v_leg: &Vector3<f64>) -> Vector3<f64> {
        self.axes * v_leg
    }

    /// A free vector in {B} expressed in {0}.
    pub fn vector_to_leg(&self, v_body: &Vector3<f64>) -> Vector3<f64> {
        self.axes.transpose() * v_body
    }

    /// +1 for a right-handed frame (left legs), −1 for a mirrored one (right legs).
    pub fn handedness(&self) -> f64 {
        self.axes.determinant().signum()
    }
}

/// One leg of the robot as the paper models it.
#[derive(Debug, Clone, PartialEq)]
pub struct LegModel {
    pub id: LegId,
    /// URDF names of the side-swing, hip and knee joints.
    pub joint_names: [String; 3],
    /// URDF names of the links each joint moves (side-swing bracket, thigh, shank).
    pub link_names: [String; 3],
    pub lengths: LegLengths,
    pub frame: LegFrame,
    /// `θ_paper = sign · q_urdf` for each joint (±1).
    pub joint_sign: [f64; 3],
    /// Joint limits in the paper's convention, rad: the range feasibility checks use
    /// ([`joint_ranges`]).
    pub limits: JointLimits,
    /// Whether each joint is `continuous` in the URDF: no position limits there, none in the
    /// physics.
    pub continuous: [bool; 3],
    /// Where each joint's range in `limits` comes from.
    pub range_source: [RangeSource; 3],
    /// Effort (torque) limit of each joint from the URDF, N·m.
    pub effort_limit: [f64; 3],
    /// Velocity limit of each joint from the URDF, rad/s.
    pub velocity_limit: [f64; 3],
    /// Radius of the foot's contact sphere, m: a sphere collision's, or one sized from a foot
    /// frame's collision geometry (0 when it has none the loader can size).
    pub foot_radius: f64,
    /// Whether the foot is a sphere collision of the URDF (else physics adds the contact sphere).
    pub foot_is_sphere: bool,
    /// The link the foot point belongs to (the shank, or a link fixed below it).
    pub foot_link: String,
    /// Mass moved by each joint (the link and everything fixed to it), kg.
    pub link_masses: [f64; 3],
    /// The foot point in the shank link's frame (the knee's child link), m.
    pub foot_in_shank: Vector3<f64>,
}

impl LegModel {
    /// Paper angles from URDF joint angles (rad).
    pub fn paper_from_urdf(&self, q_urdf: &JointAngles) -> JointAngles {
        q_urdf.component_mul(&Vector3::from(self.joint_sign))
    }

    /// URDF joint angles from paper angles (rad). The signs are ±1, so this is its own inverse.
    pub fn urdf_from_paper(&self, q_paper: &JointAngles) -> JointAngles {
        q_paper.component_mul(&Vector3::from(self.joint_sign))
    }

    /// Foot position in the body frame {B} for paper angles, m.
    pub fn foot_position_in_body(&self, q: &JointAngles) -> Vector3<f64> {
        self.frame.point_to_body(&foot_position_in_leg_frame(&self.lengths, q))
    }

    /// Foot Jacobian `∂p_B/∂q` (body frame, paper angles), m/rad.
    pub fn foot_jacobian_in_body(&self, q: &JointAngles) -> Matrix3<f64> {
        self.frame.axes * foot_jacobian_in_leg_frame(&self.lengths, q)
    }

    /// Paper angles putting the foot at `p_body` ({B}, m), within the joint limits.
    pub fn inverse_kinematics_in_body(&self, p_body: &Vector3<f64>) -> Result<JointAngles, IkError> {
        inverse_kinematics_in_leg_frame(&self.lengths, &self.limits, &self.frame.point_to_leg(p_body))
    }
}

/// The whole robot.
#[derive(Debug, Clone)]
pub struct RobotModel {
    /// The URDF's `<robot name>`.
    pub name: String,
    /// Where it came from (for messages).
    pub source: PathBuf,
    /// The root (body) link's name.
    pub root_link: String,
    /// Legs in [`LegId`] order.
    pub legs: [LegModel; 4],
    /// Mass of the body: the root link and every link fixed to it, kg.
    pub body_mass: f64,
    /// Mass of everything, kg.
    pub total_mass: f64,
    /// Things a viewer will lack (missing mesh files), said once.
    pub warnings: Vec<String>,
    /// The parsed URDF, for the physics and the viewer.
    pub urdf: urdf_rs::Robot,
    /// Folders searched for `package://NAME/…` meshes: those given to the loader, then
    /// `ROS_PACKAGE_PATH`'s.
    pub package_paths: Vec<PathBuf>,
}

/// Why a URDF could not become a [`RobotModel`]. Every message names the file.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotError {
    pub file: PathBuf,
    /// The URDF element concerned, e.g. `joint 'lf_knee'` (empty for file-level errors).
    pub element: String,
    pub problem: String,
}

impl RobotError {
    /// The message without the file: the element (if any) and the problem.
    pub fn what(&self) -> String {
        if self.element.is_empty() {
            self.problem.clone()
        } else {
            format!("{}: {}", self.element, self.problem)
        }
    }
}

impl fmt::Display for RobotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.file.display(), self.what())
    }
}

impl std::error::Error for RobotError {}

impl RobotModel {
    /// URDF joint angles (rad, leg-major) from each leg's paper angles.
    pub fn urdf_angles(&self, q_paper: &[JointAngles; 4]) -> [f64; 12] {
        std::array::from_fn(|i| self.legs[i / 3].urdf_from_paper(&q_paper[i / 3])[i % 3])
    }

    /// Size the contact sphere of every foot without a sphere collision (a foot frame), m.
    pub fn set_contact_radius(&mut self, radius: f64) {
        for leg in &mut self.legs {
            if !leg.foot_is_sphere {
                leg.foot_radius = radius;
            }
        }
    }

    pub fn leg(&self, id: LegId) -> &LegModel {
        &self.legs[id as usize]
    }

    /// Smallest effort limit over all joints, N·m.
    pub fn min_effort_limit(&self) -> f64 {
        self.legs.iter().flat_map(|l| l.effort_limit).fold(f64::INFINITY, f64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};
    use std::collections::BTreeMap;
    use std::path::Path;

    fn shipped() -> RobotModel {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/quadvtc.urdf");
        RobotModel::from_urdf_file(&path).unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn shipped_urdf_has_the_papers_leg() {
        let robot = shipped();
        for leg in &robot.legs {
            assert!((leg.lengths.l1 - 0.0439).abs() < 1e-12, "{:?}", leg.lengths);
            assert!((leg.lengths.l2 - 0.110).abs() < 1e-12);
            assert!((leg.lengths.l3 - 0.110).abs() < 1e-12);
            let paper = JointLimits::paper();
            assert!((leg.limits.lower - paper.lower).abs().max() < 1e-4, "{:?}", leg.limits);
            assert!((leg.limits.upper - paper.upper).abs().max() < 1e-4);
            assert_eq!(leg.handedness_sign(), if leg.id.is_left() { 1.0 } else { -1.0 });
        }
        assert!(robot.warnings.is_empty(), "{:?}", robot.warnings);
    }

    impl LegModel {
        fn handedness_sign(&self) -> f64 {
            self.frame.handedness()
        }
    }

    #[test]
    fn mirrored_legs_give_mirrored_feet() {
        let robot = shipped();
        let q = Vector3::new(0.3, 0.5, -1.0);
        let lf = robot.leg(LegId::Lf).foot_position_in_body(&q) - robot.leg(LegId::Lf).frame.origin;
        let rf = robot.leg(LegId::Rf).foot_position_in_body(&q) - robot.leg(LegId::Rf).frame.origin;
        assert!((lf - Vector3::new(rf.x, -rf.y, rf.z)).norm() < 1e-12, "{lf:?} {rf:?}");
        // Positive hip angle swings the foot backward on every leg (knees behind: all-elbow).
        for leg in &robot.legs {
            let p = leg.foot_position_in_body(&Vector3::new(0.0, 0.2, 0.0)) - leg.frame.origin;
            assert!(p.x < 0.0 && p.z < 0.0, "{}: {p:?}", leg.id);
        }
    }

    #[test]
    fn link_poses_put_each_foot_where_the_leg_model_does() {
        let robot = shipped();
        let body = Isometry3::from_parts(
            Translation3::new(0.1, -0.2, 0.3),
            UnitQuaternion::from_euler_angles(0.1, -0.05, 0.7),
        );
        let q: [f64; 12] = std::array::from_fn(|i| [0.2, 0.6, -1.1][i % 3] * if i < 6 { 1.0 } else { -0.5 });
        let poses: BTreeMap<String, Isometry3<f64>> = robot.link_poses(&body, &q).into_iter().collect();
        for leg in &robot.legs {
            let k = leg.id as usize * 3;
            let q_leg = leg.paper_from_urdf(&Vector3::new(q[k], q[k + 1], q[k + 2]));
            let expected = body * nalgebra::Point3::from(leg.foot_position_in_body(&q_leg));
            let shank = poses[&leg.link_names[2]];
            let got = shank * nalgebra::Point3::from(leg.foot_in_shank);
            assert!((got - expected).norm() < 1e-12, "{}", leg.id);
        }
        assert_eq!(poses["base_link"], body);
    }
}
