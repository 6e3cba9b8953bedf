//! The range of each leg joint that the feasibility checks use (inverse kinematics, the Monte
//! Carlo workspace, the planner's clamps): the URDF's `<limit lower upper>`; for a `continuous`
//! joint, which has none, a default for the joint's role; or `robot.joint_limits_deg` of the
//! config, which overrides either. The physics never limits a leg joint's position, so a range
//! only bounds what the controller asks for.

use super::LegModel;
use crate::paper::kinematics::{JointLimits, KneeBend, LegLengths};

/// Where a joint's range in [`LegModel::limits`] comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RangeSource {
    /// The URDF's `<limit lower upper>`.
    Urdf,
    /// A continuous joint: [`role_default`].
    RoleDefault,
    /// `robot.joint_limits_deg` of the config.
    Config,
}

/// How far a continuous knee may bend: the shank's angle from the thigh's line, rad (20° short
/// of folding the shank onto the thigh).
pub const KNEE_FOLD: f64 = 160.0 * std::f64::consts::PI / 180.0;

/// The range of joint `k` (0 side swing, 1 hip, 2 knee) of a continuous joint, in the paper's
/// convention, rad. Side swing and hip take the paper's ranges (section 3.3: [−45°, 90°], and
/// [−60°, 120°] of the thigh from the leg frame's x0, down in the body). The knee bends to one side
/// only, from straight to [`KNEE_FOLD`], to the side of `lengths.knee`: a range on both sides
/// would let the inverse kinematics' other solution pass as reachable.
pub fn role_default(k: usize, lengths: &LegLengths) -> (f64, f64) {
    let paper = JointLimits::paper();
    match k {
        0 => (paper.lower[0], paper.upper[0]),
        1 => (paper.lower[1] - lengths.offset2, paper.upper[1] - lengths.offset2),
        _ => match lengths.knee {
            // `0.0 - offset3`, not `-offset3`: a straight knee is 0°, not −0°, where it is printed.
            KneeBend::Negative => (-KNEE_FOLD - lengths.offset3, 0.0 - lengths.offset3),
            KneeBend::Positive => (0.0 - lengths.offset3, KNEE_FOLD - lengths.offset3),
        },
    }
}

/// The knee solution a knee's range in the paper's convention allows: the paper's (negative)
/// unless the whole range bends the shank to the positive side (HyQ's hind legs).
pub fn knee_bend_of(limits: &JointLimits, lengths: &LegLengths) -> KneeBend {
    if limits.lower[2] + lengths.offset3 > 0.0 {
        KneeBend::Positive
    } else {
        KneeBend::Negative
    }
}

impl LegModel {
    /// Set joint `k`'s range from URDF angles `lower < upper` (rad). A knee's bend follows its
    /// new range.
    pub fn set_urdf_range(&mut self, k: usize, lower: f64, upper: f64, source: RangeSource) {
        let (lo, hi) = if self.joint_sign[k] > 0.0 { (lower, upper) } else { (-upper, -lower) };
        self.limits.lower[k] = lo;
        self.limits.upper[k] = hi;
        self.range_source[k] = source;
        if k == 2 {
            self.lengths.knee = knee_bend_of(&self.limits, &self.lengths);
        }
    }

    /// Give every continuous joint that nothing else set its role's range.
    pub fn apply_role_defaults(&mut self) {
        for k in 0..3 {
            if self.range_source[k] == RangeSource::RoleDefault {
                let (lo, hi) = role_default(k, &self.lengths);
                self.limits.lower[k] = lo;
                self.limits.upper[k] = hi;
            }
        }
    }

    /// Choose the knee's solution; a continuous knee's default range moves to that side.
    pub fn set_knee_bend(&mut self, bend: KneeBend) {
        self.lengths.knee = bend;
        self.apply_role_defaults();
    }

    /// Joint `k`'s range in the URDF's angle, rad.
    pub fn urdf_range(&self, k: usize) -> (f64, f64) {
        let (lo, hi) = (self.limits.lower[k], self.limits.upper[k]);
        if self.joint_sign[k] > 0.0 {
            (lo, hi)
        } else {
            (0.0 - hi, 0.0 - lo)
        }
    }

    /// The joints whose URDF type is `continuous`: index, and the range used for them in the
    /// URDF's angle, rad.
    pub fn unlimited_joints(&self) -> Vec<(usize, f64, f64)> {
        (0..3)
            .filter(|&k| self.continuous[k])
            .map(|k| {
                let (lo, hi) = self.urdf_range(k);
                (k, lo, hi)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_continuous_knee_bends_one_way_from_straight() {
        let mut lengths = LegLengths::straight(0.04, 0.2, 0.2);
        lengths.offset3 = 0.1;
        let (lo, hi) = role_default(2, &lengths);
        assert!((lo + lengths.offset3 + KNEE_FOLD).abs() < 1e-15 && (hi + lengths.offset3).abs() < 1e-15);
        lengths.knee = KneeBend::Positive;
        let (lo, hi) = role_default(2, &lengths);
        assert!((lo + lengths.offset3).abs() < 1e-15 && (hi + lengths.offset3 - KNEE_FOLD).abs() < 1e-15);
        let paper = JointLimits::paper();
        assert_eq!(role_default(1, &lengths), (paper.lower.y, paper.upper.y));
    }

    #[test]
    fn the_bend_follows_the_range() {
        let lengths = LegLengths::straight(0.04, 0.2, 0.2);
        let mut limits = JointLimits::paper();
        assert_eq!(knee_bend_of(&limits, &lengths), KneeBend::Negative);
        limits.lower.z = 0.3;
        limits.upper.z = 2.4;
        assert_eq!(knee_bend_of(&limits, &lengths), KneeBend::Positive);
    }
}
