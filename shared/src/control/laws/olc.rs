//! The open-loop baseline the paper compares against (Fig. 19–21): a servo position loop on the
//! nominal posture, no posture feedback and no feed-forward, gains `[control.olc]`.

use super::{pd::PdLaw, LawSpec, PlannerNeeds};

pub const SPEC: LawSpec = LawSpec {
    name: "olc",
    about: "open-loop control: a servo position loop on the nominal posture, no feed-forward",
    needs: PlannerNeeds { posture_feedback: false, rate_feedforward: false, foot_placement: false },
    build: |config, robot| Box::new(PdLaw::new(config, robot, SPEC.gains)),
    gains: |c| c.olc,
    gains_table: "control.olc",
};
