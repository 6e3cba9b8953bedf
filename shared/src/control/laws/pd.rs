//! The per-joint PD law of eq. 32–34 with the stance-load feed-forward, saturated
//! ([`crate::paper::vtc::virtual_torque`]), on gains from one section of the configuration: what both
//! VTC and the open-loop baseline track with, each with its own gains.
//!
//! A stand on command damps at most at `control.stand_kd_max`, by default each joint kind's
//! stability limit on the robot ([`crate::run::rules::damping_limit`]). Past that limit the
//! damping, one tick late, no longer damps a leg whose foot is off the ground, and a stand that
//! begins in a hop rocks on its diagonals, shuffling and turning the body (docs/control.md, "How
//! soon a stand is at rest"). The gains a run walks with are the configuration's, past the limit
//! or not: the paper's figures are measured at them.

use super::{ControlLaw, JointInputs};
use crate::config::{Config, JointGains};
use crate::paper::vtc::{virtual_torque, NonFiniteInput, VtcGains, JOINT_COUNT};
use crate::robot::RobotModel;

/// See the module documentation.
#[derive(Debug, Clone, Copy)]
pub struct PdLaw {
    /// Which gains of the configuration it tracks with.
    gains_of: fn(&Config) -> JointGains,
    pub gains: VtcGains,
    /// The gains of a stand on command: `gains` with the damping at most `stand_kd_max`.
    pub stand_gains: VtcGains,
    /// Each joint kind's damping limit on the robot, N·m·s/rad: the default of `stand_kd_max`.
    damping_limit: [f64; 3],
}

impl PdLaw {
    pub fn new(config: &Config, robot: &RobotModel, gains_of: fn(&Config) -> JointGains) -> Self {
        let effort_limit = super::effort_limits(robot);
        let damping_limit = crate::run::rules::damping_limit(robot, config);
        let (gains, stand_gains) = Self::gains(config, gains_of, damping_limit, effort_limit);
        PdLaw { gains_of, gains, stand_gains, damping_limit }
    }

    fn gains(
        config: &Config,
        gains_of: fn(&Config) -> JointGains,
        damping_limit: [f64; 3],
        effort_limit: [f64; JOINT_COUNT],
    ) -> (VtcGains, VtcGains) {
        let g = gains_of(config);
        let most = config.stand_kd_max.unwrap_or(damping_limit);
        let stand_kd = std::array::from_fn(|k| g.kd[k].min(most[k]));
        (VtcGains::per_joint_kind(g.kp, g.kd, effort_limit), VtcGains::per_joint_kind(g.kp, stand_kd, effort_limit))
    }
}

impl ControlLaw for PdLaw {
    fn torques(&self, i: &JointInputs) -> Result<[f64; JOINT_COUNT], NonFiniteInput> {
        let gains = if i.standing_on_command { &self.stand_gains } else { &self.gains };
        virtual_torque(gains, i.q_desired, i.rate_desired, i.torque_ff, i.q, i.rate)
    }

    fn configure(&mut self, config: &Config) {
        (self.gains, self.stand_gains) =
            Self::gains(config, self.gains_of, self.damping_limit, self.gains.effort_limit);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn paper() -> (Config, RobotModel) {
        let config = Config::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/quadvtc.toml")).unwrap();
        let robot = config.load_robot().unwrap();
        (config, robot)
    }

    /// The paper's config damps every joint at 0.3 N·m·s/rad; the shipped robot's knee limit is
    /// 0.243 (`run::rules`' test), its side swing's and hip's are above 0.3. So a stand on command
    /// damps the knees at 0.243 and the rest as walking does, and only the damping changes.
    #[test]
    fn a_stand_on_command_damps_at_most_at_the_limit() {
        let (config, robot) = paper();
        let limit = crate::run::rules::damping_limit(&robot, &config);
        assert!((limit[2] - 0.243).abs() < 1e-3 && limit[0] > 0.3 && limit[1] > 0.3, "{limit:?}");
        let law = PdLaw::new(&config, &robot, |c| c.vtc);
        for j in 0..JOINT_COUNT {
            let expected = if j % 3 == 2 { limit[2] } else { 0.3 };
            assert_eq!(law.stand_gains.kd[j], expected, "joint {j}");
            assert_eq!((law.gains.kd[j], law.stand_gains.kp[j]), (0.3, law.gains.kp[j]), "joint {j}");
        }
        // A knee moving at 1 rad/s on its set-point: the stand damps it by the limit, walking by 0.3.
        let (q, zeros) = ([0.5; JOINT_COUNT], [0.0; JOINT_COUNT]);
        let mut rate = [0.0; JOINT_COUNT];
        rate[2] = 1.0;
        let inputs = |standing_on_command| JointInputs {
            q_desired: &q,
            rate_desired: &zeros,
            torque_ff: &zeros,
            q: &q,
            rate: &rate,
            standing_on_command,
        };
        let (walking, standing) = (law.torques(&inputs(false)).unwrap(), law.torques(&inputs(true)).unwrap());
        assert!((walking[2] + 0.3).abs() < 1e-12 && (standing[2] + limit[2]).abs() < 1e-12, "{walking:?} {standing:?}");
        assert_eq!(walking[..2], standing[..2]);
    }

    /// `control.stand_kd_max` replaces the robot's limit, and a live change of the gains (here
    /// the law's kd down to 0.1, below both) carries through to the stand's.
    #[test]
    fn the_stand_damping_is_the_configs_when_it_gives_one() {
        let (mut config, robot) = paper();
        config.stand_kd_max = Some([0.2, 0.25, 0.5]);
        let mut law = PdLaw::new(&config, &robot, |c| c.vtc);
        assert_eq!(law.stand_gains.kd[..3], [0.2, 0.25, 0.3]);
        config.vtc.kd = [0.1; 3];
        law.configure(&config);
        assert_eq!((&law.gains.kd[..3], &law.stand_gains.kd[..3]), (&[0.1; 3][..], &[0.1; 3][..]));
    }
}
