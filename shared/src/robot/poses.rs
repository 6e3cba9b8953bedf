//! The URDF's own chain, composed joint by joint: link poses for the viewer and a cross-check of
//! the D-H fit; where a URDF's mesh files are on disk.

use super::{LegId, RobotModel};
use crate::paper::kinematics::JointAngles;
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
        let by_child: BTreeMap<&str, &urdf_rs::Joint> =
            self.urdf.joints.iter().map(|j| (j.child.link.as_str(), j)).collect();
        let mut pose = Isometry3::identity();
        let mut link = leg.link_names[2].as_str();
        while let Some(joint) = by_child.get(link) {
            let mut motion = Isometry3::identity();
            if let Some(k) = leg.joint_names.iter().position(|n| n == &joint.name) {
                let axis = nalgebra::Unit::new_normalize(Vector3::from(*joint.axis.xyz));
                motion =
                    Isometry3::from_parts(Translation3::identity(), UnitQuaternion::from_axis_angle(&axis, q_urdf[k]));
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
        let by_child: BTreeMap<&str, &urdf_rs::Joint> =
            self.urdf.joints.iter().map(|j| (j.child.link.as_str(), j)).collect();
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

/// The folders of `ROS_PACKAGE_PATH` (the ROS convention for finding `package://` files).
pub fn ros_package_path() -> Vec<PathBuf> {
    std::env::var_os("ROS_PACKAGE_PATH")
        .map(|v| std::env::split_paths(&v).filter(|p| !p.as_os_str().is_empty()).collect())
        .unwrap_or_default()
}

/// Where a URDF's mesh files are looked for: its folder, and the package folders.
#[derive(Debug, Clone, Copy)]
pub(crate) struct MeshFinder<'a> {
    pub urdf_dir: &'a Path,
    pub package_paths: &'a [PathBuf],
}

impl MeshFinder<'_> {
    /// The mesh file `filename` names, if it is on disk.
    pub fn find(&self, filename: &str) -> Option<PathBuf> {
        resolve_mesh_path_in(filename, self.urdf_dir, self.package_paths).filter(|p| p.is_file())
    }
}

/// Where a URDF mesh file would be on disk: `package://NAME/path` through `package_paths` (each
/// folder `D` holding packages, `D/NAME/path`, or a package itself when it is named `NAME`,
/// `D/path`), then a parent of the URDF's folder named NAME, then the URDF's folder and its
/// parents; `file://` as given; plain paths against the URDF's folder.
pub fn resolve_mesh_path_in(filename: &str, urdf_dir: &Path, package_paths: &[PathBuf]) -> Option<PathBuf> {
    if let Some(rest) = filename.strip_prefix("package://") {
        let (package, path) = rest.split_once('/')?;
        let named = |dir: &Path| dir.file_name().is_some_and(|n| n == package);
        let from_package_paths = package_paths
            .iter()
            .flat_map(|d| [d.join(package).join(path), if named(d) { d.join(path) } else { PathBuf::new() }]);
        let from_named_parent = urdf_dir.ancestors().filter(|d| named(d)).map(|d| d.join(path));
        // A package's meshes usually sit at <package root>/<path>, the URDF in <package root>/urdf/.
        let from_parents = urdf_dir.ancestors().take(3).map(|d| d.join(path));
        let found = from_package_paths
            .chain(from_named_parent)
            .chain(from_parents)
            .find(|c| !c.as_os_str().is_empty() && c.exists());
        Some(found.unwrap_or_else(|| urdf_dir.join(path)))
    } else if let Some(path) = filename.strip_prefix("file://") {
        Some(PathBuf::from(path))
    } else {
        Some(urdf_dir.join(filename))
    }
}

/// A mesh format a viewer can draw (rerun's `Asset3D`: STL, OBJ, glTF/GLB).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeshFormat {
    Stl,
    Obj,
    Gltf,
    Glb,
}

impl MeshFormat {
    /// By the file's extension (any case); `None` for other formats (e.g. Collada `.dae`).
    pub fn of(path: &Path) -> Option<MeshFormat> {
        match path.extension()?.to_str()?.to_ascii_lowercase().as_str() {
            "stl" => Some(MeshFormat::Stl),
            "obj" => Some(MeshFormat::Obj),
            "gltf" => Some(MeshFormat::Gltf),
            "glb" => Some(MeshFormat::Glb),
            _ => None,
        }
    }
}

/// What became of one `<visual>` mesh of the URDF.
#[derive(Debug, Clone, PartialEq)]
pub enum VisualMesh {
    /// On disk, in a format the viewer draws.
    Drawable { path: PathBuf, format: MeshFormat, scale: Vector3<f64> },
    /// On disk, in a format the viewer does not draw.
    Unsupported { path: PathBuf },
    /// Not found where the URDF's name leads.
    Missing { filename: String },
}

impl RobotModel {
    /// The mesh file a URDF `filename` names, if it is on disk (relative to the URDF, or a
    /// `package://` URI through [`RobotModel::package_paths`]).
    pub fn mesh_file(&self, filename: &str) -> Option<PathBuf> {
        MeshFinder { urdf_dir: self.source.parent().unwrap_or(Path::new(".")), package_paths: &self.package_paths }
            .find(filename)
    }

    /// The mesh of `visual`, found and classified; `None` when it is not a mesh.
    pub fn visual_mesh(&self, visual: &urdf_rs::Visual) -> Option<VisualMesh> {
        let urdf_rs::Geometry::Mesh { filename, scale } = &visual.geometry else { return None };
        let scale = scale.map_or(Vector3::repeat(1.0), |s| Vector3::new(s[0], s[1], s[2]));
        Some(match self.mesh_file(filename) {
            None => VisualMesh::Missing { filename: filename.clone() },
            Some(path) => match MeshFormat::of(&path) {
                Some(format) => VisualMesh::Drawable { path, format, scale },
                None => VisualMesh::Unsupported { path },
            },
        })
    }
}

impl RobotModel {
    /// The whole robot's centre of mass in the body frame at the URDF joint angles `q_urdf`
    /// (rad, leg-major), m: every link's mass at its inertial origin.
    pub fn center_of_mass(&self, q_urdf: &[f64; 12]) -> Vector3<f64> {
        let poses: BTreeMap<String, Isometry3<f64>> =
            self.link_poses(&Isometry3::identity(), q_urdf).into_iter().collect();
        let (mut moment, mut mass) = (Vector3::zeros(), 0.0);
        for link in &self.urdf.links {
            let m = link.inertial.mass.value;
            if let Some(pose) = poses.get(&link.name) {
                moment += (pose * pose_to_isometry(&link.inertial.origin)).translation.vector * m;
                mass += m;
            }
        }
        if mass > 0.0 {
            moment / mass
        } else {
            Vector3::zeros()
        }
    }
}

impl RobotModel {
    /// The moment of inertia about joint `joint`'s axis of everything that joint moves (its child
    /// link and all links below it), at the URDF joint angles `q_urdf`, kg·m²; 0 for a joint the
    /// URDF does not have.
    pub fn inertia_about_joint(&self, joint: &str, q_urdf: &[f64; 12]) -> f64 {
        let Some(j) = self.urdf.joints.iter().find(|j| j.name == joint) else { return 0.0 };
        let poses: BTreeMap<String, Isometry3<f64>> =
            self.link_poses(&Isometry3::identity(), q_urdf).into_iter().collect();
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
            resolve_mesh_path_in(
                "package://example-robot-data/robots/go/meshes/a.stl",
                &root.join("example-robot-data/robots/go/urdf"),
                &[]
            ),
            Some(root.join("example-robot-data/robots/go/meshes/a.stl"))
        );
        std::fs::remove_dir_all(root).unwrap();
    }

    #[test]
    fn visual_meshes_are_found_through_the_given_package_folders_and_classed_by_format() {
        let root = std::env::temp_dir().join(format!("quadvtc-visual-{}", std::process::id()));
        std::fs::create_dir_all(root.join("pkgs/my_robot/meshes")).unwrap();
        for f in ["body.STL", "leg.obj", "arm.dae"] {
            std::fs::write(root.join("pkgs/my_robot/meshes").join(f), "solid\n").unwrap();
        }
        let urdf = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/quadvtc.urdf");
        let text = std::fs::read_to_string(&urdf).unwrap();
        let mesh = |name: &str| urdf_rs::Visual {
            name: None,
            origin: urdf_rs::Pose::default(),
            geometry: urdf_rs::Geometry::Mesh {
                filename: format!("package://my_robot/meshes/{name}"),
                scale: Some(urdf_rs::Vec3([0.001, 0.001, 0.001])),
            },
            material: None,
        };
        // Without the package folder (and nothing named my_robot above the URDF): not found.
        let without = RobotModel::from_urdf_str(&text, &urdf).unwrap();
        assert_eq!(
            without.visual_mesh(&mesh("body.STL")),
            Some(VisualMesh::Missing { filename: "package://my_robot/meshes/body.STL".into() })
        );
        let with = RobotModel::from_urdf_str_with_packages(&text, &urdf, &[root.join("pkgs")]).unwrap();
        assert_eq!(with.package_paths[0], root.join("pkgs"));
        let meshes = root.join("pkgs/my_robot/meshes");
        assert_eq!(
            with.visual_mesh(&mesh("body.STL")),
            Some(VisualMesh::Drawable {
                path: meshes.join("body.STL"),
                format: MeshFormat::Stl,
                scale: Vector3::repeat(0.001)
            })
        );
        assert!(matches!(
            with.visual_mesh(&mesh("leg.obj")),
            Some(VisualMesh::Drawable { format: MeshFormat::Obj, .. })
        ));
        assert_eq!(with.visual_mesh(&mesh("arm.dae")), Some(VisualMesh::Unsupported { path: meshes.join("arm.dae") }));
        assert_eq!(with.visual_mesh(&with.urdf.links[0].visual[0]), None, "the shipped robot's visuals are primitives");
        // A package's own folder works too.
        let own = RobotModel::from_urdf_str_with_packages(&text, &urdf, &[root.join("pkgs/my_robot")]).unwrap();
        assert!(matches!(own.visual_mesh(&mesh("leg.obj")), Some(VisualMesh::Drawable { .. })));
        std::fs::remove_dir_all(root).unwrap();
    }

    #[test]
    fn the_inertia_about_a_joint_is_the_links_below_it_by_parallel_axes() {
        let robot =
            RobotModel::from_urdf_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/quadvtc.urdf")).unwrap();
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
