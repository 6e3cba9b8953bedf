//! The robot and its world as a MuJoCo model (MJCF text), made from the same [`RobotModel`] the
//! rapier world is built from: the same link groups (a link and every link fixed below it are
//! one body), the same masses, inertias and joint axes, the same colliders (meshes left out, as
//! in rapier), the same foot spheres, the same terrain. Plain text generation, no MuJoCo call:
//! the `mujoco` feature's engine ([`crate::mujoco_world`]) compiles it.
//!
//! Frames: {W} z up; each MuJoCo body is posed in its parent's frame as the URDF chain at zero
//! angles puts it, each hinge at the child body's origin about the URDF axis in the child's
//! frame, so that a hinge's coordinate is the URDF joint angle. Units SI.
//!
//! The contact and solver settings, and why, are in docs/engines.md.

use crate::ground::tread_boxes;
use crate::sim::{BuildError, WorldSettings};
use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use quadvtc_shared::robot::RobotModel;
use quadvtc_shared::world::terrain::{HeightGrid, TerrainShape};
use std::collections::BTreeMap;
use std::fmt::Write;

/// Names the engine looks its parts up by.
pub const ROOT_JOINT: &str = "root";
/// The geom of foot `i` (leg order) is `foot_geom_name(i)`.
pub fn foot_geom_name(leg: usize) -> String {
    format!("foot_{leg}")
}

/// Mass, centre of mass and inertia about it, in one body's frame (kg, m, kg·m²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyMass {
    pub mass: f64,
    pub centre: Vector3<f64>,
    pub inertia: Matrix3<f64>,
}

impl BodyMass {
    const ZERO: BodyMass = BodyMass {
        mass: 0.0,
        centre: Vector3::new(0.0, 0.0, 0.0),
        inertia: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// This and a point mass `m` at `at` with inertia `inertia` about it (the body's frame).
    fn add(&mut self, m: f64, at: Vector3<f64>, inertia: Matrix3<f64>) {
        let total = self.mass + m;
        if total <= 0.0 {
            return;
        }
        let centre = (self.centre * self.mass + at * m) / total;
        let shift = |mass: f64, d: Vector3<f64>| (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * mass;
        self.inertia = self.inertia + shift(self.mass, self.centre - centre) + inertia + shift(m, at - centre);
        self.mass = total;
        self.centre = centre;
    }
}

fn isometry_of(origin: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = *origin.xyz;
    let [roll, pitch, yaw] = *origin.rpy;
    Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_euler_angles(roll, pitch, yaw))
}

fn v3(v: &Vector3<f64>) -> String {
    format!("{:e} {:e} {:e}", v.x, v.y, v.z)
}

fn quat(q: &UnitQuaternion<f64>) -> String {
    format!("{:e} {:e} {:e} {:e}", q.w, q.i, q.j, q.k)
}

fn pose_attributes(pose: &Isometry3<f64>) -> String {
    format!("pos=\"{}\" quat=\"{}\"", v3(&pose.translation.vector), quat(&pose.rotation))
}

/// One MuJoCo body: a URDF link group.
struct Group<'a> {
    /// Pose in the parent body's frame at zero joint angles.
    pose: Isometry3<f64>,
    /// The hinge into it (none for the root).
    joint: Option<&'a urdf_rs::Joint>,
    mass: BodyMass,
    /// Colliders: pose in this body's frame, the URDF geometry, the foot's index if it is one.
    geoms: Vec<(Isometry3<f64>, urdf_rs::Geometry, Option<usize>)>,
    children: Vec<String>,
}

/// The MJCF of `robot` in `world`. Friction patches cannot be given (MuJoCo's friction is a
/// geom's, not a place's): that is an error naming them.
pub fn model_xml(robot: &RobotModel, world: &WorldSettings) -> Result<String, BuildError> {
    let terrain = &world.world.terrain;
    if !terrain.patches.is_empty() {
        return Err(BuildError(format!(
            "world.terrain.patches: {} friction patch(es), which the mujoco engine cannot model (its friction belongs to a geom, not to a place); run them with physics.engine = \"rapier\"",
            terrain.patches.len()
        )));
    }
    let urdf = &robot.urdf;
    // The groups rapier's world is built from (`crate::link_groups`), and a link's pose in its group.
    let link_groups = crate::link_groups::LinkGroups::new(urdf);
    let group_of = |link: &str| -> (String, Isometry3<f64>) {
        let (group, origins) = link_groups.group_of(link);
        let pose = origins.iter().fold(Isometry3::identity(), |pose, origin| isometry_of(origin) * pose);
        (group.to_string(), pose)
    };
    let mut groups: BTreeMap<String, Group> = BTreeMap::new();
    let new_group = |pose, joint| Group { pose, joint, mass: BodyMass::ZERO, geoms: Vec::new(), children: Vec::new() };
    groups.insert(robot.root_link.clone(), new_group(Isometry3::identity(), None));
    for joint in urdf.joints.iter().filter(|j| j.joint_type != urdf_rs::JointType::Fixed) {
        let (parent, offset) = group_of(&joint.parent.link);
        groups.insert(joint.child.link.clone(), new_group(offset * isometry_of(&joint.origin), Some(joint)));
        groups
            .entry(parent)
            .or_insert_with(|| new_group(Isometry3::identity(), None))
            .children
            .push(joint.child.link.clone());
    }
    for link in &urdf.links {
        let (group, pose) = group_of(&link.name);
        let Some(entry) = groups.get_mut(&group) else { continue };
        let inertial = &link.inertial;
        let frame = pose * isometry_of(&inertial.origin);
        let i = &inertial.inertia;
        let local = Matrix3::new(i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz) * world.mass_scale;
        let r = frame.rotation.to_rotation_matrix();
        entry.mass.add(inertial.mass.value * world.mass_scale, frame.translation.vector, r * local * r.transpose());
        if !crate::link_groups::keeps_own_geometry(robot, &link.name) {
            continue;
        }
        for collision in &link.collision {
            if matches!(collision.geometry, urdf_rs::Geometry::Mesh { .. }) {
                continue; // the dynamics do not need meshes, as in rapier
            }
            entry.geoms.push((pose * isometry_of(&collision.origin), collision.geometry.clone(), None));
        }
    }
    let payload = world.world.payload;
    if payload.mass > 0.0 {
        let [x, y, z] = payload.offset;
        if let Some(root) = groups.get_mut(&robot.root_link) {
            root.mass.add(payload.mass, Vector3::new(x, y, z), Matrix3::zeros());
        }
    }
    // The feet: the shank body's last sphere (rapier's choice), or a sphere at the foot point.
    for leg in &robot.legs {
        let shank = groups.get_mut(&leg.link_names[2]);
        let Some(shank) = shank else {
            return Err(BuildError(format!("leg {}: the shank '{}' is not a body", leg.id, leg.link_names[2])));
        };
        if let Some(g) = shank.geoms.iter_mut().rev().find(|g| matches!(g.1, urdf_rs::Geometry::Sphere { .. })) {
            g.2 = Some(leg.id as usize);
            continue;
        }
        let radius = crate::link_groups::foot_sphere_radius(robot, leg).map_err(BuildError)?;
        let (_, offset) = group_of(&leg.link_names[2]);
        let at = offset * Translation3::from(leg.foot_in_shank);
        let shank = groups.get_mut(&leg.link_names[2]).expect("looked up above");
        shank.geoms.push((at, urdf_rs::Geometry::Sphere { radius }, Some(leg.id as usize)));
    }

    let mut xml = String::new();
    let w = &mut xml;
    let _ = writeln!(w, "<mujoco model=\"{}\">", escape(&robot.name));
    // inertiafromgeom false: the URDF's inertials are the masses, as in rapier. balanceinertia:
    // some URDFs' inertias break the triangle inequality, which MuJoCo's compiler refuses.
    // boundmass/boundinertia: a massless link group (rapier takes it) gets a negligible one.
    let _ = writeln!(
        w,
        "  <compiler angle=\"radian\" inertiafromgeom=\"false\" balanceinertia=\"true\" boundmass=\"1e-9\" boundinertia=\"1e-12\" autolimits=\"true\"/>"
    );
    // jacobian sparse: the Newton solver's cone Hessian then follows the legs' tree instead of a
    // dense 18×18 matrix, which takes a third off the step with torsional friction (docs/engines.md).
    // The flags switch off stages with nothing to do here (the model has no springs, damping,
    // actuators, sensors, friction loss, joint limits or equalities; the robot is one island, and
    // only its few geoms meet the ground): 8 % fewer instructions a step, the same bits.
    let _ = writeln!(
        w,
        "  <option timestep=\"{:e}\" gravity=\"0 0 -9.81\" integrator=\"implicitfast\" cone=\"elliptic\" impratio=\"{IMPRATIO}\" jacobian=\"sparse\"><flag {DISABLED_STAGES}/></option>",
        world.dt
    );
    // Robot geoms touch the ground only: contype 1 against the ground's conaffinity 1; their own
    // conaffinity 0 keeps links from touching each other (rapier's collision groups).
    let _ = writeln!(
        w,
        "  <default><geom contype=\"1\" conaffinity=\"0\" condim=\"3\" friction=\"{:e} 0 0\"/><joint damping=\"0\" armature=\"{:e}\" limited=\"false\"/></default>",
        world.friction, world.armature
    );
    if let TerrainShape::Grid(grid) = &terrain.shape {
        let _ = writeln!(w, "  <asset>{}</asset>", hfield_asset(grid));
    }
    let _ = writeln!(w, "  <worldbody>");
    write_terrain(w, terrain, world.torsional_friction_per_mu);
    write_body(w, &groups, &robot.root_link, 2);
    let _ = writeln!(w, "  </worldbody>");
    let _ = writeln!(w, "</mujoco>");
    Ok(xml)
}

/// impratio: the ratio of frictional to normal impedance of elliptic cones; MuJoCo Menagerie's
/// quadrupeds (Go1, Go2, A1, ANYmal) use 100, against the soft slip of the default 1.
pub const IMPRATIO: f64 = 100.0;

/// MuJoCo's `<flag>` attributes for the stages this model leaves empty (see
/// `mujoco_world_tests`' check that it has none of them) and for the island and midphase
/// searches, which find one island and a few geom pairs.
pub const DISABLED_STAGES: &str = "spring=\"disable\" damper=\"disable\" actuation=\"disable\" clampctrl=\"disable\" sensor=\"disable\" frictionloss=\"disable\" limit=\"disable\" equality=\"disable\" island=\"disable\" midphase=\"disable\"";

fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('"', "&quot;")
}

/// The ground's geoms: its friction wins over the feet's (priority), as the terrain's friction
/// does in rapier; conaffinity 1 only, so that ground pieces do not touch each other. With a
/// torsional friction (`torsional_per_mu`, m per unit of μ; 0: none, rapier's contact), condim 4:
/// sliding and torsional friction, the torsional in proportion to μ as a contact patch's is
/// (docs/engines.md, "Torsional friction"); no rolling friction either way.
pub(crate) fn write_terrain(w: &mut String, terrain: &quadvtc_shared::world::terrain::Terrain, torsional_per_mu: f64) {
    let ground = if torsional_per_mu > 0.0 {
        format!(
            "contype=\"0\" conaffinity=\"1\" priority=\"1\" condim=\"4\" friction=\"{:e} {:e} 0\"",
            terrain.friction,
            torsional_per_mu * terrain.friction
        )
    } else {
        format!("contype=\"0\" conaffinity=\"1\" priority=\"1\" condim=\"3\" friction=\"{:e} 0 0\"", terrain.friction)
    };
    let plane = |w: &mut String, normal: Vector3<f64>| {
        let q = UnitQuaternion::rotation_between(&Vector3::z(), &normal).unwrap_or_else(UnitQuaternion::identity);
        let _ = writeln!(w, "    <geom name=\"ground\" type=\"plane\" size=\"0 0 1\" quat=\"{}\" {ground}/>", quat(&q));
    };
    match &terrain.shape {
        TerrainShape::Flat => plane(w, Vector3::z()),
        TerrainShape::Slope { angle, heading } => {
            plane(w, Vector3::new(-angle.sin() * heading.cos(), -angle.sin() * heading.sin(), angle.cos()).normalize())
        }
        TerrainShape::Steps { height, depth, distance, count } => {
            plane(w, Vector3::z());
            for (k, (centre, half)) in tread_boxes(*height, *depth, *distance, *count).iter().enumerate() {
                let _ = writeln!(
                    w,
                    "    <geom name=\"tread_{k}\" type=\"box\" pos=\"{}\" size=\"{}\" {ground}/>",
                    v3(centre),
                    v3(half)
                );
            }
        }
        TerrainShape::Grid(grid) => {
            plane(w, Vector3::z());
            let (low, _) = height_range(grid);
            let size_x = (grid.columns - 1) as f64 * grid.cell;
            let size_y = (grid.rows - 1) as f64 * grid.cell;
            let centre = Vector3::new(grid.x0 + size_x / 2.0, grid.y0 + size_y / 2.0, low);
            let _ = writeln!(
                w,
                "    <geom name=\"grid\" type=\"hfield\" hfield=\"grid\" pos=\"{}\" {ground}/>",
                v3(&centre)
            );
        }
    }
}

fn height_range(grid: &HeightGrid) -> (f64, f64) {
    let low = grid.heights.iter().copied().fold(f64::INFINITY, f64::min);
    let high = grid.heights.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (low, high)
}

/// The grid as an hfield. The XML's first elevation row is the field's +y edge (the ball test
/// pins it), the grid's first row its −y edge: the rows go in reversed. The elevations are given
/// already scaled to [0, 1] of the range, the geom placed at the lowest.
pub(crate) fn hfield_asset(grid: &HeightGrid) -> String {
    let (low, high) = height_range(grid);
    let range = (high - low).max(1e-9);
    let size_x = (grid.columns - 1) as f64 * grid.cell;
    let size_y = (grid.rows - 1) as f64 * grid.cell;
    let mut elevation = String::with_capacity(grid.heights.len() * 12);
    for i in (0..grid.rows).rev() {
        for h in &grid.heights[i * grid.columns..(i + 1) * grid.columns] {
            let _ = write!(elevation, "{:e} ", (h - low) / range);
        }
    }
    format!(
        "<hfield name=\"grid\" nrow=\"{}\" ncol=\"{}\" size=\"{:e} {:e} {:e} {:e}\" elevation=\"{}\"/>",
        grid.rows,
        grid.columns,
        size_x / 2.0,
        size_y / 2.0,
        range,
        // The field's base below its lowest point: thick enough that a foot never passes under.
        0.1,
        elevation.trim_end()
    )
}

fn write_body(w: &mut String, groups: &BTreeMap<String, Group>, name: &str, depth: usize) {
    let Some(group) = groups.get(name) else { return };
    let pad = "  ".repeat(depth);
    let _ = writeln!(w, "{pad}<body name=\"{}\" {}>", escape(name), pose_attributes(&group.pose));
    match group.joint {
        None => {
            let _ = writeln!(w, "{pad}  <freejoint name=\"{ROOT_JOINT}\"/>");
        }
        Some(joint) => {
            let axis = Vector3::new(joint.axis.xyz[0], joint.axis.xyz[1], joint.axis.xyz[2]).normalize();
            let _ =
                writeln!(w, "{pad}  <joint name=\"{}\" type=\"hinge\" axis=\"{}\"/>", escape(&joint.name), v3(&axis));
        }
    }
    let m = &group.mass;
    if m.mass > 0.0 {
        let i = &m.inertia;
        let _ = writeln!(
            w,
            "{pad}  <inertial pos=\"{}\" mass=\"{:e}\" fullinertia=\"{:e} {:e} {:e} {:e} {:e} {:e}\"/>",
            v3(&m.centre),
            m.mass,
            i[(0, 0)],
            i[(1, 1)],
            i[(2, 2)],
            i[(0, 1)],
            i[(0, 2)],
            i[(1, 2)]
        );
    }
    for (k, (pose, geometry, foot)) in group.geoms.iter().enumerate() {
        let name = match foot {
            Some(leg) => foot_geom_name(*leg),
            None => format!("{}_{k}", escape(name)),
        };
        let shape = match geometry {
            urdf_rs::Geometry::Box { size } => {
                format!("type=\"box\" size=\"{:e} {:e} {:e}\"", size[0] / 2.0, size[1] / 2.0, size[2] / 2.0)
            }
            // MuJoCo's cylinder and capsule run along z, as the URDF's do.
            urdf_rs::Geometry::Cylinder { radius, length } => {
                format!("type=\"cylinder\" size=\"{radius:e} {:e}\"", length / 2.0)
            }
            urdf_rs::Geometry::Capsule { radius, length } => {
                format!("type=\"capsule\" size=\"{radius:e} {:e}\"", length / 2.0)
            }
            urdf_rs::Geometry::Sphere { radius } => format!("type=\"sphere\" size=\"{radius:e}\""),
            urdf_rs::Geometry::Mesh { .. } => continue,
        };
        let _ = writeln!(w, "{pad}  <geom name=\"{name}\" {shape} {} mass=\"0\"/>", pose_attributes(pose));
    }
    for child in &group.children {
        write_body(w, groups, child, depth + 1);
    }
    let _ = writeln!(w, "{pad}</body>");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn masses_combine_about_their_common_centre() {
        let mut m = BodyMass::ZERO;
        m.add(1.0, Vector3::new(1.0, 0.0, 0.0), Matrix3::zeros());
        m.add(1.0, Vector3::new(-1.0, 0.0, 0.0), Matrix3::identity() * 0.5);
        assert_eq!(m.mass, 2.0);
        assert_eq!(m.centre, Vector3::zeros());
        // Two unit masses 1 m either side along x: 2 kg·m² about y and z, plus the second's own 0.5.
        let expected = Matrix3::from_diagonal(&Vector3::new(0.5, 2.5, 2.5));
        assert!((m.inertia - expected).norm() < 1e-12, "{}", m.inertia);
    }

    #[test]
    fn the_shipped_robot_is_one_free_body_with_twelve_hinges_and_four_feet() {
        let urdf = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/quadvtc.urdf");
        let robot = RobotModel::from_urdf_file(&urdf).unwrap();
        let xml = model_xml(&robot, &WorldSettings::default()).unwrap();
        assert_eq!(xml.matches("<freejoint").count(), 1);
        assert_eq!(xml.matches("type=\"hinge\"").count(), 12);
        for leg in 0..4 {
            assert_eq!(xml.matches(&format!("name=\"{}\"", foot_geom_name(leg))).count(), 1, "{xml}");
        }
        assert_eq!(xml.matches("<body ").count(), xml.matches("</body>").count());
    }

    /// The ground's contact: by default condim 4, MuJoCo's torsional friction of 0.005 m times
    /// the ground's μ; that friction in proportion to μ; at 0, sliding friction only (rapier's).
    #[test]
    fn the_ground_has_torsional_friction_in_proportion_to_its_friction_unless_set_to_none() {
        let urdf = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/quadvtc.urdf");
        let robot = RobotModel::from_urdf_file(&urdf).unwrap();
        // The ground line's condim and its friction triple.
        let ground = |world: &WorldSettings| {
            let xml = model_xml(&robot, world).unwrap();
            let line = xml.lines().find(|l| l.contains("name=\"ground\"")).unwrap().to_string();
            let attribute = |name: &str| {
                let start =
                    line.find(&format!(" {name}=\"")).unwrap_or_else(|| panic!("{name} in {line}")) + name.len() + 3;
                line[start..start + line[start..].find('"').unwrap()].to_string()
            };
            let friction: Vec<f64> = attribute("friction").split(' ').map(|v| v.parse().unwrap()).collect();
            (attribute("condim"), friction, line)
        };
        let near = |a: &[f64], b: &[f64]| a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12);
        let (condim, friction, line) = ground(&WorldSettings::default());
        assert!(condim == "4" && near(&friction, &[0.9, 0.9 * 0.005, 0.0]), "{line}");
        let slippery = WorldSettings {
            world: std::sync::Arc::new(quadvtc_shared::world::WorldConfig::paper(0.5)),
            ..WorldSettings::default()
        };
        let (condim, friction, line) = ground(&slippery);
        assert!(condim == "4" && near(&friction, &[0.5, 0.5 * 0.005, 0.0]), "{line}");
        let point = WorldSettings { torsional_friction_per_mu: 0.0, ..WorldSettings::default() };
        let (condim, friction, line) = ground(&point);
        assert!(condim == "3" && near(&friction, &[0.9, 0.0, 0.0]), "{line}");
    }

    #[test]
    fn friction_patches_are_refused_by_name() {
        let urdf = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/quadvtc.urdf");
        let robot = RobotModel::from_urdf_file(&urdf).unwrap();
        let mut world = WorldSettings::default();
        let mut config = (*world.world).clone();
        config.terrain.patches.push(quadvtc_shared::world::terrain::FrictionPatch {
            x: [0.5, 1.0],
            y: [-1.0, 1.0],
            friction: 0.1,
        });
        world.world = std::sync::Arc::new(config);
        let err = model_xml(&robot, &world).unwrap_err();
        assert!(err.0.starts_with("world.terrain.patches: 1 friction patch(es)"), "{}", err.0);
    }
}
