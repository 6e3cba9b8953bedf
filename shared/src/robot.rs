//! The robot model, derived from a URDF loaded with urdf-rs.
//!
//! The loader does not know our link or joint names. It finds the **root link** (the body; its
//! frame is the body frame {B}: x forward, y left, z up), then every chain of movable joints
//! that starts at the root: a leg is a chain of exactly three revolute joints (side swing, hip,
//! knee, in that order from the body), fixed joints anywhere in between. The foot is the farthest
//! point below the knee: a link attached by fixed joints (a foot frame) or the centre of a sphere
//! collision. Legs are named by where their hips are: x > 0 front, y > 0 left.
//!
//! From the joint origins and axes at zero angles it derives, per leg, the paper's leg base frame
//! {0} (`docs/frames.md`), the lengths L1, L2, L3, and the sign between each URDF joint angle and
//! the paper's angle; a URDF whose legs do not fit the paper's chain gets a [`RobotError`] naming
//! the file, the joint and what was expected. Meshes are never loaded: kinematics and dynamics
//! need none, and a viewer that lacks a mesh file is warned once, in [`RobotModel::warnings`].

use crate::kinematics::{
    foot_jacobian_in_leg_frame, foot_position_in_leg_frame, inverse_kinematics_in_leg_frame, IkError, JointAngles,
    JointLimits, LegLengths,
};
use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::path::{Path, PathBuf};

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

    pub fn is_front(self) -> bool {
        matches!(self, LegId::Lf | LegId::Rf)
    }

    /// The trot partner (diagonal leg).
    pub fn diagonal(self) -> LegId {
        match self {
            LegId::Lf => LegId::Rh,
            LegId::Rf => LegId::Lh,
            LegId::Lh => LegId::Rf,
            LegId::Rh => LegId::Lf,
        }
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
    /// Joint limits in the paper's convention, rad.
    pub limits: JointLimits,
    /// Effort (torque) limit of each joint from the URDF, N·m.
    pub effort_limit: [f64; 3],
    /// Velocity limit of each joint from the URDF, rad/s.
    pub velocity_limit: [f64; 3],
    /// Radius of the foot's contact sphere, m (0 when the foot is a bare frame).
    pub foot_radius: f64,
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
}

/// Why a URDF could not become a [`RobotModel`]. Every message names the file.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotError {
    pub file: PathBuf,
    /// The URDF element concerned, e.g. `joint 'lf_knee'` (empty for file-level errors).
    pub element: String,
    pub problem: String,
}

impl fmt::Display for RobotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.element.is_empty() {
            write!(f, "{}: {}", self.file.display(), self.problem)
        } else {
            write!(f, "{}: {}: {}", self.file.display(), self.element, self.problem)
        }
    }
}

impl std::error::Error for RobotError {}

/// Geometric tolerance for "lies on", "is parallel", m or cosine.
const FIT_TOLERANCE: f64 = 1e-6;

fn pose_to_isometry(pose: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = *pose.xyz;
    let [roll, pitch, yaw] = *pose.rpy;
    // URDF rpy: fixed-axis roll about x, then pitch about y, then yaw about z.
    Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_euler_angles(roll, pitch, yaw))
}

/// Numeric attributes of URDF elements that must hold finite numbers.
const NUMERIC_ATTRIBUTES: &[&str] = &[
    "xyz", "rpy", "size", "radius", "length", "value", "lower", "upper", "effort", "velocity", "ixx", "ixy", "ixz",
    "iyy", "iyz", "izz", "damping", "friction", "scale",
];

/// Checks every numeric attribute before urdf-rs sees the text, so that an error can name the
/// line, the element and the bad value (urdf-rs would say only "expected 3 found 2"), and so that
/// NaN and infinities — which Rust's float parser accepts — are refused.
fn check_numeric_attributes(text: &str, file: &Path) -> Result<(), RobotError> {
    let mut owner = String::new();
    for (line_index, line) in text.lines().enumerate() {
        for tag in ["<link", "<joint"] {
            if let Some(pos) = line.find(tag) {
                let rest = &line[pos + tag.len()..];
                if rest.starts_with(char::is_whitespace) {
                    if let Some(name) = attribute_value(rest, "name") {
                        owner = format!("{} '{}'", &tag[1..], name);
                    }
                }
            }
        }
        for attribute in NUMERIC_ATTRIBUTES {
            let mut search = line;
            while let Some(value) = attribute_value(search, attribute) {
                let bad = value.split_whitespace().find(|w| !w.parse::<f64>().is_ok_and(f64::is_finite));
                let element_tag = element_before(line, attribute).unwrap_or("element");
                if value.trim().is_empty() || bad.is_some() {
                    return Err(RobotError {
                        file: file.to_path_buf(),
                        element: if owner.is_empty() { format!("<{element_tag}>") } else { format!("{owner} <{element_tag}>") },
                        problem: format!(
                            "line {}: attribute {attribute}=\"{value}\" must be finite numbers ('{}' is not)",
                            line_index + 1,
                            bad.unwrap_or("")
                        ),
                    });
                }
                // Continue after this occurrence.
                let key = format!("{attribute}=\"{value}\"");
                match search.find(&key) {
                    Some(p) => search = &search[p + key.len()..],
                    None => break,
                }
            }
        }
    }
    Ok(())
}

/// The value of `name="..."` in `text`, where `name` stands as a whole attribute name.
fn attribute_value<'a>(text: &'a str, name: &str) -> Option<&'a str> {
    let key = format!("{name}=\"");
    let mut offset = 0;
    while let Some(found) = text[offset..].find(&key) {
        let start = offset + found;
        let preceded_by_space = start == 0 || text[..start].ends_with(char::is_whitespace);
        let value_start = start + key.len();
        if preceded_by_space {
            let end = text[value_start..].find('"')? + value_start;
            return Some(&text[value_start..end]);
        }
        offset = value_start;
    }
    None
}

/// The tag name of the element in which `attribute` stands on `line`.
fn element_before<'a>(line: &'a str, attribute: &str) -> Option<&'a str> {
    let at = line.find(&format!("{attribute}=\""))?;
    let open = line[..at].rfind('<')?;
    line[open + 1..at].split_whitespace().next()
}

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
    /// The same foot point in the shank link's frame, m.
    foot_in_shank: Vector3<f64>,
}

impl RobotModel {
    /// Load and derive the model from a URDF file.
    pub fn from_urdf_file(path: &Path) -> Result<RobotModel, RobotError> {
        let text = std::fs::read_to_string(path).map_err(|e| RobotError {
            file: path.to_path_buf(),
            element: String::new(),
            problem: format!("cannot read the URDF: {e}"),
        })?;
        Self::from_urdf_str(&text, path)
    }

    /// Load from URDF text; `source` names it in messages and resolves relative mesh paths.
    pub fn from_urdf_str(text: &str, source: &Path) -> Result<RobotModel, RobotError> {
        let err = |element: String, problem: String| RobotError { file: source.to_path_buf(), element, problem };
        check_numeric_attributes(text, source)?;
        let urdf = urdf_rs::read_from_string(text).map_err(|e| err(String::new(), format!("not a valid URDF: {e}")))?;
        Self::from_parsed(urdf, source)
    }

    fn from_parsed(urdf: urdf_rs::Robot, source: &Path) -> Result<RobotModel, RobotError> {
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
                    return Err(err(format!("link '{start}'"), "is part of a cycle of joints; a URDF must be a tree".into()));
                }
                link = parent;
            }
        }
        let roots: Vec<&str> = links.keys().copied().filter(|l| !parent_of.contains_key(l)).collect();
        let root = match roots.as_slice() {
            [root] => *root,
            [] => return Err(err(String::new(), "has no links".into())),
            many => return Err(err(String::new(), format!("has {} root links ({}); expected one body", many.len(), many.join(", ")))),
        };
        let tree = Tree { joints_by_parent, links };

        // Every movable joint reached from the body through fixed joints starts a leg.
        let mut chains = Vec::new();
        for (first, parent_pose) in tree.movable_children(root) {
            chains.push(Self::trace_leg(&tree, first, parent_pose, source)?);
        }
        if chains.len() != 4 {
            let names: Vec<String> = chains.iter().map(|c| format!("'{}'", c.joints[0].name)).collect();
            return Err(err(
                format!("link '{root}'"),
                format!(
                    "found {} legs (chains of movable joints starting at {}); a quadruped needs 4, each of 3 revolute joints",
                    chains.len(),
                    if names.is_empty() { "none".to_string() } else { names.join(", ") }
                ),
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
        let warnings = Self::mesh_warnings(&urdf, source);
        Ok(RobotModel {
            name: urdf.name.clone(),
            source: source.to_path_buf(),
            root_link: root.to_string(),
            legs,
            body_mass,
            total_mass,
            warnings,
            urdf,
        })
    }

    /// Follow a leg from its first movable joint: exactly three revolute joints, one after another.
    fn trace_leg<'a>(
        tree: &Tree<'a>,
        first: &'a urdf_rs::Joint,
        first_parent_pose: Isometry3<f64>,
        source: &Path,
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
                urdf_rs::JointType::Revolute => {}
                ref other => {
                    return Err(err(
                        element,
                        format!(
                            "is {other:?}, but as the {} joint of the leg starting at joint '{}' it must be revolute",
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
            if limit.lower.partial_cmp(&limit.upper) != Some(std::cmp::Ordering::Less) {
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
                let (foot, foot_radius) = Self::find_foot(tree, child, &joint_pose).ok_or_else(|| {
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
                        format!("branches into {} movable joints ({}); a leg must be a single chain", many.len(), names.join(", ")),
                    ));
                }
            }
        }
    }

    /// The farthest point below the knee: fixed child frames and sphere collision centres, in {B}.
    fn find_foot(tree: &Tree<'_>, shank: &str, shank_pose: &Isometry3<f64>) -> Option<(Vector3<f64>, f64)> {
        let knee = shank_pose.translation.vector;
        let mut best: Option<(Vector3<f64>, f64)> = None;
        let mut consider = |point: Vector3<f64>, radius: f64| {
            let farther = best.is_none_or(|(b, _)| (point - knee).norm() > (b - knee).norm() + FIT_TOLERANCE);
            let same_point_with_sphere = best.is_some_and(|(b, r)| (point - b).norm() <= FIT_TOLERANCE && r == 0.0);
            if farther || same_point_with_sphere {
                best = Some((point, radius));
            }
        };
        for (name, pose) in tree.fixed_group(shank) {
            let pose_in_body = shank_pose * pose;
            if name != shank {
                consider(pose_in_body.translation.vector, 0.0);
            }
            if let Some(link) = tree.links.get(name) {
                for collision in &link.collision {
                    if let urdf_rs::Geometry::Sphere { radius } = collision.geometry {
                        consider((pose_in_body * pose_to_isometry(&collision.origin)).translation.vector, radius);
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
            return Err(err(hip, format!(
                "hip axis {:?} is not perpendicular to the side-swing axis {:?} (paper's D-H: α1 = −90°)",
                a_hip.as_slice(), a_side.as_slice()
            )));
        }
        if a_knee.dot(&a_hip).abs() < 1.0 - FIT_TOLERANCE {
            return Err(err(knee, format!(
                "knee axis {:?} is not parallel to the hip axis {:?} (paper's D-H: α2 = 0)",
                a_knee.as_slice(), a_hip.as_slice()
            )));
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
        let l1 = (foot - origin).dot(&y0);
        // x0: along the straight leg at zero angles, from knee to foot.
        let shank = foot - o_knee;
        let x0_raw = shank - y0 * shank.dot(&y0);
        if x0_raw.norm() < FIT_TOLERANCE {
            return Err(err(knee, "the foot lies on the knee axis; the shank length L3 would be zero".into()));
        }
        let x0 = x0_raw.normalize();
        if x0.dot(&a_side).abs() > FIT_TOLERANCE {
            return Err(err(side, format!(
                "at zero angles the leg (knee to foot {:?}) is not perpendicular to the side-swing axis {:?}; \
                 the paper's chain has the straight leg along x0 ⟂ z0",
                x0.as_slice(), a_side.as_slice()
            )));
        }
        // z0: the side-swing axis, pointing forward (+x of the body) by convention.
        let z0 = a_side * if a_side.x < 0.0 { -1.0 } else { 1.0 };
        let axes = Matrix3::from_columns(&[x0, y0, z0]);
        let handedness = axes.determinant().signum();

        let hip_offset = o_hip - origin;
        if hip_offset.dot(&x0).abs() > FIT_TOLERANCE {
            return Err(err(hip, format!(
                "hip joint is {:.6} m along the leg from the side-swing axis; the paper's chain has a1 = 0",
                hip_offset.dot(&x0)
            )));
        }
        let thigh = o_knee - o_hip;
        let l2 = thigh.dot(&x0);
        if thigh.dot(&z0).abs() > FIT_TOLERANCE || l2 <= FIT_TOLERANCE {
            return Err(err(knee, format!(
                "at zero angles the knee must lie straight along the leg from the hip (expected an offset along x0 {:?}); \
                 found {:?} m",
                x0.as_slice(), thigh.as_slice()
            )));
        }
        let l3 = shank.dot(&x0);
        if shank.dot(&z0).abs() > FIT_TOLERANCE || l3 <= FIT_TOLERANCE {
            return Err(err(knee, format!(
                "at zero angles the foot must lie straight along the leg from the knee; found {:?} m",
                shank.as_slice()
            )));
        }
        // The paper's angles turn right-handedly about z0 (side swing) and y0 (hip, knee) of a
        // right-handed frame; in a mirrored frame the same angles turn about −z0 and −y0... as
        // axial vectors do under reflection. Compare with each URDF axis for the sign.
        let paper_axes = [z0 * handedness, y0 * handedness, y0 * handedness];
        let mut joint_sign = [1.0; 3];
        for (k, sign) in joint_sign.iter_mut().enumerate() {
            let d = chain.axes[k].dot(&paper_axes[k]);
            if d.abs() < 1.0 - FIT_TOLERANCE {
                return Err(err(chain.joints[k], format!("axis does not fit the paper's chain (cosine {d:.6} with the expected axis)")));
            }
            *sign = d.signum();
        }
        let mut limits = JointLimits { lower: Vector3::zeros(), upper: Vector3::zeros() };
        for (k, (joint, sign)) in chain.joints.iter().zip(joint_sign).enumerate() {
            let (lo, hi) = (joint.limit.lower, joint.limit.upper);
            let (lo, hi) = if sign > 0.0 { (lo, hi) } else { (-hi, -lo) };
            limits.lower[k] = lo;
            limits.upper[k] = hi;
        }
        let hip_in_body = origin;
        let id = match (hip_in_body.x > 0.0, hip_in_body.y > 0.0) {
            (true, true) => LegId::Lf,
            (true, false) => LegId::Rf,
            (false, true) => LegId::Lh,
            (false, false) => LegId::Rh,
        };
        if hip_in_body.x.abs() < FIT_TOLERANCE || hip_in_body.y.abs() < FIT_TOLERANCE {
            return Err(err(side, format!(
                "the leg's hip at {:?} m lies on a symmetry plane of the body; cannot tell front/hind or left/right",
                hip_in_body.as_slice()
            )));
        }
        Ok(LegModel {
            id,
            joint_names: chain.joints.map(|j| j.name.clone()),
            link_names: chain.joints.map(|j| j.child.link.clone()),
            lengths: LegLengths { l1, l2, l3 },
            frame: LegFrame { origin, axes },
            joint_sign,
            limits,
            effort_limit: chain.joints.map(|j| j.limit.effort),
            velocity_limit: chain.joints.map(|j| j.limit.velocity),
            foot_radius: chain.foot_radius,
            link_masses: chain.joints.map(|j| tree.group_mass(j.child.link.as_str())),
            foot_in_shank: chain.foot_in_shank,
        })
    }

    fn mesh_warnings(urdf: &urdf_rs::Robot, source: &Path) -> Vec<String> {
        let base = source.parent().unwrap_or(Path::new("."));
        let mut missing = BTreeSet::new();
        for link in &urdf.links {
            for visual in &link.visual {
                if let urdf_rs::Geometry::Mesh { filename, .. } = &visual.geometry {
                    if resolve_mesh_path(filename, base).is_none_or(|p| !p.exists()) {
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
            "{}: {} visual mesh file(s) not found ({}); kinematics and dynamics do not need them, a viewer will draw those links without meshes",
            source.display(),
            list.len(),
            list.join(", ")
        )]
    }

    pub fn leg(&self, id: LegId) -> &LegModel {
        &self.legs[id as usize]
    }

    /// Smallest effort limit over all joints, N·m.
    pub fn min_effort_limit(&self) -> f64 {
        self.legs.iter().flat_map(|l| l.effort_limit).fold(f64::INFINITY, f64::min)
    }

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

#[cfg(test)]
mod tests {
    use super::*;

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
        let body = Isometry3::from_parts(Translation3::new(0.1, -0.2, 0.3), UnitQuaternion::from_euler_angles(0.1, -0.05, 0.7));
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

    #[test]
    fn attribute_scanner_finds_values() {
        assert_eq!(attribute_value(r#"<origin xyz="1 2 3" rpy="0 0 0"/>"#, "xyz"), Some("1 2 3"));
        assert_eq!(attribute_value(r#"<origin rpy="0 0 0"/>"#, "xyz"), None);
        assert_eq!(element_before(r#"  <origin xyz="1 2 3"/>"#, "xyz"), Some("origin"));
    }
}
