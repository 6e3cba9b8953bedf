//! Virtual torque control (paper section 4.2): the PD law of eq. 32–34 on the planner's
//! posture-corrected set-point (eq. 28–31) with its q̇_d feed-forward, gains `[control.vtc]`.

use super::{pd::PdLaw, LawSpec, PlannerNeeds};

pub const SPEC: LawSpec = LawSpec {
    name: "vtc",
    about: "virtual torque control: posture feedback, q̇_d feed-forward, the PD law of eq. 32-34",
    needs: PlannerNeeds { posture_feedback: true, rate_feedforward: true, foot_placement: true },
    build: |config, robot| Box::new(PdLaw::new(config, robot, SPEC.gains)),
    gains: |c| c.vtc,
    gains_table: "control.vtc",
};
