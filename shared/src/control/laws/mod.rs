//! The control laws: what turns a tick's joint set-point and the measured joints into torques,
//! and what the law asks of the planner (posture feedback, joint-rate feed-forward).
//!
//! The controller node ([`crate::nodes::ControllerNode`]) runs the law around everything that is
//! not the law: the recovery blend, the watchdog, the safe damping torque that answers a law's
//! refusal of a non-finite input. A run names its law (`--controller`, `controller =` in a
//! launch file, [`crate::run::options::ControllerKind`]); [`LAWS`] lists them. A new law is a file
//! here with its [`LawSpec`] and a line in [`LAWS`] (docs/architecture.md shows the diff).

pub mod pd;

use crate::config::Config;
pub use crate::control::planner::PlannerNeeds;
use crate::paper::vtc::{NonFiniteInput, JOINT_COUNT};
use crate::robot::RobotModel;

/// One tick's inputs to a law: the set-point (after the recovery blend) and the measured joints.
/// URDF joint convention, leg-major: rad, rad/s, N·m.
#[derive(Debug, Clone, Copy)]
pub struct JointInputs<'a> {
    pub q_desired: &'a [f64; JOINT_COUNT],
    pub rate_desired: &'a [f64; JOINT_COUNT],
    /// The planner's stance-load feed-forward torque.
    pub torque_ff: &'a [f64; JOINT_COUNT],
    pub q: &'a [f64; JOINT_COUNT],
    pub rate: &'a [f64; JOINT_COUNT],
    /// The planner stands on a stand command (the gait's clock stopped with every foot down).
    pub standing_on_command: bool,
}

/// A control law, built for one robot and configuration.
pub trait ControlLaw: Send + std::fmt::Debug {
    /// The torques of one tick (N·m, URDF convention), within the joints' effort limits; an
    /// input that is not finite is an error naming it (the node then damps).
    fn torques(&self, inputs: &JointInputs) -> Result<[f64; JOINT_COUNT], NonFiniteInput>;

    /// The configuration changed (a live parameter): take the law's settings from it anew.
    fn configure(&mut self, config: &Config);
}

/// A law a run can name.
#[derive(Debug, Clone, Copy)]
pub struct LawSpec {
    /// As `--controller` and launch files spell it.
    pub name: &'static str,
    /// One line on what it is.
    pub about: &'static str,
    pub needs: PlannerNeeds,
    pub build: fn(&Config, &RobotModel) -> Box<dyn ControlLaw>,
    /// Its joint gains in a configuration, and the table they are read from (`control.vtc`):
    /// what a run checks against the robot before it starts.
    pub gains: fn(&Config) -> crate::config::JointGains,
    pub gains_table: &'static str,
}

/// Declares each law's module (a file here with its `SPEC`) and lists it in [`LAWS`]: adding a
/// law is its name in this one line.
macro_rules! laws {
    ($($law:ident),+) => {
        $(pub mod $law;)+
        /// Every law, by name.
        pub const LAWS: &[LawSpec] = &[$($law::SPEC),+];
    };
}
laws![vtc, olc];

/// The joints' effort limits, N·m, leg-major (the URDF's).
pub fn effort_limits(robot: &RobotModel) -> [f64; JOINT_COUNT] {
    std::array::from_fn(|i| robot.legs[i / 3].effort_limit[i % 3])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn laws_have_one_name_each_and_say_what_they_need() {
        for (i, a) in LAWS.iter().enumerate() {
            assert!(LAWS[..i].iter().all(|b| b.name != a.name), "{} twice", a.name);
        }
        assert_eq!(
            vtc::SPEC.needs,
            PlannerNeeds { posture_feedback: true, rate_feedforward: true, foot_placement: true }
        );
        assert_eq!(
            olc::SPEC.needs,
            PlannerNeeds { posture_feedback: false, rate_feedforward: false, foot_placement: false }
        );
    }
}
