//! The physics service's library: the engine seam ([`engine`]) and the rapier3d world behind it
//! ([`sim`]), the sensor model ([`sensors`]),
//! the truth log ([`truth_log`]), the service's tick loop, the clock of the run
//! ([`clocked_loop`]), and the whole stack's nodes in one process ([`in_process`],
//! [`single_process`]).

pub mod clocked_loop;
pub mod engine;
pub mod in_process;
pub mod sensors;
pub mod sim;
pub mod single_process;
pub mod truth_log;

use quadvtc_shared::data::messages::Truth;
use quadvtc_shared::paper::posture::{joint_targets, NominalStance};
use quadvtc_shared::robot::RobotModel;
use sim::{BuildError, TruthState};

/// The joint angles (URDF convention, rad, leg-major) of the nominal stance at `body_height` (m).
pub fn nominal_joint_angles(robot: &RobotModel, body_height: f64) -> Result<[f64; 12], BuildError> {
    let stance = NominalStance::below_hips(robot, body_height);
    let q = joint_targets(robot, stance.body_height, &nalgebra::Rotation3::identity(), &stance.feet)
        .map_err(|e| BuildError(format!("the nominal stance at body height {body_height} m is unreachable: {e}")))?;
    Ok(robot.urdf_angles(&q))
}

/// The Truth sample of a state (header left for the sender to stamp).
pub fn truth_message(t: &TruthState) -> Truth {
    let q = t.body_attitude.coords;
    Truth {
        header: Default::default(),
        body_position: t.body_position.into(),
        body_attitude_xyzw: [q.x, q.y, q.z, q.w],
        body_linear_velocity: t.body_linear_velocity.into(),
        body_angular_velocity: t.body_angular_velocity.into(),
        joint_angles: t.joint_angles,
        joint_rates: t.joint_rates,
        foot_positions: t.foot_positions.map(|f| f.into()),
        foot_normal_forces: t.foot_normal_forces,
        applied_torques: t.applied_torques,
    }
}
