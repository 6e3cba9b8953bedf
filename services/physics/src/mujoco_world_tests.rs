use super::*;
use nalgebra::{Isometry3, Translation3};
use std::collections::BTreeMap;

fn shipped() -> RobotModel {
    let urdf = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/quadvtc.urdf");
    RobotModel::from_urdf_file(&urdf).unwrap()
}

fn isometry_of(origin: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = *origin.xyz;
    let [roll, pitch, yaw] = *origin.rpy;
    Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_euler_angles(roll, pitch, yaw))
}

/// Independently of either engine, from the URDF chain alone: each link's pose in {W} at the
/// base pose and joint angles.
fn link_poses(robot: &RobotModel, base: Isometry3<f64>, q: &[f64; JOINT_COUNT]) -> BTreeMap<String, Isometry3<f64>> {
    let mut angle: BTreeMap<&str, f64> = BTreeMap::new();
    for id in LegId::ALL {
        for k in 0..3 {
            angle.insert(robot.leg(id).joint_names[k].as_str(), q[id as usize * 3 + k]);
        }
    }
    let mut poses = BTreeMap::from([(robot.root_link.clone(), base)]);
    while poses.len() < robot.urdf.links.len() {
        for j in &robot.urdf.joints {
            let Some(parent) = poses.get(&j.parent.link).copied() else { continue };
            if poses.contains_key(&j.child.link) {
                continue;
            }
            let axis = nalgebra::Unit::new_normalize(Vector3::new(j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2]));
            let a = angle.get(j.name.as_str()).copied().unwrap_or(0.0);
            let motion = Isometry3::from_parts(Translation3::identity(), UnitQuaternion::from_axis_angle(&axis, a));
            poses.insert(j.child.link.clone(), parent * isometry_of(&j.origin) * motion);
        }
    }
    poses
}

#[test]
fn mass_centre_of_mass_and_gravity_torques_are_the_urdfs() {
    let robot = shipped();
    let q0 = crate::nominal_joint_angles(&robot, 0.2).unwrap();
    let world = MujocoWorld::new(&robot, WorldSettings::default(), 0.2, &q0).unwrap();
    let rapier = crate::sim::Simulation::new(&robot, WorldSettings::default(), 0.2, &q0).unwrap();
    assert!((world.mass() - robot.total_mass).abs() < 1e-6, "{} against {}", world.mass(), robot.total_mass);
    assert!((world.mass() - rapier.mass()).abs() < 1e-6);

    let truth = world.truth();
    let base = Isometry3::from_parts(Translation3::from(truth.body_position), truth.body_attitude);
    let poses = link_poses(&robot, base, &q0);
    let centre_of = |link: &urdf_rs::Link| {
        poses[&link.name] * nalgebra::Point3::from(isometry_of(&link.inertial.origin).translation.vector)
    };
    let mut moment = Vector3::zeros();
    for link in &robot.urdf.links {
        moment += centre_of(link).coords * link.inertial.mass.value;
    }
    let centre = moment / robot.total_mass;
    let root = world.data.model().name_to_id(MjtObjBase::mjOBJ_BODY, &robot.root_link).unwrap();
    let mujoco_centre = Vector3::from(world.data.subtree_com()[root]);
    assert!((mujoco_centre - centre).norm() < 1e-6, "{mujoco_centre} against {centre}");

    // Each joint's gravity torque: the moment about its axis of the weight of every link below it.
    let g = Vector3::new(0.0, 0.0, -9.81);
    let below = |joint: &str| {
        let mut links = vec![robot.urdf.joints.iter().find(|j| j.name == joint).unwrap().child.link.clone()];
        let mut k = 0;
        while k < links.len() {
            let parent = links[k].clone();
            for j in robot.urdf.joints.iter().filter(|j| j.parent.link == parent) {
                links.push(j.child.link.clone());
            }
            k += 1;
        }
        links
    };
    let bias = world.data.qfrc_bias();
    for (i, &dof) in world.joint_dof.iter().enumerate() {
        let name = &robot.leg(LegId::ALL[i / 3]).joint_names[i % 3];
        let joint = robot.urdf.joints.iter().find(|j| &j.name == name).unwrap();
        let frame = poses[&joint.child.link];
        let axis = frame.rotation * Vector3::new(joint.axis.xyz[0], joint.axis.xyz[1], joint.axis.xyz[2]).normalize();
        let pivot = frame.translation.vector;
        let mut torque = 0.0;
        for link_name in below(name) {
            let link = robot.urdf.links.iter().find(|l| l.name == link_name).unwrap();
            torque += axis.dot(&(centre_of(link).coords - pivot).cross(&(g * link.inertial.mass.value)));
        }
        // MuJoCo's bias force at rest is what holds the weight: minus gravity's generalized force.
        assert!((-bias[dof] - torque).abs() < 1e-6, "joint '{name}': mujoco {} against {torque} N·m", -bias[dof]);
    }
}

#[test]
fn standing_under_joint_pd_the_feet_carry_the_weight_and_the_body_holds_its_height() {
    let robot = shipped();
    let q0 = crate::nominal_joint_angles(&robot, 0.2).unwrap();
    let mut world = MujocoWorld::new(&robot, WorldSettings::default(), 0.2, &q0).unwrap();
    let z0 = world.truth().body_position.z;
    for _ in 0..1000 {
        let t = world.truth();
        let tau: [f64; JOINT_COUNT] =
            std::array::from_fn(|k| 20.0 * (q0[k] - t.joint_angles[k]) - 0.5 * t.joint_rates[k]);
        world.step(&tau);
    }
    let t = world.truth();
    let weight = world.mass() * 9.81;
    let carried: f64 = t.foot_normal_forces.iter().sum();
    assert!((carried - weight).abs() < 0.02 * weight, "feet carry {carried} N of {weight} N");
    assert!((t.body_position.z - z0).abs() < 0.01, "body at {} m from {z0} m", t.body_position.z);
    assert!(t.body_linear_velocity.norm() < 1e-3, "{}", t.body_linear_velocity);
    for foot in t.foot_positions {
        assert!((foot.z - robot.legs[0].foot_radius).abs() < 2e-3, "a foot centre at {} m", foot.z);
    }
    assert!((t.time - 1.0).abs() < 1e-9);
}

#[test]
fn the_same_torques_give_the_same_truth_and_a_push_moves_the_body_by_its_dv() {
    let robot = shipped();
    let q0 = crate::nominal_joint_angles(&robot, 0.2).unwrap();
    let run = || {
        let mut world = MujocoWorld::new(&robot, WorldSettings::default(), 0.2, &q0).unwrap();
        for n in 0..300 {
            world.step(&std::array::from_fn(|k| 0.3 * ((n + k) as f64 * 0.01).sin()));
        }
        world
    };
    let (mut a, b) = (run(), run());
    assert_eq!(a.truth(), b.truth());
    let before = a.truth().body_linear_velocity;
    a.push(Vector3::new(0.0, 0.5, 0.0));
    let after = a.truth().body_linear_velocity;
    assert!((after - before - Vector3::new(0.0, 0.5, 0.0)).norm() < 1e-12, "{}", after - before);
}

/// A ball dropped on each terrain in MuJoCo rests where the terrain's own height says (the
/// orientation of the slope and of the height field's rows).
#[test]
fn a_ball_rests_on_each_terrain_where_its_height_says() {
    use quadvtc_shared::world::terrain::{HeightGrid, Terrain, TerrainShape};
    let r = 0.012;
    let grid = HeightGrid {
        kind: "heightmap",
        rows: 5,
        columns: 7,
        cell: 0.1,
        x0: -0.3,
        y0: -0.2,
        heights: (0..35).map(|k| 0.004 * (k % 7) as f64 + 0.01 * (k / 7) as f64).collect(),
    };
    for shape in [
        TerrainShape::Flat,
        TerrainShape::Slope { angle: 10f64.to_radians(), heading: 0.0 },
        TerrainShape::Slope { angle: -20f64.to_radians(), heading: 1.0 },
        TerrainShape::Steps { height: 0.03, depth: 0.2, distance: 0.1, count: 2 },
        TerrainShape::Steps { height: -0.03, depth: 0.2, distance: 0.1, count: 2 },
        TerrainShape::Grid(grid),
    ] {
        // μ 1 holds the ball on a 20° slope; MuJoCo's default pyramidal cone lets a ball at μ 10 fall through.
        let terrain = Terrain { shape, ..Terrain::flat(1.0) };
        for (x, y) in [(0.0, 0.0), (0.2, 0.1), (-0.25, 0.15), (0.15, -0.15)] {
            let z0 = terrain.resting_centre_height(x, y, r) + 0.002;
            // filterparent off: the ball's parent is the world, which holds the ground.
            let mut xml = String::from("<mujoco><option timestep=\"0.001\"><flag filterparent=\"disable\"/></option>");
            if let TerrainShape::Grid(grid) = &terrain.shape {
                xml += &format!("<asset>{}</asset>", crate::mjcf::hfield_asset(grid));
            }
            xml += "<worldbody>";
            crate::mjcf::write_terrain(&mut xml, &terrain, 0.0);
            // Three slides, no rotation: the ball neither rolls nor slides down a slope.
            let slides: String =
                ["1 0 0", "0 1 0", "0 0 1"].iter().map(|a| format!("<joint type=\"slide\" axis=\"{a}\"/>")).collect();
            xml += &format!("<body pos=\"{x} {y} {z0}\">{slides}<geom type=\"sphere\" size=\"{r}\" mass=\"0.1\" contype=\"1\" conaffinity=\"0\"/></body></worldbody></mujoco>");
            let model = MjModel::from_xml_string(&xml).unwrap();
            let mut data = MjData::new(&model);
            for _ in 0..300 {
                data.step();
            }
            // Where the ball is now: MuJoCo's soft friction lets it creep down a slope.
            let (x1, y1, z) = (x + data.qpos()[0], y + data.qpos()[1], z0 + data.qpos()[2]);
            let expected = terrain.resting_centre_height(x1, y1, r);
            assert!((z - expected).abs() < 5e-4, "{:?} at ({x1}, {y1}): {z} against {expected}", terrain.shape);
        }
    }
}

/// Each engine's sole travel ([`crate::sole`]) against the URDF chain: the displacement of the
/// foot's material point at its sole, step by step, from the shank's pose composed from the
/// truth's body pose and joint angles alone. The robot stands under a joint PD whose hip targets
/// sweep, so that the feet roll and slide; the centres' travel differs from the soles'.
#[test]
fn both_engines_sole_travel_is_the_material_points_at_the_sole_by_the_urdf_chain() {
    use crate::engine::PhysicsEngine;
    let robot = shipped();
    let q0 = crate::nominal_joint_angles(&robot, 0.2).unwrap();
    let check = |world: &mut dyn PhysicsEngine| {
        let pd = |t: &TruthState, q: &[f64; JOINT_COUNT]| -> [f64; JOINT_COUNT] {
            std::array::from_fn(|k| 20.0 * (q[k] - t.joint_angles[k]) - 0.3 * t.joint_rates[k])
        };
        for _ in 0..300 {
            let t = world.truth();
            world.step(&pd(&t, &q0));
        }
        let shank = |t: &TruthState, id: LegId| {
            let base = Isometry3::from_parts(Translation3::from(t.body_position), t.body_attitude);
            link_poses(&robot, base, &t.joint_angles)[&robot.leg(id).link_names[2]]
        };
        let start = world.truth();
        let mut by_chain = [Vector3::zeros(); 4];
        let mut centre_path = [0.0; 4];
        for n in 0..1000 {
            let before = world.truth();
            let sweep = 0.2 * (n as f64 * 1e-3 * std::f64::consts::TAU).sin();
            let q: [f64; JOINT_COUNT] = std::array::from_fn(|k| q0[k] + if k % 3 == 1 { sweep } else { 0.0 });
            world.step(&pd(&before, &q));
            let after = world.truth();
            for id in LegId::ALL {
                let i = id as usize;
                let sole = before.foot_positions[i] - Vector3::new(0.0, 0.0, robot.leg(id).foot_radius);
                let material = shank(&before, id).inverse_transform_point(&sole.into());
                by_chain[i] += shank(&after, id).transform_point(&material).coords - sole;
                centre_path[i] += (after.foot_positions[i] - before.foot_positions[i]).norm();
            }
        }
        let end = world.truth();
        for id in LegId::ALL {
            let i = id as usize;
            let engine = end.foot_sole_travel[i] - start.foot_sole_travel[i];
            let centre = end.foot_positions[i] - start.foot_positions[i];
            let error = (engine - by_chain[i]).xy().norm();
            eprintln!(
                "{} {id}: sole {:.3?} mm, by the chain {:.3?} mm, centre {:.3?} mm, path {:.2} mm, error {:.4} mm",
                world.name(),
                engine.xy() * 1e3,
                by_chain[i].xy() * 1e3,
                centre.xy() * 1e3,
                centre_path[i] * 1e3,
                error * 1e3
            );
            assert!(error < 1e-3 * centre_path[i] + 1e-6, "{} {id}: {error} m", world.name());
            assert!((centre - engine).xy().norm() > 10.0 * error, "{} {id}: the feet rolled", world.name());
        }
    };
    check(&mut crate::sim::Simulation::new(&robot, WorldSettings::default(), 0.2, &q0).unwrap());
    check(&mut MujocoWorld::new(&robot, WorldSettings::default(), 0.2, &q0).unwrap());
}

/// The stages the MJCF's `<flag>` switches off have nothing to do in the model it writes, so
/// switching them off changes no result: no actuators, sensors, equalities, joint limits,
/// springs, damping or friction loss. Contacts, gravity and warm starts stay on.
#[test]
fn the_stages_switched_off_are_empty_in_the_model() {
    use mujoco_rs::mujoco_c::mjtDisableBit::{self, *};
    let robot = shipped();
    let q0 = crate::nominal_joint_angles(&robot, 0.2).unwrap();
    let world = MujocoWorld::new(&robot, WorldSettings::default(), 0.2, &q0).unwrap();
    let model = world.data.model();
    let m = model.ffi();
    assert_eq!((m.nu, m.nsensor, m.neq), (0, 0, 0));
    assert!(model.jnt_limited().iter().all(|&limited| !limited));
    assert!(model.jnt_stiffness().iter().all(|&k| k == 0.0));
    assert!(model.dof_damping().iter().all(|&d| d == 0.0));
    assert!(model.dof_frictionloss().iter().all(|&f| f == 0.0));
    let off = |bit: mjtDisableBit| m.opt.disableflags & bit as i32 != 0;
    for bit in [
        mjDSBL_SPRING,
        mjDSBL_DAMPER,
        mjDSBL_ACTUATION,
        mjDSBL_CLAMPCTRL,
        mjDSBL_SENSOR,
        mjDSBL_FRICTIONLOSS,
        mjDSBL_LIMIT,
        mjDSBL_EQUALITY,
        mjDSBL_ISLAND,
        mjDSBL_MIDPHASE,
    ] {
        assert!(off(bit), "{bit:?} is on");
    }
    for bit in [mjDSBL_CONTACT, mjDSBL_GRAVITY, mjDSBL_WARMSTART, mjDSBL_CONSTRAINT] {
        assert!(!off(bit), "{bit:?} is off");
    }
}
