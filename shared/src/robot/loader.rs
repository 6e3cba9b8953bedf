//! Deriving the [`RobotModel`] from a URDF: the tree of links and joints, the four leg chains
//! traced from the body, each fitted to the paper's D-H chain (module documentation of
//! [`crate::robot`]).

use super::poses::{pose_to_isometry, ros_package_path, MeshFinder};
use super::urdf_lint::check_numeric_attributes;
use super::{LegFrame, LegId, LegModel, RangeSource, RobotError, RobotModel};
use crate::paper::kinematics::{wrap_angle, JointLimits, KneeBend, LegLengths};
use nalgebra::{Isometry3, Matrix3, Vector3};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Geometric tolerance for "lies on", "is parallel", m or cosine.
const FIT_TOLERANCE: f64 = 1e-6;

/// Everything below a link reached by fixed joints only, with each link's pose relative to it.
struct Tree<'a> {
    joints_by_parent: BTreeMap<&'a str, Vec<&'a urdf_rs::Joint>>,
    links: BTreeMap<&'a str, &'a urdf_rs::Link>,
}

impl<'a> Tree<'a> {
    /// Links fixed to `link` (including itself) with their pose in `link`'s frame.
    fn fixed_group(&self, link: &'a str) -> Vec<(&'a str, Isometry3<f64>)> {
        let mut out = vec![(link, Isometry3::identity())];
        let mut i = 0;
        while i < out.len() {
            let (name, pose) = out[i];
            for joint in self.joints_by_parent.get(name).into_iter().flatten() {
                if joint.joint_type == urdf_rs::JointType::Fixed {
                    out.push((joint.child.link.as_str(), pose * pose_to_isometry(&joint.origin)));
                }
            }
            i += 1;
        }
        out
    }

    /// Movable joints directly below the fixed group of `link`, each with the pose of its parent
    /// link in `link`'s frame.
    fn movable_children(&self, link: &'a str) -> Vec<(&'a urdf_rs::Joint, Isometry3<f64>)> {
        let mut out = Vec::new();
        for (name, pose) in self.fixed_group(link) {
            for joint in self.joints_by_parent.get(name).into_iter().flatten() {
                if joint.joint_type != urdf_rs::JointType::Fixed {
                    out.push((*joint, pose));
                }
            }
        }
        out
    }

    fn group_mass(&self, link: &'a str) -> f64 {
        self.fixed_group(link).iter().map(|(name, _)| self.links.get(name).map_or(0.0, |l| l.inertial.mass.value)).sum()
    }
}

/// The pieces of one leg found in the URDF, at zero joint angles, in the body frame.
struct LegChain<'a> {
    joints: [&'a urdf_rs::Joint; 3],
    /// Joint origins in {B}, m.
    origins: [Vector3<f64>; 3],
    /// Joint axes in {B}, unit.
    axes: [Vector3<f64>; 3],
    /// Foot point in {B}, m, and its sphere radius.
    foot: Vector3<f64>,
    foot_radius: f64,
    foot_is_sphere: bool,
    foot_link: String,
    /// Whether each joint is `continuous` (no position limits).
    continuous: [bool; 3],
    /// The same foot point in the shank link's frame, m.
    foot_in_shank: Vector3<f64>,
}

impl RobotModel {
    /// Load and derive the model from a URDF file (`package://` meshes through `ROS_PACKAGE_PATH`).
    pub fn from_urdf_file(path: &Path) -> Result<RobotModel, RobotError> {
        Self::from_urdf_file_with_packages(path, &[])
    }

    /// [`RobotModel::from_urdf_file`], looking for `package://` meshes in `package_paths` before
    /// the folders of `ROS_PACKAGE_PATH` (a foot's mesh can size its contact sphere).
    pub fn from_urdf_file_with_packages(path: &Path, package_paths: &[PathBuf]) -> Result<RobotModel, RobotError> {
        let text = std::fs::read_to_string(path).map_err(|e| RobotError {
            file: path.to_path_buf(),
            element: String::new(),
            problem: format!("cannot read the URDF: {e}"),
        })?;
        Self::from_urdf_str_with_packages(&text, path, package_paths)
    }

    /// Load from URDF text; `source` names it in messages and resolves relative mesh paths.
    pub fn from_urdf_str(text: &str, source: &Path) -> Result<RobotModel, RobotError> {
        Self::from_urdf_str_with_packages(text, source, &[])
    }

    /// [`RobotModel::from_urdf_str`] with package folders (see [`RobotModel::from_urdf_file_with_packages`]).
    pub fn from_urdf_str_with_packages(
        text: &str,
        source: &Path,
        package_paths: &[PathBuf],
    ) -> Result<RobotModel, RobotError> {
        let err = |element: String, problem: String| RobotError { file: source.to_path_buf(), element, problem };
        check_numeric_attributes(text, source)?;
        let urdf = urdf_rs::read_from_string(text).map_err(|e| err(String::new(), format!("not a valid URDF: {e}")))?;
        let mut searched = package_paths.to_vec();
        searched.extend(ros_package_path());
        Self::from_parsed(urdf, source, searched)
    }

    fn from_parsed(urdf: urdf_rs::Robot, source: &Path, package_paths: Vec<PathBuf>) -> Result<RobotModel, RobotError> {
        let meshes = MeshFinder { urdf_dir: source.parent().unwrap_or(Path::new(".")), package_paths: &package_paths };
        let err = |element: String, problem: String| RobotError { file: source.to_path_buf(), element, problem };
        let mut links = BTreeMap::new();
        for link in &urdf.links {
            if links.insert(link.name.as_str(), link).is_some() {
                return Err(err(format!("link '{}'", link.name), "is defined twice".into()));
            }
            if link.inertial.mass.value.is_nan() || link.inertial.mass.value < 0.0 {
                return Err(err(
                    format!("link '{}' <mass>", link.name),
                    format!("value {} must be >= 0 kg", link.inertial.mass.value),
                ));
            }
        }
        let mut joints_by_parent: BTreeMap<&str, Vec<&urdf_rs::Joint>> = BTreeMap::new();
        let mut parent_of: BTreeMap<&str, &str> = BTreeMap::new();
        let mut joint_names = BTreeSet::new();
        for joint in &urdf.joints {
            let element = format!("joint '{}'", joint.name);
            if !joint_names.insert(joint.name.as_str()) {
                return Err(err(element, "is defined twice".into()));
            }
            for (role, link) in [("parent", &joint.parent.link), ("child", &joint.child.link)] {
                if !links.contains_key(link.as_str()) {
                    return Err(err(element, format!("its {role} link '{link}' is not defined in the file")));
                }
            }
            if let Some(previous) = parent_of.insert(joint.child.link.as_str(), joint.parent.link.as_str()) {
                return Err(err(
                    element,
                    format!("link '{}' already has parent '{previous}'; a URDF must be a tree", joint.child.link),
                ));
            }
            joints_by_parent.entry(joint.parent.link.as_str()).or_default().push(joint);
        }
        // Cycles: walking up from any link must end at a root.
        for start in links.keys() {
            let mut seen = BTreeSet::new();
            let mut link = *start;
            while let Some(parent) = parent_of.get(link) {
                if !seen.insert(link) {
                    return Err(err(
                        format!("link '{start}'"),
                        "is part of a cycle of joints; a URDF must be a tree".into(),
                    ));
                }
                link = parent;
            }
        }
        let roots: Vec<&str> = links.keys().copied().filter(|l| !parent_of.contains_key(l)).collect();
        let root = match roots.as_slice() {
            [root] => *root,
            [] => return Err(err(String::new(), "has no links".into())),
            many => {
                return Err(err(
                    String::new(),
                    format!("has {} root links ({}); expected one body", many.len(), many.join(", ")),
                ))
            }
        };
        let tree = Tree { joints_by_parent, links };

        // Every movable joint reached from the body through fixed joints starts a leg.
        let mut chains = Vec::new();
        for (first, parent_pose) in tree.movable_children(root) {
            chains.push(Self::trace_leg(&tree, first, parent_pose, source, meshes)?);
        }
        if chains.len() != 4 {
            let names: Vec<String> = chains.iter().map(|c| format!("'{}'", c.joints[0].name)).collect();
            return Err(err(
                format!("link '{root}'"),
                if names.is_empty() {
                    "found no legs: no movable joint hangs from this link (directly or through fixed joints); a \
                     quadruped needs 4 legs, each of 3 revolute joints"
                        .to_string()
                } else {
                    format!(
                        "found {} legs (chains of movable joints starting at {}); a quadruped needs 4, each of 3 \
                         revolute joints",
                        chains.len(),
                        names.join(", ")
                    )
                },
            ));
        }

        let mut by_id: BTreeMap<LegId, LegModel> = BTreeMap::new();
        for chain in &chains {
            let leg = Self::fit_leg(&tree, chain, source)?;
            let element = format!("joint '{}'", chain.joints[0].name);
            if let Some(other) = by_id.get(&leg.id) {
                return Err(err(
                    element,
                    format!(
                        "this leg and the leg of joint '{}' both sit at the {} corner; expected one leg per corner",
                        other.joint_names[0], leg.id
                    ),
                ));
            }
            by_id.insert(leg.id, leg);
        }
        let legs: [LegModel; 4] = LegId::ALL.map(|id| by_id.remove(&id).expect("four legs in four distinct corners"));

        let body_mass = tree.group_mass(root);
        let total_mass = urdf.links.iter().map(|l| l.inertial.mass.value).sum();
        let warnings = Self::mesh_warnings(&urdf, source, &meshes);
        Ok(RobotModel {
            name: urdf.name.clone(),
            source: source.to_path_buf(),
            root_link: root.to_string(),
            legs,
            body_mass,
            total_mass,
            warnings,
            urdf,
            package_paths,
        })
    }

    /// Follow a leg from its first movable joint: exactly three revolute joints, one after another.
    fn trace_leg<'a>(
        tree: &Tree<'a>,
        first: &'a urdf_rs::Joint,
        first_parent_pose: Isometry3<f64>,
        source: &Path,
        meshes: MeshFinder<'_>,
    ) -> Result<LegChain<'a>, RobotError> {
        let err = |element: String, problem: String| RobotError { file: source.to_path_buf(), element, problem };
        let mut joints = Vec::new();
        let mut origins = Vec::new();
        let mut axes = Vec::new();
        let mut joint = first;
        let mut parent_pose = first_parent_pose; // pose of the joint's parent link in {B}
        let roles = ["side-swing (first)", "hip (second)", "knee (third)"];
        loop {
            let element = format!("joint '{}'", joint.name);
            match joint.joint_type {
                urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {}
                ref other => {
                    return Err(err(
                        element,
                        format!(
                            "is {other:?}, but as the {} joint of the leg starting at joint '{}' it must be revolute or continuous",
                            roles.get(joints.len()).copied().unwrap_or("next"),
                            first.name
                        )
                        .to_lowercase(),
                    ))
                }
            }
            let axis = Vector3::from(*joint.axis.xyz);
            if axis.norm().is_nan() || axis.norm() <= 1e-9 {
                return Err(err(element, format!("axis {:?} has zero length", *joint.axis.xyz)));
            }
            let limit = &joint.limit;
            let continuous = joint.joint_type == urdf_rs::JointType::Continuous;
            if !continuous && limit.lower.partial_cmp(&limit.upper) != Some(std::cmp::Ordering::Less) {
                return Err(err(
                    format!("{element} <limit>"),
                    format!("lower {} must be less than upper {} (rad)", limit.lower, limit.upper),
                ));
            }
            if limit.effort.is_nan() || limit.effort <= 0.0 {
                return Err(err(format!("{element} <limit>"), format!("effort {} must be > 0 N·m", limit.effort)));
            }
            let joint_pose = parent_pose * pose_to_isometry(&joint.origin);
            joints.push(joint);
            origins.push(joint_pose.translation.vector);
            axes.push((joint_pose.rotation * axis).normalize());
            let child = joint.child.link.as_str();
            let below = tree.movable_children(child);
            if joints.len() == 3 {
                if let Some((extra, _)) = below.first() {
                    return Err(err(
                        format!("joint '{}'", extra.name),
                        format!(
                            "the leg starting at joint '{}' has a fourth movable joint; expected exactly 3 (side swing, hip, knee)",
                            first.name
                        ),
                    ));
                }
                let (foot, foot_radius, foot_is_sphere, foot_link) = Self::find_foot(tree, child, &joint_pose, meshes).ok_or_else(|| {
                    err(
                        format!("joint '{}'", joint.name),
                        format!(
                            "no foot below this knee: expected a link fixed below link '{child}' (a foot frame) or a sphere collision"
                        ),
                    )
                })?;
                let joints: [&urdf_rs::Joint; 3] = [joints[0], joints[1], joints[2]];
                return Ok(LegChain {
                    joints,
                    origins: [origins[0], origins[1], origins[2]],
                    axes: [axes[0], axes[1], axes[2]],
                    foot,
                    foot_radius,
                    foot_is_sphere,
                    foot_link,
                    continuous: joints.map(|j| j.joint_type == urdf_rs::JointType::Continuous),
                    foot_in_shank: joint_pose.inverse_transform_point(&foot.into()).coords,
                });
            }
            match below.as_slice() {
                [(next, pose)] => {
                    parent_pose = joint_pose * pose;
                    joint = next;
                }
                [] => {
                    let names: Vec<String> = joints.iter().map(|j| format!("'{}'", j.name)).collect();
                    return Err(err(
                        format!("joint '{}'", first.name),
                        format!(
                            "the leg starting here has {} revolute joint{} ({}); expected exactly 3 (side swing, hip, knee)",
                            joints.len(),
                            if joints.len() == 1 { "" } else { "s" },
                            names.join(", ")
                        ),
                    ));
                }
                many => {
                    let names: Vec<String> = many.iter().map(|(j, _)| format!("'{}'", j.name)).collect();
                    return Err(err(
                        format!("link '{child}'"),
                        format!(
                            "branches into {} movable joints ({}); a leg must be a single chain",
                            many.len(),
                            names.join(", ")
                        ),
                    ));
                }
            }
        }
    }

    /// The farthest point below the knee: fixed child frames and sphere collision centres, in {B},
    /// with the contact radius: a sphere's own; for a foot frame, from its link's collision
    /// geometry ([`contact_radius`]; 0 when it has none the physics can size).
    fn find_foot(
        tree: &Tree<'_>,
        shank: &str,
        shank_pose: &Isometry3<f64>,
        meshes: MeshFinder<'_>,
    ) -> Option<(Vector3<f64>, f64, bool, String)> {
        let knee = shank_pose.translation.vector;
        let mut best: Option<(Vector3<f64>, f64, bool, String)> = None;
        let mut consider = |point: Vector3<f64>, radius: f64, sphere: bool, link: &str| {
            let farther = best.as_ref().is_none_or(|(b, ..)| (point - knee).norm() > (b - knee).norm() + FIT_TOLERANCE);
            let same_point_with_sphere =
                sphere && best.as_ref().is_some_and(|(b, _, s, _)| (point - b).norm() <= FIT_TOLERANCE && !s);
            if farther || same_point_with_sphere {
                best = Some((point, radius, sphere, link.to_string()));
            }
        };
        for (name, pose) in tree.fixed_group(shank) {
            let pose_in_body = shank_pose * pose;
            if name != shank {
                consider(
                    pose_in_body.translation.vector,
                    tree.links.get(name).map_or(0.0, |l| contact_radius(l, meshes)),
                    false,
                    name,
                );
            }
            if let Some(link) = tree.links.get(name) {
                for collision in &link.collision {
                    if let urdf_rs::Geometry::Sphere { radius } = collision.geometry {
                        consider(
                            (pose_in_body * pose_to_isometry(&collision.origin)).translation.vector,
                            radius,
                            true,
                            name,
                        );
                    }
                }
            }
        }
        best
    }

    /// Fit one traced chain to the paper's D-H chain and derive its leg model.
    fn fit_leg(tree: &Tree<'_>, chain: &LegChain<'_>, source: &Path) -> Result<LegModel, RobotError> {
        let err = |joint: &urdf_rs::Joint, problem: String| RobotError {
            file: source.to_path_buf(),
            element: format!("joint '{}'", joint.name),
            problem,
        };
        let [side, hip, knee] = chain.joints;
        let [a_side, a_hip, a_knee] = chain.axes;
        let [o_side, o_hip, o_knee] = chain.origins;
        let foot = chain.foot;
        if a_side.dot(&a_hip).abs() > FIT_TOLERANCE {
            return Err(err(
                hip,
                format!(
                    "hip axis {:?} is not perpendicular to the side-swing axis {:?} (paper's D-H: α1 = −90°)",
                    a_hip.as_slice(),
                    a_side.as_slice()
                ),
            ));
        }
        if a_knee.dot(&a_hip).abs() < 1.0 - FIT_TOLERANCE {
            return Err(err(
                knee,
                format!(
                    "knee axis {:?} is not parallel to the hip axis {:?} (paper's D-H: α2 = 0)",
                    a_knee.as_slice(),
                    a_hip.as_slice()
                ),
            ));
        }
        // {0} origin: the hip joint projected onto the side-swing axis.
        let origin = o_side + a_side * (o_hip - o_side).dot(&a_side);
        // y0: along the hip axis, towards the side of the foot's lateral offset (outward).
        let lateral = (foot - origin).dot(&a_hip);
        let y0 = if lateral.abs() > FIT_TOLERANCE {
            a_hip * lateral.signum()
        } else {
            a_hip * if a_hip.dot(&origin) < 0.0 { -1.0 } else { 1.0 }
        };
        // Every offset along the hip axis (of the hip, knee or foot) adds up into L1.
        let l1 = (foot - origin).dot(&y0);
        // z0: the side-swing axis, pointing forward (+x of the body) by convention.
        let z0 = a_side * if a_side.x < 0.0 { -1.0 } else { 1.0 };
        // x0 ⟂ both axes, down in the body: where the leg points when it stands, whatever its
        // zero pose (legs horizontal or folded at zero angles; the thigh's and shank's angles
        // below absorb it). Only an `across` without a vertical part leaves it to the foot's
        // side at zero angles. For the paper's chain x0 is the straight leg itself.
        let across = y0.cross(&z0).normalize();
        let towards_foot = if across.z.abs() > FIT_TOLERANCE {
            -across.z
        } else if (foot - origin).dot(&across).abs() > FIT_TOLERANCE {
            (foot - origin).dot(&across)
        } else {
            (foot - o_knee).dot(&across)
        };
        if towards_foot.abs() <= FIT_TOLERANCE {
            return Err(err(knee, "the leg swings in a horizontal plane and, at zero angles, its foot lies in the plane of the hip and side-swing axes, level with both: the leg's direction is undefined".into()));
        }
        let x0 = across * towards_foot.signum();
        let shank = foot - o_knee;
        let axes = Matrix3::from_columns(&[x0, y0, z0]);
        let handedness = axes.determinant().signum();

        // The general D-H table (see `LegLengths`): the hip axis a1 along x0 from the side-swing
        // axis, thigh and shank as lengths and zero-angle directions in the leg plane (x0, z0),
        // where the paper's angles turn the foot from x0 towards −z0.
        let in_plane = |v: Vector3<f64>| (v.dot(&x0), v.dot(&z0));
        let a1 = (o_hip - origin).dot(&x0);
        let (thigh_x, thigh_z) = in_plane(o_knee - o_hip);
        let l2 = thigh_x.hypot(thigh_z);
        if l2 <= FIT_TOLERANCE {
            return Err(err(knee, format!("the knee axis passes through the hip axis ({:?} m apart, across the leg only): the thigh length L2 would be zero", (o_knee - o_hip).as_slice())));
        }
        let (shank_x, shank_z) = in_plane(shank);
        let l3 = shank_x.hypot(shank_z);
        if l3 <= FIT_TOLERANCE {
            return Err(err(knee, "the foot lies on the knee axis; the shank length L3 would be zero".into()));
        }
        let thigh_angle = (-thigh_z).atan2(thigh_x);
        let shank_angle = (-shank_z).atan2(shank_x);
        let small = |a: f64| if a.abs() <= FIT_TOLERANCE { 0.0 } else { a };
        let lengths = LegLengths {
            l1,
            l2,
            l3,
            a1: small(a1),
            offset2: small(thigh_angle),
            offset3: small(wrap_angle(shank_angle - thigh_angle)),
            knee: KneeBend::Negative,
        };
        // The paper's angles turn right-handedly about z0 (side swing) and y0 (hip, knee) of a
        // right-handed frame; in a mirrored frame the same angles turn about −z0 and −y0... as
        // axial vectors do under reflection. Compare with each URDF axis for the sign.
        let paper_axes = [z0 * handedness, y0 * handedness, y0 * handedness];
        let mut joint_sign = [1.0; 3];
        for (k, sign) in joint_sign.iter_mut().enumerate() {
            let d = chain.axes[k].dot(&paper_axes[k]);
            if d.abs() < 1.0 - FIT_TOLERANCE {
                return Err(err(
                    chain.joints[k],
                    format!("axis does not fit the paper's chain (cosine {d:.6} with the expected axis)"),
                ));
            }
            *sign = d.signum();
        }
        let hip_in_body = origin;
        let id = match (hip_in_body.x > 0.0, hip_in_body.y > 0.0) {
            (true, true) => LegId::Lf,
            (true, false) => LegId::Rf,
            (false, true) => LegId::Lh,
            (false, false) => LegId::Rh,
        };
        if hip_in_body.x.abs() < FIT_TOLERANCE || hip_in_body.y.abs() < FIT_TOLERANCE {
            return Err(err(
                side,
                format!(
                "the leg's hip at {:?} m lies on a symmetry plane of the body; cannot tell front/hind or left/right",
                hip_in_body.as_slice()
            ),
            ));
        }
        let mut leg = LegModel {
            id,
            joint_names: chain.joints.map(|j| j.name.clone()),
            link_names: chain.joints.map(|j| j.child.link.clone()),
            lengths,
            frame: LegFrame { origin, axes },
            joint_sign,
            limits: JointLimits { lower: Vector3::zeros(), upper: Vector3::zeros() },
            continuous: chain.continuous,
            range_source: chain.continuous.map(|c| if c { RangeSource::RoleDefault } else { RangeSource::Urdf }),
            effort_limit: chain.joints.map(|j| j.limit.effort),
            velocity_limit: chain.joints.map(|j| j.limit.velocity),
            foot_radius: chain.foot_radius,
            foot_is_sphere: chain.foot_is_sphere,
            foot_link: chain.foot_link.clone(),
            link_masses: chain.joints.map(|j| tree.group_mass(j.child.link.as_str())),
            foot_in_shank: chain.foot_in_shank,
        };
        for (k, joint) in chain.joints.iter().enumerate() {
            if !chain.continuous[k] {
                leg.set_urdf_range(k, joint.limit.lower, joint.limit.upper, RangeSource::Urdf);
            }
        }
        leg.apply_role_defaults();
        Ok(leg)
    }

    fn mesh_warnings(urdf: &urdf_rs::Robot, source: &Path, meshes: &MeshFinder<'_>) -> Vec<String> {
        let mut missing = BTreeSet::new();
        for link in &urdf.links {
            for visual in &link.visual {
                if let urdf_rs::Geometry::Mesh { filename, .. } = &visual.geometry {
                    if meshes.find(filename).is_none() {
                        missing.insert(filename.clone());
                    }
                }
            }
        }
        if missing.is_empty() {
            return Vec::new();
        }
        let list: Vec<String> = missing.into_iter().collect();
        vec![format!(
            "{}: {} visual mesh file(s) not found ({}); kinematics and dynamics do not need them, a viewer will draw those links without meshes (`package://` files are looked for through --package-path DIR, `robot.package_path` and ROS_PACKAGE_PATH)",
            source.display(),
            list.len(),
            list.join(", ")
        )]
    }
}

/// The radius of a contact sphere for a foot link without a sphere collision: a box's half
/// smallest side, a cylinder's or capsule's radius, a mesh's half smallest extent (STL files);
/// 0 when it has no collision geometry of these kinds.
fn contact_radius(link: &urdf_rs::Link, meshes: MeshFinder<'_>) -> f64 {
    let radius = |g: &urdf_rs::Geometry| -> f64 {
        match g {
            urdf_rs::Geometry::Box { size } => size.iter().copied().fold(f64::INFINITY, f64::min) / 2.0,
            urdf_rs::Geometry::Cylinder { radius, .. }
            | urdf_rs::Geometry::Capsule { radius, .. }
            | urdf_rs::Geometry::Sphere { radius } => *radius,
            urdf_rs::Geometry::Mesh { filename, scale } => {
                let scale = scale.map_or(Vector3::repeat(1.0), |s| Vector3::new(s[0], s[1], s[2]));
                meshes
                    .find(filename)
                    .and_then(|p| super::mesh_bounds::stl_bounds(&p, scale))
                    .map_or(0.0, |(lo, hi)| (hi - lo).min() / 2.0)
            }
        }
    };
    link.collision.iter().map(|c| radius(&c.geometry)).fold(0.0, f64::max)
}
