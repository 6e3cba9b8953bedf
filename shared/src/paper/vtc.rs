//! Virtual torque control (paper section 4.2, eq. 32–34): a per-joint PD law on the joint errors,
//!
//! ```text
//! ΔQ = Q_d − Q_t,   ΔQ̇ = Q̇_d − Q̇_t,   τ = K_p·ΔQ + K_d·ΔQ̇
//! ```
//!
//! with one gain pair per joint, saturated at the joint's effort limit. Angles are in the URDF's
//! joint convention here (what encoders read and motors take), rad and rad/s; torques N·m.

use std::fmt;

/// Number of actuated joints: 4 legs × (side swing, hip, knee), leg-major in `LegId` order.
pub const JOINT_COUNT: usize = 12;

/// PD gains and torque limits of all twelve joints.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VtcGains {
    /// K_p, N·m/rad.
    pub kp: [f64; JOINT_COUNT],
    /// K_d, N·m·s/rad.
    pub kd: [f64; JOINT_COUNT],
    /// |τ| limit, N·m (the URDF's effort).
    pub effort_limit: [f64; JOINT_COUNT],
}

impl VtcGains {
    /// The same (side swing, hip, knee) gains on every leg.
    pub fn per_joint_kind(kp: [f64; 3], kd: [f64; 3], effort_limit: [f64; JOINT_COUNT]) -> Self {
        VtcGains { kp: std::array::from_fn(|i| kp[i % 3]), kd: std::array::from_fn(|i| kd[i % 3]), effort_limit }
    }
}

/// Which input of the law a bad value came in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VtcSignal {
    DesiredAngle,
    DesiredRate,
    MeasuredAngle,
    MeasuredRate,
    FeedForward,
    Gain,
}

impl VtcSignal {
    fn name(self) -> &'static str {
        match self {
            VtcSignal::DesiredAngle => "desired angle q_d",
            VtcSignal::DesiredRate => "desired rate q̇_d",
            VtcSignal::MeasuredAngle => "measured angle q",
            VtcSignal::MeasuredRate => "measured rate q̇",
            VtcSignal::FeedForward => "feed-forward torque τ_ff",
            VtcSignal::Gain => "gain",
        }
    }
}

/// A NaN or infinite input: the caller must fall back to a safe torque (see [`safe_damping_torque`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NonFiniteInput {
    pub signal: VtcSignal,
    pub joint: usize,
    pub value: f64,
}

impl fmt::Display for NonFiniteInput {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "VTC input {} of joint {} is {} (not finite)", self.signal.name(), self.joint, self.value)
    }
}

impl std::error::Error for NonFiniteInput {}

fn check(values: &[f64; JOINT_COUNT], signal: VtcSignal) -> Result<(), NonFiniteInput> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(joint) => Err(NonFiniteInput { signal, joint, value: values[joint] }),
        None => Ok(()),
    }
}

/// Eq. 34 for every joint plus the stance-load feed-forward, saturated:
/// `τ_i = clamp(K_p,i·(q_d,i − q_i) + K_d,i·(q̇_d,i − q̇_i) + τ_ff,i, ±τ_max,i)` (`τ_ff` = 0 is
/// the paper's law; see [`crate::control::stance_load`]).
///
/// The result is always finite: any non-finite input is refused before it can reach a torque.
pub fn virtual_torque(
    gains: &VtcGains,
    q_desired: &[f64; JOINT_COUNT],
    rate_desired: &[f64; JOINT_COUNT],
    torque_ff: &[f64; JOINT_COUNT],
    q_measured: &[f64; JOINT_COUNT],
    rate_measured: &[f64; JOINT_COUNT],
) -> Result<[f64; JOINT_COUNT], NonFiniteInput> {
    check(q_desired, VtcSignal::DesiredAngle)?;
    check(rate_desired, VtcSignal::DesiredRate)?;
    check(torque_ff, VtcSignal::FeedForward)?;
    check(q_measured, VtcSignal::MeasuredAngle)?;
    check(rate_measured, VtcSignal::MeasuredRate)?;
    check(&gains.kp, VtcSignal::Gain)?;
    check(&gains.kd, VtcSignal::Gain)?;
    Ok(std::array::from_fn(|i| {
        let tau = gains.kp[i] * (q_desired[i] - q_measured[i])
            + gains.kd[i] * (rate_desired[i] - rate_measured[i])
            + torque_ff[i];
        tau.clamp(-gains.effort_limit[i], gains.effort_limit[i])
    }))
}

/// The safe torque: pure damping `τ = −K_d·q̇`, saturated; a joint whose rate is not finite gets 0.
pub fn safe_damping_torque(
    kd: &[f64; JOINT_COUNT],
    effort_limit: &[f64; JOINT_COUNT],
    rate_measured: &[f64; JOINT_COUNT],
) -> [f64; JOINT_COUNT] {
    std::array::from_fn(|i| {
        let tau = -kd[i] * rate_measured[i];
        if tau.is_finite() {
            tau.clamp(-effort_limit[i], effort_limit[i])
        } else {
            0.0
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gains() -> VtcGains {
        VtcGains::per_joint_kind([10.0, 20.0, 30.0], [0.1, 0.2, 0.3], [2.4; JOINT_COUNT])
    }

    #[test]
    fn pd_law_per_joint() {
        let g = gains();
        let q_d = std::array::from_fn(|i| 0.01 * i as f64);
        let rate_d = [0.5; JOINT_COUNT];
        let q = [0.0; JOINT_COUNT];
        let rate = [0.25; JOINT_COUNT];
        let tau = virtual_torque(&g, &q_d, &rate_d, &[0.0; JOINT_COUNT], &q, &rate).unwrap();
        for (i, t) in tau.iter().enumerate() {
            let expected = g.kp[i] * 0.01 * i as f64 + g.kd[i] * 0.25;
            assert!((t - expected.min(2.4)).abs() < 1e-15, "joint {i}: {t} vs {expected}");
        }
        // Gains differ by joint kind: hip twice side swing, knee three times.
        assert!((tau[4] - (20.0 * 0.04 + 0.2 * 0.25)).abs() < 1e-15);
    }

    #[test]
    fn saturates_at_the_effort_limit_both_ways() {
        let g = gains();
        let big = [1.0; JOINT_COUNT];
        let zero = [0.0; JOINT_COUNT];
        let tau = virtual_torque(&g, &big, &zero, &zero, &zero, &zero).unwrap();
        assert!(tau.iter().all(|&t| t == 2.4));
        let tau = virtual_torque(&g, &zero, &zero, &zero, &big, &zero).unwrap();
        assert!(tau.iter().all(|&t| t == -2.4));
    }

    #[test]
    fn non_finite_inputs_are_refused_not_propagated() {
        let g = gains();
        let zero = [0.0; JOINT_COUNT];
        let mut bad = zero;
        bad[7] = f64::NAN;
        let e = virtual_torque(&g, &zero, &zero, &zero, &bad, &zero).unwrap_err();
        assert_eq!((e.signal, e.joint), (VtcSignal::MeasuredAngle, 7));
        bad[7] = f64::INFINITY;
        let e = virtual_torque(&g, &zero, &bad, &zero, &zero, &zero).unwrap_err();
        assert_eq!((e.signal, e.joint), (VtcSignal::DesiredRate, 7));
        assert!(e.to_string().contains("joint 7"));
        let mut bad_gains = g;
        bad_gains.kp[0] = f64::NAN;
        assert_eq!(virtual_torque(&bad_gains, &zero, &zero, &zero, &zero, &zero).unwrap_err().signal, VtcSignal::Gain);
    }

    #[test]
    fn safe_damping_opposes_motion_and_survives_nan() {
        let g = gains();
        let mut rate = [1.0; JOINT_COUNT];
        rate[3] = f64::NAN;
        rate[4] = -100.0;
        let tau = safe_damping_torque(&g.kd, &g.effort_limit, &rate);
        assert_eq!(tau[0], -0.1);
        assert_eq!(tau[3], 0.0);
        assert_eq!(tau[4], 2.4);
        assert!(tau.iter().all(|t| t.is_finite()));
    }
}
