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

/// Where a URDF mesh file would be on disk: `package://NAME/path` through the folders of
/// `ROS_PACKAGE_PATH` (the ROS convention), then a parent of the URDF's folder named NAME, then
/// the URDF's folder and its parents; `file://` as given; plain paths against the URDF's folder.
pub fn resolve_mesh_path(filename: &str, urdf_dir: &Path) -> Option<PathBuf> {
    let package_paths: Vec<PathBuf> = std::env::var_os("ROS_PACKAGE_PATH").map(|v| std::env::split_paths(&v).collect()).unwrap_or_default();
    resolve_mesh_path_in(filename, urdf_dir, &package_paths)
}

/// [`resolve_mesh_path`] with the package folders given.
pub fn resolve_mesh_path_in(filename: &str, urdf_dir: &Path, package_paths: &[PathBuf]) -> Option<PathBuf> {
    if let Some(rest) = filename.strip_prefix("package://") {
        let (package, path) = rest.split_once('/')?;
        let named = |dir: &Path| dir.file_name().is_some_and(|n| n == package);
        let from_package_paths = package_paths.iter().flat_map(|d| [d.join(package).join(path), if named(d) { d.join(path) } else { PathBuf::new() }]);
        let from_named_parent = urdf_dir.ancestors().filter(|d| named(d)).map(|d| d.join(path));
        // A package's meshes usually sit at <package root>/<path>, the URDF in <package root>/urdf/.
        let from_parents = urdf_dir.ancestors().take(3).map(|d| d.join(path));
        let found = from_package_paths.chain(from_named_parent).chain(from_parents).find(|c| !c.as_os_str().is_empty() && c.exists());
        Some(found.unwrap_or_else(|| urdf_dir.join(path)))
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

impl RobotModel {
    /// The moment of inertia about joint `joint`'s axis of everything that joint moves (its child
    /// link and all links below it), at the URDF joint angles `q_urdf`, kg·m²; 0 for a joint the
    /// URDF does not have.
    pub fn inertia_about_joint(&self, joint: &str, q_urdf: &[f64; 12]) -> f64 {
        let Some(j) = self.urdf.joints.iter().find(|j| j.name == joint) else { return 0.0 };
        let poses: BTreeMap<String, Isometry3<f64>> = self.link_poses(&Isometry3::identity(), q_urdf).into_iter().collect();
        let Some(child_pose) = poses.get(&j.child.link) else { return 0.0 };
        let axis = (child_pose.rotation * Vector3::from(*j.axis.xyz)).normalize();
        let on_axis = child_pose.translation.vector;
        let mut below = vec![j.child.link.as_str()];
        let mut k = 0;
        while k < below.len() {
            let parent = below[k];
            below.extend(self.urdf.joints.iter().filter(|c| c.parent.link == parent).map(|c| c.child.link.as_str()));
            k += 1;
        }
        let mut total = 0.0;
        for link in self.urdf.links.iter().filter(|l| below.contains(&l.name.as_str())) {
            let Some(pose) = poses.get(&link.name) else { continue };
            let frame = pose * pose_to_isometry(&link.inertial.origin);
            let i = &link.inertial.inertia;
            let local = nalgebra::Matrix3::new(i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz);
            let rotation = frame.rotation.to_rotation_matrix();
            let about_centre = rotation.matrix() * local * rotation.matrix().transpose();
            // Parallel axes: the centre of mass's distance from the joint axis.
            let r = frame.translation.vector - on_axis;
            let off_axis = r - axis * r.dot(&axis);
            total += (axis.transpose() * about_centre * axis)[0] + link.inertial.mass.value * off_axis.norm_squared();
        }
        total
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn package_uris_are_found_through_the_package_path_and_a_parent_named_like_the_package() {
        let root = std::env::temp_dir().join(format!("quadvtc-pkg-{}", std::process::id()));
        let share = root.join("share");
        std::fs::create_dir_all(share.join("my_robot/meshes")).unwrap();
        std::fs::create_dir_all(share.join("my_robot/urdf")).unwrap();
        std::fs::write(share.join("my_robot/meshes/foot.stl"), "solid\n").unwrap();
        let elsewhere = root.join("elsewhere");
        std::fs::create_dir_all(&elsewhere).unwrap();
        let uri = "package://my_robot/meshes/foot.stl";
        let expected = share.join("my_robot/meshes/foot.stl");
        assert_eq!(resolve_mesh_path_in(uri, &elsewhere, std::slice::from_ref(&share)), Some(expected.clone()));
        assert_eq!(resolve_mesh_path_in(uri, &share.join("my_robot/urdf"), &[]), Some(expected.clone()));
        // example-robot-data's layout: package example-robot-data, paths below it several levels deep.
        std::fs::create_dir_all(root.join("example-robot-data/robots/go/urdf")).unwrap();
        std::fs::create_dir_all(root.join("example-robot-data/robots/go/meshes")).unwrap();
        std::fs::write(root.join("example-robot-data/robots/go/meshes/a.stl"), "solid\n").unwrap();
        assert_eq!(
            resolve_mesh_path_in("package://example-robot-data/robots/go/meshes/a.stl", &root.join("example-robot-data/robots/go/urdf"), &[]),
            Some(root.join("example-robot-data/robots/go/meshes/a.stl"))
        );
        std::fs::remove_dir_all(root).unwrap();
    }

    #[test]
    fn the_inertia_about_a_joint_is_the_links_below_it_by_parallel_axes() {
        let robot = RobotModel::from_urdf_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/quadvtc.urdf")).unwrap();
        let q = [0.0; 12];
        let knee = robot.inertia_about_joint("lf_knee", &q);
        let hip = robot.inertia_about_joint("lf_hip", &q);
        // The hip moves the shank too, and farther from its axis: more inertia; a joint the URDF
        // lacks has none.
        assert!(knee > 0.0 && hip > knee, "knee {knee}, hip {hip}");
        assert_eq!(robot.inertia_about_joint("no_such_joint", &q), 0.0);
        // By hand from the URDF's text: the shank (0.03 kg, centre 55 mm below the knee axis,
        // iyy 3.07e-5) and the foot fixed to it (0.01 kg at 110 mm, 5.76e-7), about y.
        let by_hand = 0.03 * 0.055f64.powi(2) + 3.07e-5 + 0.01 * 0.110f64.powi(2) + 5.76e-7;
        assert!((knee - by_hand).abs() < 1e-12, "{knee} vs {by_hand}");
    }
}
