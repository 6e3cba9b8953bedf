//! The robot in rapier3d: a multibody built from the URDF, on a ground plane, stepped at a fixed dt.
//!
//! Frames: the world {W} is z up with the ground at z = 0; each rigid body is a URDF link group (a
//! link plus every link fixed below it), posed in its root link's frame. Joint angles and rates
//! are the URDF's (rad, rad/s); torques N·m about each joint's URDF axis.
//!
//! Choices that matter for the dynamics (see `docs/field-notes.md`):
//! - reduced-coordinate multibody joints, self-contacts off (the joints hold the legs together;
//!   the robot's colliders touch only the ground);
//! - the multibody's default joint damping is set to zero, or it silently eats torque;
//! - sleeping off: a sleeping, motor-driven multibody would freeze;
//! - torques are applied as equal and opposite body torques about the joint axis, and clamped to
//!   the URDF effort limit here (rapier ignores URDF efforts).
//!
//! rapier3d here is its f64 build (`rapier3d-f64`): in f32 the trot degraded with the distance
//! from the origin. `Real` is still used at the edge so that the code reads like rapier's.

use nalgebra::{UnitQuaternion, Vector3};
use quadvtc_shared::paper::vtc::JOINT_COUNT;
use quadvtc_shared::robot::{LegId, RobotModel};
use quadvtc_shared::world::WorldConfig;
use rapier3d::prelude::*;
use std::collections::BTreeMap;
use std::sync::Arc;

/// Physical settings of the simulated world.
#[derive(Debug, Clone)]
pub struct WorldSettings {
    /// Step, s.
    pub dt: f64,
    /// Coulomb friction coefficient of feet on ground.
    pub friction: f64,
    /// Solver iterations (substeps) per step.
    pub solver_iterations: usize,
    /// Position-stabilization iterations per solver iteration.
    pub stabilization_iterations: usize,
    /// Where the body starts on the ground, (x, y) in {W}, m: the origin, but for tests of how
    /// the simulation behaves far from it.
    pub start_xy: [f64; 2],
    /// Every link's mass and inertia times this; every effort limit times `effort_scale`.
    pub mass_scale: f64,
    pub effort_scale: f64,
    /// Each joint's armature (reflected rotor inertia), kg·m²: MuJoCo's; rapier has none.
    pub armature: f64,
    /// The ground's torsional friction per unit of sliding friction, m: MuJoCo's; rapier has none.
    pub torsional_friction_per_mu: f64,
    /// The terrain (its friction is the ground's, `friction` the feet's) and the payload.
    pub world: Arc<WorldConfig>,
}

impl Default for WorldSettings {
    fn default() -> Self {
        let shipped = quadvtc_shared::config::PhysicsConfig::SHIPPED;
        WorldSettings {
            dt: 0.001,
            friction: shipped.friction,
            solver_iterations: shipped.solver_iterations,
            stabilization_iterations: shipped.stabilization_iterations,
            start_xy: [0.0, 0.0],
            mass_scale: 1.0,
            effort_scale: 1.0,
            armature: shipped.armature,
            torsional_friction_per_mu: shipped.torsional_friction_per_mu,
            world: Arc::new(WorldConfig::paper(shipped.friction)),
        }
    }
}

impl WorldSettings {
    /// The world a configuration names: its control period as the step, its `[physics]`.
    pub fn of(config: &quadvtc_shared::config::Config) -> Self {
        WorldSettings {
            dt: config.dt(),
            friction: config.physics.friction,
            solver_iterations: config.physics.solver_iterations,
            stabilization_iterations: config.physics.stabilization_iterations,
            start_xy: [0.0, 0.0],
            mass_scale: config.physics.mass_scale,
            effort_scale: config.physics.effort_scale,
            armature: config.physics.armature,
            torsional_friction_per_mu: config.physics.torsional_friction_per_mu,
            world: Arc::new(config.world.clone()),
        }
    }
}

/// Ground truth of one instant (world frame {W}, SI, URDF joint convention).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TruthState {
    /// Simulated time, s.
    pub time: f64,
    pub body_position: Vector3<f64>,
    /// Body attitude, body → world.
    pub body_attitude: UnitQuaternion<f64>,
    pub body_linear_velocity: Vector3<f64>,
    /// World frame, rad/s.
    pub body_angular_velocity: Vector3<f64>,
    /// Body linear acceleration (finite difference over the last step), m/s².
    pub body_linear_acceleration: Vector3<f64>,
    pub joint_angles: [f64; JOINT_COUNT],
    pub joint_rates: [f64; JOINT_COUNT],
    /// Foot-sphere centres, m.
    pub foot_positions: [Vector3<f64>; 4],
    /// Each foot sphere's sole travel since the start, m ([`crate::sole`]): the material point at
    /// its sole followed step by step; over a stance, its change is how far the foot slid,
    /// rolling not counted.
    pub foot_sole_travel: [Vector3<f64>; 4],
    /// Ground normal force on each foot, N.
    pub foot_normal_forces: [f64; 4],
    /// Torques applied in the last step after clamping, N·m.
    pub applied_torques: [f64; JOINT_COUNT],
}

/// Why a world could not be built.
#[derive(Debug, Clone, PartialEq)]
pub struct BuildError(pub String);

impl std::fmt::Display for BuildError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BuildError {}

struct ActuatedJoint {
    parent: RigidBodyHandle,
    child: RigidBodyHandle,
    /// Joint axis in the child body's frame (unit).
    axis_in_child: Vector,
    link_id: usize,
    effort_limit: f64,
}

/// The simulated robot and its world.
pub struct Simulation {
    pipeline: PhysicsPipeline,
    params: IntegrationParameters,
    gravity: Vector,
    islands: IslandManager,
    broad_phase: DefaultBroadPhase,
    narrow_phase: NarrowPhase,
    bodies: RigidBodySet,
    colliders: ColliderSet,
    impulse_joints: ImpulseJointSet,
    multibody_joints: MultibodyJointSet,
    soft_bodies: SoftBodySet,
    ccd: CCDSolver,
    body: RigidBodyHandle,
    /// Any joint of the multibody, to reach it.
    multibody_handle: MultibodyJointHandle,
    joints: Vec<ActuatedJoint>,
    feet: [ColliderHandle; 4],
    sole_travel: crate::sole::SoleTravel,
    time: f64,
    previous_linear_velocity: Vector3<f64>,
    linear_acceleration: Vector3<f64>,
    applied_torques: [f64; JOINT_COUNT],
    /// The simulated robot's mass (its links scaled, with the payload), kg.
    mass: f64,
    /// Friction by place, when the terrain's differs from the feet's or has patches.
    friction_of_place: Option<crate::ground::FrictionOfPlace>,
    /// Whether the world stays physical (momentum against gravity, contacts and pushes).
    balance: crate::momentum::MomentumBalance,
}

fn to_na(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

/// The robot's colliders touch the ground only. A joint's own two bodies are kept apart by the
/// joint (`set_contacts_enabled(false)`), links two joints apart would not be: URDFs such as
/// Unitree B1's put motor-rotor cylinders, fixed to the trunk and hips, where the thighs are,
/// and the contact jams the joint between.
const ROBOT_COLLIDERS: InteractionGroups =
    InteractionGroups::new(Group::GROUP_1, Group::GROUP_2, InteractionTestMode::And);
const GROUND_COLLIDER: InteractionGroups =
    InteractionGroups::new(Group::GROUP_2, Group::GROUP_1, InteractionTestMode::And);

fn pose_of(origin: &urdf_rs::Pose) -> Pose {
    let [x, y, z] = *origin.xyz;
    let [roll, pitch, yaw] = *origin.rpy;
    let q = UnitQuaternion::from_euler_angles(roll, pitch, yaw);
    let c = q.coords;
    Pose::from_parts(Vector::new(x, y, z), Rotation::from_xyzw(c.x, c.y, c.z, c.w))
}

impl Simulation {
    /// Build the world: the robot from its URDF model standing at `joint_angles` (URDF
    /// convention, leg-major; [`crate::start_pose`]'s), its body level at `body_height` above
    /// the foot-sphere centres resting on the terrain (on flat ground: the foot radius above it).
    pub fn new(
        robot: &RobotModel,
        settings: WorldSettings,
        body_height: f64,
        joint_angles: &[f64; JOINT_COUNT],
    ) -> Result<Self, BuildError> {
        let urdf = &robot.urdf;
        let mut bodies = RigidBodySet::new();
        let mut colliders = ColliderSet::new();
        let mut multibody_joints = MultibodyJointSet::new();

        // Group links: each movable joint's child (and the root) starts a rigid body.
        let groups = crate::link_groups::LinkGroups::new(urdf);
        let group_of = |link: &str| -> (String, Pose) {
            let (group, origins) = groups.group_of(link);
            let pose = origins.iter().fold(Pose::IDENTITY, |pose, origin| pose_of(origin) * pose);
            (group.to_string(), pose)
        };
        let mut group_mass: BTreeMap<String, MassProperties> = BTreeMap::new();
        let mut group_colliders: BTreeMap<String, Vec<(Pose, &urdf_rs::Geometry)>> = BTreeMap::new();
        for link in &urdf.links {
            let (group, pose) = group_of(&link.name);
            let inertial = &link.inertial;
            let i = &inertial.inertia;
            let frame = pose * pose_of(&inertial.origin);
            let local = Matrix::from_cols_array(&[i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz])
                * settings.mass_scale;
            let r = Matrix::from_quat(frame.rotation);
            let mass = inertial.mass.value * settings.mass_scale;
            let mp = MassProperties::with_inertia_matrix(frame.translation, mass, r * local * r.transpose());
            let entry = group_mass.entry(group.clone()).or_default();
            *entry += mp;
            if !crate::link_groups::keeps_own_geometry(robot, &link.name) {
                continue;
            }
            for collision in &link.collision {
                group_colliders
                    .entry(group.clone())
                    .or_default()
                    .push((pose * pose_of(&collision.origin), &collision.geometry));
            }
        }

        // Initial link poses from the URDF chain at the given joint angles.
        let mut joint_angle_of: BTreeMap<&str, f64> = BTreeMap::new();
        for id in LegId::ALL {
            for k in 0..3 {
                joint_angle_of.insert(robot.leg(id).joint_names[k].as_str(), joint_angles[id as usize * 3 + k]);
            }
        }
        let payload = settings.world.payload;
        if payload.mass > 0.0 {
            let [x, y, z] = payload.offset;
            let point = MassProperties::with_inertia_matrix(Vector::new(x, y, z), payload.mass, Matrix::ZERO);
            *group_mass.entry(robot.root_link.clone()).or_default() += point;
        }
        let mass = group_mass.values().map(|m| m.mass()).sum();
        let [x0, y0] = settings.start_xy;
        let start = crate::start_body(robot, body_height, &settings.world.terrain, settings.start_xy)?;
        let q = start.body_attitude.coords;
        let base_pose = Pose::from_parts(Vector::new(x0, y0, start.body_z), Rotation::from_xyzw(q.x, q.y, q.z, q.w));

        let make_body = |bodies: &mut RigidBodySet, name: &str, pose: Pose| -> RigidBodyHandle {
            let mass = group_mass.get(name).copied().unwrap_or_default();
            bodies.insert(RigidBodyBuilder::dynamic().pose(pose).additional_mass_properties(mass).can_sleep(false))
        };
        let root = robot.root_link.as_str();
        let body = make_body(&mut bodies, root, base_pose);
        let mut handles: BTreeMap<String, (RigidBodyHandle, Pose)> = BTreeMap::new();
        handles.insert(root.to_string(), (body, base_pose));

        // Insert joints parent-first: repeat over the joints until every movable one is placed.
        let movable: Vec<&urdf_rs::Joint> =
            urdf.joints.iter().filter(|j| j.joint_type != urdf_rs::JointType::Fixed).collect();
        let mut pending = movable.clone();
        let mut joints_by_name: BTreeMap<String, (RigidBodyHandle, RigidBodyHandle, Vector, f64)> = BTreeMap::new();
        let mut multibody_handle = None;
        while !pending.is_empty() {
            let before = pending.len();
            pending.retain(|joint| {
                let (parent_group, parent_offset) = group_of(&joint.parent.link);
                let Some(&(parent_handle, parent_pose)) = handles.get(&parent_group) else { return true };
                let angle = joint_angle_of.get(joint.name.as_str()).copied().unwrap_or(0.0);
                let axis = Vector::new(joint.axis.xyz[0], joint.axis.xyz[1], joint.axis.xyz[2]).normalize();
                let origin_in_parent = parent_offset * pose_of(&joint.origin);
                let motion = Pose::from_rotation(Rotation::from_axis_angle(axis, angle));
                let child_pose = parent_pose * origin_in_parent * motion;
                let child = make_body(&mut bodies, &joint.child.link, child_pose);
                handles.insert(joint.child.link.clone(), (child, child_pose));
                // Joint frames: X along the axis in both bodies, so the joint's rotation is the angle.
                let align = Rotation::from_rotation_arc(Vector::X, axis);
                let mut data: GenericJoint = RevoluteJointBuilder::new(Vector::X).into();
                data.set_local_frame1(origin_in_parent * Pose::from_rotation(align));
                data.set_local_frame2(Pose::from_rotation(align));
                data.set_contacts_enabled(false);
                let handle = multibody_joints.insert(parent_handle, child, data, true);
                if let Some(h) = handle {
                    multibody_handle.get_or_insert(h);
                }
                joints_by_name.insert(
                    joint.name.clone(),
                    (parent_handle, child, axis, joint.limit.effort * settings.effort_scale),
                );
                false
            });
            if pending.len() == before {
                return Err(BuildError("the URDF's movable joints do not form a tree below the root link".into()));
            }
        }
        let multibody_handle = multibody_handle.ok_or_else(|| BuildError("the robot has no movable joints".into()))?;

        // Colliders: geometry of each group on its body, mass from the URDF inertials (density 0).
        let mut feet = [ColliderHandle::invalid(); 4];
        for (group, list) in &group_colliders {
            let Some(&(handle, _)) = handles.get(group) else { continue };
            for (pose, geometry) in list {
                let builder = match geometry {
                    urdf_rs::Geometry::Box { size } => {
                        ColliderBuilder::cuboid(size[0] / 2.0, size[1] / 2.0, size[2] / 2.0).position(*pose)
                    }
                    // rapier's cylinder runs along y, the URDF's along z.
                    urdf_rs::Geometry::Cylinder { radius, length } => ColliderBuilder::cylinder(*length / 2.0, *radius)
                        .position(*pose * Pose::from_rotation(Rotation::from_rotation_x(std::f64::consts::FRAC_PI_2))),
                    urdf_rs::Geometry::Capsule { radius, length } => {
                        ColliderBuilder::capsule_z(*length / 2.0, *radius).position(*pose)
                    }
                    urdf_rs::Geometry::Sphere { radius } => ColliderBuilder::ball(*radius).position(*pose),
                    urdf_rs::Geometry::Mesh { .. } => continue, // dynamics do not need meshes
                };
                let collider = colliders.insert_with_parent(
                    builder.density(0.0).friction(settings.friction).collision_groups(ROBOT_COLLIDERS),
                    handle,
                    &mut bodies,
                );
                // The foot: a sphere on the shank's body (the shank or a link fixed below it).
                if let urdf_rs::Geometry::Sphere { .. } = geometry {
                    if let Some(leg) = robot.legs.iter().find(|l| &l.link_names[2] == group) {
                        feet[leg.id as usize] = collider;
                    }
                }
            }
        }
        // A foot without a sphere collision (a foot frame with a box, cylinder or mesh, or none)
        // touches the ground through a sphere at the foot point, sized from that geometry by the
        // loader or by the config (`robot.foot_radius_mm`).
        for leg in &robot.legs {
            if feet[leg.id as usize] != ColliderHandle::invalid() {
                continue;
            }
            let radius = crate::link_groups::foot_sphere_radius(robot, leg).map_err(BuildError)?;
            let (group, offset) = group_of(&leg.link_names[2]);
            let Some(&(handle, _)) = handles.get(&group) else { continue };
            let at = offset
                * Pose::from_translation(Vector::new(leg.foot_in_shank.x, leg.foot_in_shank.y, leg.foot_in_shank.z));
            let ball = ColliderBuilder::ball(radius)
                .position(at)
                .density(0.0)
                .friction(settings.friction)
                .collision_groups(ROBOT_COLLIDERS);
            feet[leg.id as usize] = colliders.insert_with_parent(ball, handle, &mut bodies);
        }
        let foot_radii = feet.map(|f| colliders.get(f).and_then(|c| c.shape().as_ball()).map_or(0.0, |b| b.radius));
        let terrain = &settings.world.terrain;
        let by_place = terrain.friction != settings.friction || !terrain.patches.is_empty();
        crate::ground::add_terrain(&mut colliders, terrain, GROUND_COLLIDER, by_place);
        let friction_of_place = by_place.then(|| crate::ground::FrictionOfPlace { terrain: terrain.clone() });

        let mut joints = Vec::with_capacity(JOINT_COUNT);
        for id in LegId::ALL {
            for k in 0..3 {
                let name = &robot.leg(id).joint_names[k];
                let &(parent, child, axis, effort) = joints_by_name
                    .get(name)
                    .ok_or_else(|| BuildError(format!("joint '{name}' of leg {id} was not built")))?;
                let link_id = multibody_joints
                    .rigid_body_link(child)
                    .map(|l| l.id)
                    .ok_or_else(|| BuildError(format!("joint '{name}' is not in the multibody")))?;
                joints.push(ActuatedJoint { parent, child, axis_in_child: axis, link_id, effort_limit: effort });
            }
        }

        let params = IntegrationParameters {
            dt: settings.dt,
            num_solver_iterations: settings.solver_iterations,
            num_internal_stabilization_iterations: settings.stabilization_iterations,
            ..IntegrationParameters::default()
        };

        let gravity = Vector::new(0.0, 0.0, -9.81);
        let mut sim = Simulation {
            balance: crate::momentum::MomentumBalance::new(mass, to_na(gravity), settings.dt),
            pipeline: PhysicsPipeline::new(),
            params,
            gravity,
            islands: IslandManager::new(),
            broad_phase: DefaultBroadPhase::new(),
            narrow_phase: NarrowPhase::new(),
            bodies,
            colliders,
            impulse_joints: ImpulseJointSet::new(),
            multibody_joints,
            soft_bodies: SoftBodySet::new(),
            ccd: CCDSolver::new(),
            body,
            multibody_handle,
            joints,
            feet,
            sole_travel: crate::sole::SoleTravel::new(foot_radii),
            time: 0.0,
            previous_linear_velocity: Vector3::zeros(),
            linear_acceleration: Vector3::zeros(),
            applied_torques: [0.0; JOINT_COUNT],
            mass,
            friction_of_place,
        };
        sim.set_joint_coordinates(joint_angles);
        let start = sim.foot_poses();
        sim.sole_travel.start_at(start);
        Ok(sim)
    }

    /// Set the multibody's joint coordinates to `angles` (the bodies were placed there already;
    /// the multibody itself starts at zero coordinates) and zero its damping.
    fn set_joint_coordinates(&mut self, angles: &[f64; JOINT_COUNT]) {
        let (mb, _) = self.multibody_joints.get_mut(self.multibody_handle).expect("the multibody exists");
        mb.forward_kinematics(&self.bodies, true);
        let mut displacement = vec![0.0; mb.ndofs()];
        for (k, joint) in self.joints.iter().enumerate() {
            let link = mb.link(joint.link_id).expect("link of an actuated joint");
            displacement[link.assembly_id()] = angles[k];
        }
        mb.apply_displacements(&displacement);
        mb.damping_mut().fill(0.0);
        mb.forward_kinematics(&self.bodies, true);
        mb.update_rigid_bodies(&mut self.bodies, true);
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// The simulated robot's mass, kg: its links (scaled) and the payload.
    pub fn mass(&self) -> f64 {
        self.mass
    }

    /// Push the robot: every link's velocity changes by `dv` ({W}, m/s), the joints' rates stay.
    /// This is the root's free joint's linear velocity, the first three generalized velocities.
    pub fn push(&mut self, dv: Vector3<f64>) {
        let (mb, _) = self.multibody_joints.get_mut(self.multibody_handle).expect("the multibody exists");
        let mut v = mb.generalized_velocity_mut();
        for k in 0..3 {
            v[k] += dv[k];
        }
        self.balance.pushed(dv * self.mass);
    }

    /// Apply `torques` (N·m, URDF convention, clamped to the effort limits; a non-finite value
    /// counts as 0) for one step and advance the world by dt.
    pub fn step(&mut self, torques: &[f64; JOINT_COUNT]) {
        for handle in [self.body].into_iter().chain(self.joints.iter().map(|j| j.child)) {
            self.bodies[handle].reset_torques(false);
        }
        for (k, joint) in self.joints.iter().enumerate() {
            let tau =
                if torques[k].is_finite() { torques[k].clamp(-joint.effort_limit, joint.effort_limit) } else { 0.0 };
            self.applied_torques[k] = tau;
            let axis_world = *self.bodies[joint.child].rotation() * joint.axis_in_child;
            self.bodies[joint.child].add_torque(axis_world * tau, true);
            self.bodies[joint.parent].add_torque(axis_world * -tau, true);
        }
        self.pipeline.step(
            self.gravity,
            &self.params,
            &mut self.islands,
            &mut self.broad_phase,
            &mut self.narrow_phase,
            &mut self.bodies,
            &mut self.colliders,
            &mut self.impulse_joints,
            &mut self.multibody_joints,
            &mut self.soft_bodies,
            &mut self.ccd,
            match &self.friction_of_place {
                Some(hook) => hook as &dyn PhysicsHooks,
                None => &(),
            },
            &(),
        );
        self.time += self.params.dt;
        let (momentum, contact_impulse) = self.momentum_and_contact_impulse();
        let was_healthy = self.balance.health().diverged_at_s.is_none();
        self.balance.record(self.time, momentum, contact_impulse);
        if was_healthy {
            if let Some(at) = self.balance.health().diverged_at_s {
                tracing::error!(
                    time = at,
                    "rapier: the simulation diverged: {}",
                    self.balance.health().diverged_because
                );
            }
        }
        self.sole_travel.advance(self.foot_poses());
        let v = to_na(self.bodies[self.body].linvel());
        self.linear_acceleration = (v - self.previous_linear_velocity) / self.params.dt;
        self.previous_linear_velocity = v;
    }

    /// The robot's linear momentum ({W}, N·s: its links are the world's only dynamic bodies) and
    /// the impulse the contacts gave it over the last step, normal and friction. rapier keeps a
    /// contact's normal impulse and its two friction impulses on the first collider's body along
    /// −n and the tangent basis its solver derives from −n (`OrthonormalBasis`); the second
    /// collider's body takes the opposite.
    fn momentum_and_contact_impulse(&self) -> (Vector3<f64>, Vector3<f64>) {
        use rapier3d::utils::OrthonormalBasis;
        let mut momentum = Vector3::zeros();
        for (_, body) in self.bodies.iter().filter(|(_, b)| b.is_dynamic()) {
            momentum += to_na(body.linvel()) * body.mass();
        }
        let is_robot = |c: ColliderHandle| {
            self.colliders.get(c).and_then(|c| c.parent()).is_some_and(|b| self.bodies[b].is_dynamic())
        };
        let mut contact = Vector3::zeros();
        for pair in self.narrow_phase.contact_pairs() {
            let sign = match (is_robot(pair.collider1), is_robot(pair.collider2)) {
                (true, false) => 1.0,
                (false, true) => -1.0,
                _ => continue, // internal to the robot, or between fixed bodies
            };
            for manifold in pair.solver_manifolds() {
                let dir1 = -manifold.data.normal;
                let tangent1 = dir1.orthonormal_vector();
                let tangent2 = dir1.cross(tangent1);
                for point in &manifold.points {
                    let d = &point.data;
                    let on_first = dir1 * d.impulse + tangent1 * d.tangent_impulse.x + tangent2 * d.tangent_impulse.y;
                    contact += to_na(on_first) * sign;
                }
            }
        }
        (momentum, contact)
    }

    /// Each foot sphere's pose ([`crate::sole`]): its collider's, which turns with its link.
    fn foot_poses(&self) -> [crate::sole::FootPose; 4] {
        std::array::from_fn(|i| {
            let pose = self.colliders[self.feet[i]].position();
            let r = pose.rotation;
            let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(r.w, r.x, r.y, r.z));
            crate::sole::FootPose { centre: to_na(pose.translation), rotation: q.to_rotation_matrix() }
        })
    }

    /// Whether the world has stayed physical ([`crate::momentum`]).
    pub fn health(&self) -> &quadvtc_shared::data::stats::EngineHealth {
        self.balance.health()
    }

    /// The current ground truth.
    pub fn truth(&self) -> TruthState {
        let body = &self.bodies[self.body];
        let pose = body.position();
        let r = pose.rotation;
        let attitude = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(r.w, r.x, r.y, r.z));
        let (mb, _) = self.multibody_joints.get(self.multibody_handle).expect("the multibody exists");
        let mut joint_angles = [0.0; JOINT_COUNT];
        let mut joint_rates = [0.0; JOINT_COUNT];
        for (k, joint) in self.joints.iter().enumerate() {
            let link = mb.link(joint.link_id).expect("link of an actuated joint");
            // A revolute joint's one free coordinate is its rotation about the frame's X axis.
            joint_angles[k] = link.joint().coords()[3];
            joint_rates[k] = mb.joint_velocity(link)[0];
        }
        let mut foot_positions = [Vector3::zeros(); 4];
        let mut foot_normal_forces = [0.0; 4];
        for (i, &foot) in self.feet.iter().enumerate() {
            foot_positions[i] = to_na(self.colliders[foot].position().translation);
            let impulse: f64 =
                self.narrow_phase.contact_pairs_with(foot).map(|pair| pair.total_impulse().z.abs()).sum();
            foot_normal_forces[i] = impulse / self.params.dt;
        }
        TruthState {
            time: self.time,
            body_position: to_na(pose.translation),
            body_attitude: attitude,
            body_linear_velocity: to_na(body.linvel()),
            body_angular_velocity: to_na(body.angvel()),
            body_linear_acceleration: self.linear_acceleration,
            joint_angles,
            joint_rates,
            foot_positions,
            foot_sole_travel: self.sole_travel.travel,
            foot_normal_forces,
            applied_torques: self.applied_torques,
        }
    }
}

#[cfg(test)]
#[path = "sim_tests.rs"]
mod tests;
