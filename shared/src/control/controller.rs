//! The controller's step: the run's control law (VTC's eq. 32–34, or another of
//! [`crate::control::laws`]) on one sensor sample and one set-point, with
//! the safe damping torque whenever an input is not finite, and the set-point's blend back in
//! after an outage.

use crate::control::laws::{ControlLaw, JointInputs};
use crate::paper::kinematics::{
    foot_jacobian_in_leg_frame, foot_position_in_leg_frame, inverse_kinematics_in_leg_frame, JointAngles,
};
use crate::paper::vtc::{safe_damping_torque, JOINT_COUNT};
use crate::robot::{LegModel, RobotModel};
use nalgebra::Vector3;

/// The tracking law and the safe mode.
#[derive(Debug)]
pub struct Controller {
    pub law: Box<dyn ControlLaw>,
    /// |τ| limit of the safe torque, N·m (the URDF's effort).
    pub effort_limit: [f64; JOINT_COUNT],
    /// N·m·s/rad per joint.
    pub safe_kd: [f64; JOINT_COUNT],
    /// Ticks answered with the safe torque because an input was not finite.
    pub non_finite_ticks: u64,
}

impl Controller {
    pub fn new(law: Box<dyn ControlLaw>, effort_limit: [f64; JOINT_COUNT], safe_kd: [f64; JOINT_COUNT]) -> Self {
        Controller { law, effort_limit, safe_kd, non_finite_ticks: 0 }
    }

    /// Torques (N·m, URDF convention) for measured `q`, `rate`, set-points `q_d`, `rate_d` and
    /// the stance-load feed-forward `torque_ff`, and whether they are the safe damping torque (an
    /// input was not finite).
    pub fn step(&mut self, inputs: &JointInputs) -> ([f64; JOINT_COUNT], bool) {
        match self.law.torques(inputs) {
            Ok(tau) => (tau, false),
            Err(_) => {
                self.non_finite_ticks += 1;
                (self.safe_torque(inputs.rate), true)
            }
        }
    }

    /// The safe damping torque for measured rates.
    pub fn safe_torque(&self, rate: &[f64; JOINT_COUNT]) -> [f64; JOINT_COUNT] {
        safe_damping_torque(&self.safe_kd, &self.effort_limit, rate)
    }
}

/// Brings the tracking law back in gently after an outage.
///
/// After [`crate::control::recovery::RESTART_AFTER_TICKS`] ticks or more without tracking (safe damping, a
/// dead or paused controller, or one that joins a run under way) the joints are wherever the
/// damping let the body sag, centimetres from the stand the planner asks for; the PD law on that
/// error throws the robot into the air. So the set-point is blended in from where the legs are, over `T` s: each foot
/// moves in its leg frame on the straight line from its measured position `p₀ = FK(q₀)` to the
/// planned one `p_d = FK(q_d)`, `p = p₀ + (p_d − p₀)·b(τ)`, `τ = (t − t₀)/T`, `b` the quintic
/// blend (zero rate and acceleration at both ends), and `q' = IK(p)`, `q̇' = J(q')⁻¹·ṗ`. A straight
/// line keeps planted feet on the ground; blending the joint angles themselves swings the feet on
/// arcs, and lifted the front feet off the ground in tests. A leg whose line IK cannot follow (or
/// whose measured angles are not on IK's knee branch) blends its joint angles instead. Shorter
/// blips go on unblended, and a blend under way goes on through them (its time keeps running).
#[derive(Debug, Clone)]
pub struct RecoveryBlend {
    duration: f64,
    /// The newest tick this controller tracked (answered with the tracking law).
    last_tracked: Option<u64>,
    /// The previous tracking tick was in an outage (a blend then starts from the legs anew each
    /// tick, until the drives take commands again; counted once).
    in_outage: bool,
    /// The blend under way: measured angles (URDF convention) and time at its start.
    from: Option<([f64; JOINT_COUNT], f64)>,
    /// Blends started.
    pub blends: u64,
}

impl RecoveryBlend {
    /// `duration`, s: 0 turns blending off.
    pub fn new(duration: f64) -> Self {
        RecoveryBlend { duration, last_tracked: None, in_outage: false, from: None, blends: 0 }
    }

    /// Whether a blend is under way.
    pub fn blending(&self) -> bool {
        self.from.is_some()
    }

    /// A tracking tick at `t` (s) for `tick`: the set-point (URDF convention, rad and rad/s) to
    /// track, given the planner's `setpoint` (angles, rates), the measured `q` and the drives'
    /// report of how many steps they have been damping on their own
    /// ([`crate::data::messages::Sensors::drives_damping_ticks`]).
    pub fn apply(
        &mut self,
        robot: &RobotModel,
        tick: u64,
        t: f64,
        drives_damping_ticks: u32,
        setpoint: ([f64; JOINT_COUNT], [f64; JOINT_COUNT]),
        q: &[f64; JOINT_COUNT],
    ) -> ([f64; JOINT_COUNT], [f64; JOINT_COUNT]) {
        let (q_desired, rate_desired) = (&setpoint.0, &setpoint.1);
        // Judged by the ticks and by what the drives applied, not by how this controller
        // answered: a controller that was dead, paused or descheduled did not answer the ticks it
        // missed, a restarted one may answer its first ticks in safe mode before its first
        // set-point arrives, and commands that reach the drives too late are not applied at all
        // (the drives damp while the controller believes it tracks).
        let untracked = match self.last_tracked {
            Some(last) => tick.saturating_sub(last + 1) >= crate::control::recovery::RESTART_AFTER_TICKS,
            None => tick > 0,
        };
        let outage = untracked || u64::from(drives_damping_ticks) >= crate::control::recovery::RESTART_AFTER_TICKS;
        self.last_tracked = Some(self.last_tracked.map_or(tick, |last| last.max(tick)));
        if self.duration > 0.0 && outage && q.iter().all(|v| v.is_finite()) {
            if !self.in_outage {
                self.blends += 1;
            }
            self.from = Some((*q, t));
        }
        self.in_outage = outage;
        let Some((from, start)) = self.from else { return (*q_desired, *rate_desired) };
        let tau = (t - start) / self.duration;
        if tau >= 1.0 {
            self.from = None;
            return (*q_desired, *rate_desired);
        }
        let (b, db, _) = crate::paper::trajectory::quintic_blend(tau.max(0.0));
        let db_dt = db / self.duration;
        let (mut q_out, mut rate_out) = ([0.0; JOINT_COUNT], [0.0; JOINT_COUNT]);
        for (i, leg) in robot.legs.iter().enumerate() {
            let pick = |a: &[f64; JOINT_COUNT]| Vector3::new(a[3 * i], a[3 * i + 1], a[3 * i + 2]);
            let (q0, qd, rd) = (pick(&from), pick(q_desired), pick(rate_desired));
            let (q_leg, rate_leg) = foot_line_blend(leg, &q0, &qd, &rd, b, db_dt)
                .unwrap_or_else(|| (q0 + (qd - q0) * b, rd * b + (qd - q0) * db_dt));
            for k in 0..3 {
                q_out[3 * i + k] = q_leg[k];
                rate_out[3 * i + k] = rate_leg[k];
            }
        }
        (q_out, rate_out)
    }
}

/// One leg of [`RecoveryBlend`] on its straight foot line (URDF angles in and out) with blend
/// value `b` and its time derivative `db_dt` (1/s); `None` when IK cannot follow it.
///
/// (Tried and dropped: rising first over the planted feet and re-centring after, the vertical
/// part over the first 60 % of the time: the faster rise overshot by 10 mm and, after one deep
/// sag, the robot fell. One straight line over the whole time did better.)
fn foot_line_blend(
    leg: &LegModel,
    q0: &JointAngles,
    qd: &JointAngles,
    rd: &JointAngles,
    b: f64,
    db_dt: f64,
) -> Option<(JointAngles, JointAngles)> {
    let (q0p, qdp, rdp) = (leg.paper_from_urdf(q0), leg.paper_from_urdf(qd), leg.paper_from_urdf(rd));
    let ik = |p: &Vector3<f64>| inverse_kinematics_in_leg_frame(&leg.lengths, &leg.limits, p).ok();
    let p0 = foot_position_in_leg_frame(&leg.lengths, &q0p);
    let pd = foot_position_in_leg_frame(&leg.lengths, &qdp);
    // Both ends must be IK's own solutions, or the line would start or end with a jump.
    if (ik(&p0)? - q0p).amax() > 1e-6 || (ik(&pd)? - qdp).amax() > 1e-6 {
        return None;
    }
    let p = p0 + (pd - p0) * b;
    let q = ik(&p)?;
    let p_rate = foot_jacobian_in_leg_frame(&leg.lengths, &qdp) * rdp * b + (pd - p0) * db_dt;
    let rate = foot_jacobian_in_leg_frame(&leg.lengths, &q).try_inverse()? * p_rate;
    Some((leg.urdf_from_paper(&q), leg.urdf_from_paper(&rate)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_measurement_gives_safe_finite_torque_and_is_counted() {
        let gains = crate::config::JointGains { kp: [10.0; 3], kd: [0.1; 3] };
        let mut config = crate::config::Config::load(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/quadvtc.toml"),
        )
        .unwrap();
        config.vtc = gains;
        let law = crate::control::laws::pd::PdLaw::new(&config, &config.load_robot().unwrap(), |c| c.vtc);
        let mut c = Controller::new(Box::new(law), [2.4; 12], [0.2; 12]);
        let mut q = [0.0; 12];
        q[2] = f64::NAN;
        let (rate, zeros, q_d) = ([1.0; 12], [0.0; 12], [0.1; 12]);
        let nan_in = JointInputs {
            q_desired: &q_d,
            rate_desired: &zeros,
            torque_ff: &zeros,
            q: &q,
            rate: &rate,
            standing_on_command: false,
        };
        let (tau, safe) = c.step(&nan_in);
        assert!(safe);
        assert!(tau.iter().all(|t| (*t + 0.2).abs() < 1e-12));
        assert_eq!(c.non_finite_ticks, 1);
        let fine = JointInputs {
            q_desired: &q_d,
            rate_desired: &zeros,
            torque_ff: &zeros,
            q: &zeros,
            rate: &zeros,
            standing_on_command: false,
        };
        let (tau, safe) = c.step(&fine);
        assert!(!safe);
        assert!((tau[0] - 1.0).abs() < 1e-12);
    }

    const N: u64 = crate::control::recovery::RESTART_AFTER_TICKS;

    fn robot() -> RobotModel {
        RobotModel::from_urdf_file(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/quadvtc.urdf"))
            .unwrap()
    }

    /// URDF joint angles of a level stand at `height` (m over the foot centres), the feet
    /// `forward` m ahead of their nominal points.
    fn stand_over(robot: &RobotModel, height: f64, forward: f64) -> [f64; 12] {
        let stance = crate::paper::posture::NominalStance::below_hips(robot, height);
        let feet = stance.feet.map(|f| f + Vector3::new(forward, 0.0, 0.0));
        let q = crate::paper::posture::joint_targets(robot, height, &nalgebra::Rotation3::identity(), &feet).unwrap();
        std::array::from_fn(|j| robot.legs[j / 3].urdf_from_paper(&q[j / 3])[j % 3])
    }

    fn stand(robot: &RobotModel, height: f64) -> [f64; 12] {
        stand_over(robot, height, 0.0)
    }

    /// Foot position in the body frame.
    fn foot(robot: &RobotModel, q: &[f64; 12], leg: usize) -> Vector3<f64> {
        let l = &robot.legs[leg];
        l.foot_position_in_body(&l.paper_from_urdf(&Vector3::new(q[3 * leg], q[3 * leg + 1], q[3 * leg + 2])))
    }

    #[test]
    fn after_an_outage_the_feet_move_on_straight_lines_from_where_they_are() {
        let robot = robot();
        let duration = 0.5;
        let (q_d, rate_d) = (stand(&robot, 0.19), [0.0; 12]);
        // Sagged 3 cm and slid 2 cm back over its feet.
        let sagged = stand_over(&robot, 0.16, 0.02);
        let mut blend = RecoveryBlend::new(duration);
        assert_eq!(
            blend.apply(&robot, 0, 0.0, 0, (q_d, rate_d), &q_d),
            (q_d, rate_d),
            "a run from the start tracks at once"
        );
        // N ticks untracked (1 ..= N), then tracking again.
        let t0 = 1.0;
        let (q, rate) = blend.apply(&robot, N + 1, t0, 0, (q_d, rate_d), &sagged);
        assert!(q.iter().zip(&sagged).all(|(a, b)| (a - b).abs() < 1e-9), "starts where the joints are");
        assert!(rate.iter().all(|r| r.abs() < 1e-12), "at rest");
        assert!(blend.blending() && blend.blends == 1);
        let at = |blend: &mut RecoveryBlend, tau: f64| {
            blend.apply(&robot, N + 2, t0 + tau * duration, 0, (q_d, rate_d), &sagged)
        };
        // Every foot on the straight line from where it was to where it is planned, at b(τ).
        for tau in [0.25, 0.5, 0.75] {
            let (b, _, _) = crate::paper::trajectory::quintic_blend(tau);
            let q = at(&mut blend, tau).0;
            for leg in 0..4 {
                let (p0, pd, p) = (foot(&robot, &sagged, leg), foot(&robot, &q_d, leg), foot(&robot, &q, leg));
                assert!((p - (p0 + (pd - p0) * b)).norm() < 1e-9, "leg {leg} at {tau}: {p}");
            }
            // The rate is the derivative of the angle (central differences 10 µs apart).
            let (_, rate) = at(&mut blend, tau);
            let h = 1e-5 / duration;
            let (after, before) = (at(&mut blend, tau + h).0, at(&mut blend, tau - h).0);
            for j in 0..12 {
                let numeric = (after[j] - before[j]) / (2.0 * h * duration);
                assert!((numeric - rate[j]).abs() < 1e-6, "tau {tau}, joint {j}: {} against {numeric}", rate[j]);
            }
            assert!(rate.iter().any(|r| r.abs() > 0.02), "{rate:?}");
        }
        // At the blend time the set-point itself, and after it the set-point untouched.
        let (q_end, rate_end) = blend.apply(&robot, N + 4, t0 + duration, 0, (q_d, rate_d), &sagged);
        assert!(q_end.iter().zip(&q_d).all(|(a, b)| (a - b).abs() < 1e-9) && rate_end.iter().all(|r| r.abs() < 1e-9));
        assert_eq!(blend.apply(&robot, N + 5, t0 + duration + 1e-3, 0, (q_d, rate_d), &sagged), (q_d, rate_d));
        assert!(!blend.blending());
    }

    #[test]
    fn a_leg_off_the_ik_branch_blends_its_joint_angles() {
        let robot = robot();
        let q_d = stand(&robot, 0.19);
        let mut odd = q_d;
        odd[2] = -odd[2]; // lf knee bent the other way: IK would not return it
        let mut blend = RecoveryBlend::new(0.4);
        let (q, _) = blend.apply(&robot, 1000, 1.0, 0, (q_d, [0.0; 12]), &odd);
        assert!((q[2] - odd[2]).abs() < 1e-12);
        let (q_mid, _) = blend.apply(&robot, 1001, 1.2, 0, (q_d, [0.0; 12]), &odd);
        assert!((q_mid[2] - (odd[2] + q_d[2]) / 2.0).abs() < 1e-12, "the lf knee half-way in angle");
    }

    #[test]
    fn a_blip_of_safe_mode_is_not_blended_and_a_late_joiner_is() {
        let robot = robot();
        let (q_d, sagged) = (stand(&robot, 0.19), stand(&robot, 0.17));
        let mut blend = RecoveryBlend::new(0.4);
        blend.apply(&robot, 0, 0.0, 0, (q_d, [0.0; 12]), &q_d);
        // N − 1 ticks untracked (1 .. N − 1).
        assert_eq!(blend.apply(&robot, N, 0.05, 0, (q_d, [0.1; 12]), &sagged), (q_d, [0.1; 12]));
        assert_eq!(blend.blends, 0);
        // A blip in the middle of a blend does not end it (that once threw the robot up: the
        // whole stand at once, after a 3-tick deadline miss).
        let mut long = RecoveryBlend::new(0.4);
        long.apply(&robot, 0, 0.0, 0, (q_d, [0.0; 12]), &q_d);
        long.apply(&robot, 1000, 1.0, 0, (q_d, [0.0; 12]), &sagged);
        for tick in 1001..1200 {
            long.apply(&robot, tick, tick as f64 * 1e-3, 0, (q_d, [0.0; 12]), &sagged);
        }
        // Ticks 1200 ..= 1202 untracked.
        let (q_mid, _) = long.apply(&robot, 1203, 1.203, 0, (q_d, [0.0; 12]), &sagged);
        assert!(long.blending() && long.blends == 1);
        assert!((q_mid[2] - q_d[2]).abs() > 1e-3 && (q_mid[2] - sagged[2]).abs() > 1e-3, "still half-way");
        let close = |a: &[f64; 12], b: &[f64; 12]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9);
        let mut joiner = RecoveryBlend::new(0.4);
        assert!(
            close(&joiner.apply(&robot, 4000, 4.0, 0, (q_d, [0.0; 12]), &sagged).0, &sagged),
            "a restarted controller"
        );
        // A restarted controller whose first ticks went to safe mode (its first set-point came
        // late, on a loaded machine) still blends.
        let mut late_setpoint = RecoveryBlend::new(0.4);
        assert!(
            close(&late_setpoint.apply(&robot, 4003, 4.003, 0, (q_d, [0.0; 12]), &sagged).0, &sagged),
            "safe ticks 4000 ..= 4002 before it"
        );
        assert_eq!(late_setpoint.blends, 1);
        // A paused controller answers nothing while paused: the ticks it missed count.
        let mut paused = RecoveryBlend::new(0.4);
        paused.apply(&robot, 0, 0.0, 0, (q_d, [0.0; 12]), &q_d);
        paused.apply(&robot, 1999, 1.999, 0, (q_d, [0.0; 12]), &q_d);
        assert!(close(&paused.apply(&robot, 2300, 2.3, 0, (q_d, [0.0; 12]), &sagged).0, &sagged), "300 ms paused");
        assert_eq!(paused.blends, 1);
        // The drives damped on their own for 330 ticks while this controller, starved, answered
        // every tick too late (it believed it was tracking): when they take commands again the
        // blend starts from where the legs sagged to, not from where the previous blend began.
        let deeper = stand(&robot, 0.16);
        let mut starved = RecoveryBlend::new(0.5);
        starved.apply(&robot, 2064, 2.064, 0, (q_d, [0.0; 12]), &sagged);
        assert_eq!(starved.blends, 1, "the restart");
        for tick in 2065u64..2465 {
            let damping = tick.saturating_sub(2135) as u32;
            starved.apply(&robot, tick, tick as f64 * 1e-3, damping, (q_d, [0.0; 12]), &deeper);
        }
        assert_eq!(starved.blends, 2, "one more blend for the drives' outage, however long");
        // One tick into the blend that began at the outage's last tick, from the legs then.
        let (q_back, _) = starved.apply(&robot, 2465, 2.465, 0, (q_d, [0.0; 12]), &deeper);
        assert!(q_back.iter().zip(&deeper).all(|(a, b)| (a - b).abs() < 1e-6), "from where the legs are: {q_back:?}");
        assert!(starved.blending() && starved.blends == 2);
        let mut off = RecoveryBlend::new(0.0);
        assert_eq!(off.apply(&robot, 4000, 4.0, 0, (q_d, [0.0; 12]), &sagged).0, q_d);
        let mut nan = RecoveryBlend::new(0.4);
        assert_eq!(
            nan.apply(&robot, 4000, 4.0, 0, (q_d, [0.0; 12]), &[f64::NAN; 12]).0,
            q_d,
            "no blend from a bad reading"
        );
    }
}
