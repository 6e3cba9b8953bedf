//! The URDF's own chain, composed joint by joint: link poses for the viewer and a cross-check of
//! the D-H fit; where a URDF's mesh files are on disk.

use super::{LegId, RobotModel};
use crate::kinematics::JointAngles;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub(crate) fn pose_to_isometry(pose: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = *pose.xyz;
    let [roll, pitch, yaw] = *pose.rpy;
    // URDF rpy: fixed-axis roll about x, then pitch about y, then yaw about z.
    Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_euler_angles(roll, pitch, yaw))
}

impl RobotModel {
    /// Foot position in {B} by composing the URDF's own joint origins and axis rotations for the
    /// given URDF joint angles (rad) — independent of the D-H derivation, for cross-checks.
    pub fn foot_position_by_urdf_chain(&self, id: LegId, q_urdf: &JointAngles) -> Vector3<f64> {
        let leg = self.leg(id);
        let by_child: BTreeMap<&str, &urdf_rs::Joint> = self.urdf.joints.iter().map(|j| (j.child.link.as_str(), j)).collect();
        let mut pose = Isometry3::identity();
        let mut link = leg.link_names[2].as_str();
        while let Some(joint) = by_child.get(link) {
            let mut motion = Isometry3::identity();
            if let Some(k) = leg.joint_names.iter().position(|n| n == &joint.name) {
                let axis = nalgebra::Unit::new_normalize(Vector3::from(*joint.axis.xyz));
                motion = Isometry3::from_parts(Translation3::identity(), UnitQuaternion::from_axis_angle(&axis, q_urdf[k]));
            }
            pose = pose_to_isometry(&joint.origin) * motion * pose;
            link = joint.parent.link.as_str();
        }
        (pose * nalgebra::Point3::from(leg.foot_in_shank)).coords
    }
}

impl RobotModel {
    /// Every URDF link's pose in the world for a body pose and the twelve URDF joint angles
    /// (rad, leg-major), by composing the URDF's joint origins and axis rotations. Joints that are
    /// not one of the legs' twelve stay at zero. Links come in the URDF's order.
    pub fn link_poses(&self, body_pose: &Isometry3<f64>, q_urdf: &[f64; 12]) -> Vec<(String, Isometry3<f64>)> {
        let mut angle_of: BTreeMap<&str, f64> = BTreeMap::new();
        for (i, leg) in self.legs.iter().enumerate() {
            for k in 0..3 {
                angle_of.insert(leg.joint_names[k].as_str(), q_urdf[i * 3 + k]);
            }
        }
        let by_child: BTreeMap<&str, &urdf_rs::Joint> = self.urdf.joints.iter().map(|j| (j.child.link.as_str(), j)).collect();
        let mut cache: BTreeMap<String, Isometry3<f64>> = BTreeMap::new();
        fn pose_of<'a>(
            link: &'a str,
            by_child: &BTreeMap<&'a str, &'a urdf_rs::Joint>,
            angle_of: &BTreeMap<&str, f64>,
            body_pose: &Isometry3<f64>,
            cache: &mut BTreeMap<String, Isometry3<f64>>,
        ) -> Isometry3<f64> {
            if let Some(p) = cache.get(link) {
                return *p;
            }
            let pose = match by_child.get(link) {
                None => *body_pose,
                Some(joint) => {
                    let parent = pose_of(joint.parent.link.as_str(), by_child, angle_of, body_pose, cache);
                    let angle = angle_of.get(joint.name.as_str()).copied().unwrap_or(0.0);
                    let motion = if angle != 0.0 {
                        let axis = nalgebra::Unit::new_normalize(Vector3::from(*joint.axis.xyz));
                        UnitQuaternion::from_axis_angle(&axis, angle)
                    } else {
                        UnitQuaternion::identity()
                    };
                    parent * pose_to_isometry(&joint.origin) * Isometry3::from_parts(Translation3::identity(), motion)
                }
            };
            cache.insert(link.to_string(), pose);
            pose
        }
        self.urdf
            .links
            .iter()
            .map(|l| (l.name.clone(), pose_of(l.name.as_str(), &by_child, &angle_of, body_pose, &mut cache)))
            .collect()
    }
}

/// The pose of a URDF `<origin>` as an isometry (translation, fixed-axis rpy).
pub fn origin_pose(origin: &urdf_rs::Pose) -> Isometry3<f64> {
    pose_to_isometry(origin)
}

/// Where a URDF mesh file would be on disk: `package://pkg/path` and `file://` are resolved
/// against the URDF's folder and its parents; plain paths against the URDF's folder.
pub fn resolve_mesh_path(filename: &str, urdf_dir: &Path) -> Option<PathBuf> {
    if let Some(rest) = filename.strip_prefix("package://") {
        let (_package, path) = rest.split_once('/')?;
        // A package's meshes usually sit at <package root>/<path>, the URDF in <package root>/urdf/.
        for dir in urdf_dir.ancestors().take(3) {
            let candidate = dir.join(path);
            if candidate.exists() {
                return Some(candidate);
            }
        }
        Some(urdf_dir.join(path))
    } else if let Some(path) = filename.strip_prefix("file://") {
        Some(PathBuf::from(path))
    } else {
        Some(urdf_dir.join(filename))
    }
}

impl RobotModel {
    /// The whole robot's centre of mass in the body frame at the URDF joint angles `q_urdf`
    /// (rad, leg-major), m: every link's mass at its inertial origin.
    pub fn center_of_mass(&self, q_urdf: &[f64; 12]) -> Vector3<f64> {
        let poses: BTreeMap<String, Isometry3<f64>> = self.link_poses(&Isometry3::identity(), q_urdf).into_iter().collect();
        let (mut moment, mut mass) = (Vector3::zeros(), 0.0);
        for link in &self.urdf.links {
            let m = link.inertial.mass.value;
            if let Some(pose) = poses.get(&link.name) {
                moment += (pose * pose_to_isometry(&link.inertial.origin)).translation.vector * m;
                mass += m;
            }
        }
        if mass > 0.0 { moment / mass } else { Vector3::zeros() }
    }
}
