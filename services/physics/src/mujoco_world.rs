//! The robot in MuJoCo 3.17 (through `mujoco-rs`): the model [`crate::mjcf`] writes from the
//! same [`RobotModel`] as rapier's, compiled by MuJoCo, stepped at the world's dt with the joint
//! torques as applied generalized forces. The second engine behind the engine seam.
//!
//! Frames and units as [`TruthState`]'s. MuJoCo's free joint gives the root body's origin
//! velocity in {W} and its angular velocity in the body frame; the truth's linear velocity is
//! the root body's centre of mass (rapier's convention), its angular velocity in {W}.

use crate::sim::{BuildError, TruthState, WorldSettings};
use mujoco_rs::prelude::*;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use quadvtc_shared::paper::vtc::JOINT_COUNT;
use quadvtc_shared::robot::{LegId, RobotModel};

/// The MuJoCo world.
pub struct MujocoWorld {
    data: MjData<Box<MjModel>>,
    dt: f64,
    /// qpos and qvel addresses of each actuated joint, in the robot model's joint order.
    joint_qpos: [usize; JOINT_COUNT],
    joint_dof: [usize; JOINT_COUNT],
    effort_limits: [f64; JOINT_COUNT],
    /// The root body's centre of mass in its frame, m.
    root_centre: Vector3<f64>,
    foot_geoms: [usize; 4],
    sole_travel: crate::sole::SoleTravel,
    mass: f64,
    applied_torques: [f64; JOINT_COUNT],
    foot_normal_forces: [f64; 4],
    previous_linear_velocity: Vector3<f64>,
    linear_acceleration: Vector3<f64>,
    /// MuJoCo's count of unstable steps (it resets the state after one), to report them.
    unstable_steps: i32,
    /// A push changed the velocities since `mj_step1` looked at them.
    velocity_changed: bool,
    /// MuJoCo's own instability warning, as the engine seam reports it.
    health: quadvtc_shared::data::stats::EngineHealth,
}

fn error(what: &str, e: impl std::fmt::Display) -> BuildError {
    BuildError(format!("mujoco: {what}: {e}"))
}

impl MujocoWorld {
    /// Build the world: `robot` standing at `joint_angles` (URDF convention, leg-major), its
    /// body at `body_height` above the feet on the terrain, as [`crate::sim::Simulation::new`].
    pub fn new(
        robot: &RobotModel,
        settings: WorldSettings,
        body_height: f64,
        joint_angles: &[f64; JOINT_COUNT],
    ) -> Result<Self, BuildError> {
        let xml = crate::mjcf::model_xml(robot, &settings)?;
        let model = MjModel::from_xml_string(&xml).map_err(|e| error("the model did not compile", e))?;
        let model = Box::new(model);
        let id = |kind: MjtObjBase, name: &str| {
            model.name_to_id(kind, name).ok_or_else(|| BuildError(format!("mujoco: the model has no '{name}'")))
        };
        let root_body = id(MjtObjBase::mjOBJ_BODY, &robot.root_link)?;
        let mut joint_qpos = [0; JOINT_COUNT];
        let mut joint_dof = [0; JOINT_COUNT];
        let mut effort_limits = [0.0; JOINT_COUNT];
        let by_name: std::collections::BTreeMap<&str, &urdf_rs::Joint> =
            robot.urdf.joints.iter().map(|j| (j.name.as_str(), j)).collect();
        for leg in LegId::ALL {
            for k in 0..3 {
                let name = &robot.leg(leg).joint_names[k];
                let joint = id(MjtObjBase::mjOBJ_JOINT, name)?;
                let i = leg as usize * 3 + k;
                joint_qpos[i] = model.jnt_qposadr()[joint] as usize;
                joint_dof[i] = model.jnt_dofadr()[joint] as usize;
                let urdf_joint = by_name
                    .get(name.as_str())
                    .ok_or_else(|| BuildError(format!("joint '{name}' is not in the URDF")))?;
                effort_limits[i] = urdf_joint.limit.effort * settings.effort_scale;
            }
        }
        let mut foot_geoms = [0; 4];
        for (leg, geom) in foot_geoms.iter_mut().enumerate() {
            *geom = id(MjtObjBase::mjOBJ_GEOM, &crate::mjcf::foot_geom_name(leg))?;
        }
        let foot_radii = foot_geoms.map(|g| model.geom_size()[g][0]);
        let root_centre = Vector3::from(model.body_ipos()[root_body]);
        let mass = model.body_mass().iter().sum();
        let start = crate::start_body(robot, body_height, &settings.world.terrain, settings.start_xy)?;
        let dt = settings.dt;
        let mut data = MjData::new(model);
        {
            let qpos = data.qpos_mut();
            let [x0, y0] = settings.start_xy;
            qpos[0..3].copy_from_slice(&[x0, y0, start.body_z]);
            let q = start.body_attitude.quaternion();
            qpos[3..7].copy_from_slice(&[q.w, q.i, q.j, q.k]);
            for (i, &adr) in joint_qpos.iter().enumerate() {
                qpos[adr] = joint_angles[i];
            }
        }
        data.forward();
        let mut world = MujocoWorld {
            data,
            dt,
            joint_qpos,
            joint_dof,
            effort_limits,
            root_centre,
            foot_geoms,
            sole_travel: crate::sole::SoleTravel::new(foot_radii),
            mass,
            applied_torques: [0.0; JOINT_COUNT],
            foot_normal_forces: [0.0; 4],
            previous_linear_velocity: Vector3::zeros(),
            linear_acceleration: Vector3::zeros(),
            unstable_steps: 0,
            velocity_changed: false,
            health: Default::default(),
        };
        let start = world.foot_poses();
        world.sole_travel.start_at(start);
        Ok(world)
    }

    fn attitude(&self) -> UnitQuaternion<f64> {
        let q = &self.data.qpos()[3..7];
        UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]))
    }

    /// The root body's centre-of-mass velocity and angular velocity, {W}.
    fn body_velocity(&self) -> (Vector3<f64>, Vector3<f64>) {
        let v = &self.data.qvel();
        let attitude = self.attitude();
        let omega = attitude * Vector3::new(v[3], v[4], v[5]);
        let origin = Vector3::new(v[0], v[1], v[2]);
        (origin + omega.cross(&(attitude * self.root_centre)), omega)
    }

    /// The ground's force on each foot along {W} z, summed over its contacts, N (rapier's measure).
    fn measure_foot_forces(&mut self) {
        self.foot_normal_forces = [0.0; 4];
        for (i, contact) in self.data.contact().iter().enumerate() {
            let Some(foot) =
                self.foot_geoms.iter().position(|&g| g as i32 == contact.geom1 || g as i32 == contact.geom2)
            else {
                continue;
            };
            let f = self.data.contact_force(i);
            // The contact frame's rows are its normal and two tangents, in {W}.
            let frame = &contact.frame;
            let z = f[0] * frame[2] + f[1] * frame[5] + f[2] * frame[8];
            self.foot_normal_forces[foot] += z.abs();
        }
    }

    /// Each foot sphere's pose ([`crate::sole`]): its geom's centre and orientation, of the
    /// positions `mj_step1` (or `mj_forward`) last computed.
    fn foot_poses(&self) -> [crate::sole::FootPose; 4] {
        let (xpos, xmat) = (self.data.geom_xpos(), self.data.geom_xmat());
        self.foot_geoms.map(|g| crate::sole::FootPose {
            centre: Vector3::from(xpos[g]),
            rotation: nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_row_slice(&xmat[g])),
        })
    }

    /// Whether the world has stayed physical: MuJoCo's own warning (its momentum is not balanced
    /// here; its dynamics are not the ones in question).
    pub fn health(&self) -> &quadvtc_shared::data::stats::EngineHealth {
        &self.health
    }

    /// Steps MuJoCo found unstable (it warns and resets the state after each).
    pub fn unstable_steps(&self) -> i32 {
        self.unstable_steps
    }
}

impl MujocoWorld {
    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.data.time()
    }

    /// Apply `torques` (N·m, URDF convention, clamped to the effort limits; a non-finite value
    /// counts as 0) for one step and advance the world by dt.
    pub fn step(&mut self, torques: &[f64; JOINT_COUNT]) {
        {
            let applied = self.data.qfrc_applied_mut();
            for k in 0..JOINT_COUNT {
                let limit = self.effort_limits[k];
                let tau = if torques[k].is_finite() { torques[k].clamp(-limit, limit) } else { 0.0 };
                self.applied_torques[k] = tau;
                applied[self.joint_dof[k]] = tau;
            }
        }
        // mj_step as its two halves: the position and velocity stages (mj_step1) ran at the end of
        // the last step, for the state it left, so its positions are the truth without a
        // kinematics pass of their own; a push since then changed the velocities they saw.
        if std::mem::take(&mut self.velocity_changed) {
            self.data.step1();
        }
        self.data.step2();
        let unstable = self.data.warning()[MjtWarning::mjWARN_BADQACC as usize].number;
        if unstable != self.unstable_steps {
            self.unstable_steps = unstable;
            tracing::error!(time = self.data.time(), "mujoco: the simulation went unstable and MuJoCo reset its state");
            if self.health.diverged_at_s.is_none() {
                self.health.diverged_at_s = Some(self.data.time());
                self.health.diverged_because =
                    "MuJoCo found the accelerations unstable (mjWARN_BADQACC) and reset its state".into();
            }
        }
        // The contacts and their forces are the step's; then the new state's positions, contacts
        // and velocity terms, for the truth and the next step.
        self.measure_foot_forces();
        self.data.step1();
        self.sole_travel.advance(self.foot_poses());
        let (v, _) = self.body_velocity();
        self.linear_acceleration = (v - self.previous_linear_velocity) / self.dt;
        self.previous_linear_velocity = v;
    }

    /// The current ground truth.
    pub fn truth(&self) -> TruthState {
        let q = self.data.qpos();
        let qd = self.data.qvel();
        let (linear_velocity, angular_velocity) = self.body_velocity();
        let mut joint_angles = [0.0; JOINT_COUNT];
        let mut joint_rates = [0.0; JOINT_COUNT];
        for k in 0..JOINT_COUNT {
            joint_angles[k] = q[self.joint_qpos[k]];
            joint_rates[k] = qd[self.joint_dof[k]];
        }
        let geom_xpos = self.data.geom_xpos();
        let foot_positions = self.foot_geoms.map(|g| Vector3::from(geom_xpos[g]));
        TruthState {
            time: self.data.time(),
            body_position: Vector3::new(q[0], q[1], q[2]),
            body_attitude: self.attitude(),
            body_linear_velocity: linear_velocity,
            body_angular_velocity: angular_velocity,
            body_linear_acceleration: self.linear_acceleration,
            joint_angles,
            joint_rates,
            foot_positions,
            foot_sole_travel: self.sole_travel.travel,
            foot_normal_forces: self.foot_normal_forces,
            applied_torques: self.applied_torques,
        }
    }

    /// Push the robot: every link's velocity changes by `dv` ({W}, m/s), the joints' rates stay
    /// (the free joint's linear velocity, in {W}).
    pub fn push(&mut self, dv: Vector3<f64>) {
        let v = self.data.qvel_mut();
        for k in 0..3 {
            v[k] += dv[k];
        }
        self.velocity_changed = true;
    }

    /// The simulated robot's mass, kg: its links (scaled) and the payload.
    pub fn mass(&self) -> f64 {
        self.mass
    }
}

#[cfg(test)]
#[path = "mujoco_world_tests.rs"]
mod tests;
