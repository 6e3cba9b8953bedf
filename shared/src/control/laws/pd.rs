//! The per-joint PD law of eq. 32–34 with the stance-load feed-forward, saturated
//! ([`crate::paper::vtc::virtual_torque`]), on gains from one section of the configuration: what both
//! VTC and the open-loop baseline track with, each with its own gains.

use super::{ControlLaw, JointInputs};
use crate::config::{Config, JointGains};
use crate::paper::vtc::{virtual_torque, NonFiniteInput, VtcGains, JOINT_COUNT};

/// See the module documentation.
#[derive(Debug, Clone, Copy)]
pub struct PdLaw {
    /// Which gains of the configuration it tracks with.
    gains_of: fn(&Config) -> JointGains,
    pub gains: VtcGains,
}

impl PdLaw {
    pub fn new(config: &Config, effort_limit: [f64; JOINT_COUNT], gains_of: fn(&Config) -> JointGains) -> Self {
        let g = gains_of(config);
        PdLaw { gains_of, gains: VtcGains::per_joint_kind(g.kp, g.kd, effort_limit) }
    }
}

impl ControlLaw for PdLaw {
    fn torques(&self, i: &JointInputs) -> Result<[f64; JOINT_COUNT], NonFiniteInput> {
        virtual_torque(&self.gains, i.q_desired, i.rate_desired, i.torque_ff, i.q, i.rate)
    }

    fn configure(&mut self, config: &Config) {
        let g = (self.gains_of)(config);
        self.gains = VtcGains::per_joint_kind(g.kp, g.kd, self.gains.effort_limit);
    }
}
