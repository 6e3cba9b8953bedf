//! The seam between the stack and a physics engine: what the clock loop ([`crate::clocked_loop`]),
//! the in-process stack ([`crate::in_process`]) and the tests need of the simulated world.
//!
//! An engine is built from the robot model the URDF loader gives ([`RobotModel`]), the world's
//! settings and the start pose; it is stepped with joint torques and reports ground truth. The
//! sensor model, the drives, the truth log and everything past them are the stack's, the same
//! for every engine. rapier ([`crate::sim::Simulation`]) is the one implementation, and the
//! default; a second engine is one implementation of [`PhysicsEngine`] and one entry in
//! [`ENGINES`].

use crate::sim::{BuildError, Simulation, TruthState, WorldSettings};
use quadvtc_shared::data::stats::EngineHealth;
use quadvtc_shared::paper::vtc::JOINT_COUNT;
use quadvtc_shared::robot::RobotModel;

/// A simulated world with the robot in it. Frames and units as [`TruthState`]'s: the world {W}
/// z up, SI, the URDF's joint convention.
pub trait PhysicsEngine {
    /// The engine's name, as [`ENGINES`] lists it.
    fn name(&self) -> &'static str;

    /// Simulated time, s.
    fn time(&self) -> f64;

    /// Apply `torques` (N·m about each joint's URDF axis, in the robot model's joint order; the
    /// engine clamps them to the effort limits and counts a non-finite one as 0) for one step,
    /// and advance the world by the step of its [`WorldSettings`].
    fn step(&mut self, torques: &[f64; JOINT_COUNT]);

    /// The ground truth now.
    fn truth(&self) -> TruthState;

    /// Change every link's velocity by `dv` ({W}, m/s), the joints' rates unchanged: a push,
    /// applied before the next step.
    fn push(&mut self, dv: nalgebra::Vector3<f64>);

    /// The simulated robot's mass, kg (with any payload and mass scale).
    fn mass(&self) -> f64;

    /// Whether the world has stayed physical, or when it stopped (an engine's own check).
    fn health(&self) -> &EngineHealth;
}

impl PhysicsEngine for Simulation {
    fn name(&self) -> &'static str {
        "rapier"
    }

    fn time(&self) -> f64 {
        Simulation::time(self)
    }

    fn step(&mut self, torques: &[f64; JOINT_COUNT]) {
        Simulation::step(self, torques)
    }

    fn truth(&self) -> TruthState {
        Simulation::truth(self)
    }

    fn push(&mut self, dv: nalgebra::Vector3<f64>) {
        Simulation::push(self, dv)
    }

    fn mass(&self) -> f64 {
        Simulation::mass(self)
    }

    fn health(&self) -> &EngineHealth {
        Simulation::health(self)
    }
}

#[cfg(feature = "mujoco")]
impl PhysicsEngine for crate::mujoco_world::MujocoWorld {
    fn name(&self) -> &'static str {
        "mujoco"
    }

    fn time(&self) -> f64 {
        crate::mujoco_world::MujocoWorld::time(self)
    }

    fn step(&mut self, torques: &[f64; JOINT_COUNT]) {
        crate::mujoco_world::MujocoWorld::step(self, torques)
    }

    fn truth(&self) -> TruthState {
        crate::mujoco_world::MujocoWorld::truth(self)
    }

    fn push(&mut self, dv: nalgebra::Vector3<f64>) {
        crate::mujoco_world::MujocoWorld::push(self, dv)
    }

    fn mass(&self) -> f64 {
        crate::mujoco_world::MujocoWorld::mass(self)
    }

    fn health(&self) -> &EngineHealth {
        crate::mujoco_world::MujocoWorld::health(self)
    }
}

/// How to build an engine: the robot, the world, the body's start height (m) and joint angles
/// (URDF convention, rad).
pub type Build = fn(&RobotModel, WorldSettings, f64, &[f64; JOINT_COUNT]) -> Result<Box<dyn PhysicsEngine>, BuildError>;

/// One engine a run can be built on.
pub struct EngineSpec {
    pub name: &'static str,
    pub build: Build,
}

/// Every engine, the default first. MuJoCo is listed in every build; a build without the
/// `mujoco` feature answers it with how to get one.
pub const ENGINES: &[EngineSpec] = &[
    EngineSpec {
        name: "rapier",
        build: |robot, world, body_height, q0| Ok(Box::new(Simulation::new(robot, world, body_height, q0)?)),
    },
    EngineSpec { name: "mujoco", build: build_mujoco },
];

#[cfg(feature = "mujoco")]
fn build_mujoco(
    robot: &RobotModel,
    world: WorldSettings,
    body_height: f64,
    q0: &[f64; JOINT_COUNT],
) -> Result<Box<dyn PhysicsEngine>, BuildError> {
    Ok(Box::new(crate::mujoco_world::MujocoWorld::new(robot, world, body_height, q0)?))
}

/// Whether this build has MuJoCo (the `mujoco` feature).
pub const MUJOCO_BUILT: bool = cfg!(feature = "mujoco");

/// What a build without MuJoCo says when asked for it.
pub const NO_MUJOCO: &str = "physics engine 'mujoco': this build has no MuJoCo; install it with scripts/install-mujoco.sh and build with --features quadvtc/mujoco (launch/trot.sh and scripts/test.sh do both)";

#[cfg(not(feature = "mujoco"))]
fn build_mujoco(
    _: &RobotModel,
    _: WorldSettings,
    _: f64,
    _: &[f64; JOINT_COUNT],
) -> Result<Box<dyn PhysicsEngine>, BuildError> {
    Err(BuildError(NO_MUJOCO.into()))
}

/// The engine `name` for `robot` in `world`, standing at `body_height` with joint angles `q0`.
pub fn build(
    name: &str,
    robot: &RobotModel,
    world: WorldSettings,
    body_height: f64,
    q0: &[f64; JOINT_COUNT],
) -> Result<Box<dyn PhysicsEngine>, BuildError> {
    let Some(spec) = ENGINES.iter().find(|e| e.name == name) else {
        let names: Vec<&str> = ENGINES.iter().map(|e| e.name).collect();
        return Err(BuildError(format!("physics engine '{name}' is not one of {}", names.join(", "))));
    };
    (spec.build)(robot, world, body_height, q0)
}

/// The default engine.
pub fn default_engine(
    robot: &RobotModel,
    world: WorldSettings,
    body_height: f64,
    q0: &[f64; JOINT_COUNT],
) -> Result<Box<dyn PhysicsEngine>, BuildError> {
    build(ENGINES[0].name, robot, world, body_height, q0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_unknown_engine_is_named_with_the_ones_there_are() {
        let urdf = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/quadvtc.urdf");
        let robot = RobotModel::from_urdf_file(&urdf).unwrap();
        let q0 = crate::nominal_joint_angles(&robot, 0.2).unwrap();
        let err = build("bullet", &robot, WorldSettings::default(), 0.2, &q0).err().unwrap();
        assert_eq!(err.0, "physics engine 'bullet' is not one of rapier, mujoco");
        let engine = default_engine(&robot, WorldSettings::default(), 0.2, &q0).unwrap();
        assert_eq!(engine.name(), "rapier");
        // Through the seam, the same world as rapier's own: the same truth after the same steps.
        let mut direct = Simulation::new(&robot, WorldSettings::default(), 0.2, &q0).unwrap();
        let mut seamed = engine;
        for _ in 0..50 {
            direct.step(&[0.1; JOINT_COUNT]);
            seamed.step(&[0.1; JOINT_COUNT]);
        }
        assert_eq!(direct.truth(), seamed.truth());
    }

    #[cfg(not(feature = "mujoco"))]
    #[test]
    fn a_build_without_mujoco_says_how_to_get_it() {
        let urdf = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/quadvtc.urdf");
        let robot = RobotModel::from_urdf_file(&urdf).unwrap();
        let q0 = crate::nominal_joint_angles(&robot, 0.2).unwrap();
        let err = build("mujoco", &robot, WorldSettings::default(), 0.2, &q0).err().unwrap();
        assert_eq!(err.0, NO_MUJOCO);
        assert!(err.0.contains("scripts/install-mujoco.sh"));
    }
}
