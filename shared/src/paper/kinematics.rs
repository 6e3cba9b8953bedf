//! Leg kinematics of the paper (section 2): modified D-H forward kinematics (eq. 1–8), geometric
//! inverse kinematics (eq. 9–19) and the analytic foot Jacobian.
//!
//! Everything here is in the paper's **leg base frame {0}** (see `docs/frames.md`): origin on the
//! side-swing (abduction) axis, `x0` along the straight leg at zero angles (down when standing),
//! `y0` outward along the hip axis (the side of the L1 offset), `z0` along the side-swing axis.
//! Angles are the paper's `θ1` (side swing), `θ2` (hip), `θ3` (knee), in radians; positions in
//! metres. Mapping a leg frame to the body frame, and URDF joint angles to these, is
//! [`crate::robot`]'s job.

use nalgebra::{Matrix3, Matrix4, Vector3};
use std::fmt;

/// The paper's joint angles `[θ1 side swing, θ2 hip, θ3 knee]`, rad.
pub type JointAngles = Vector3<f64>;

/// Index of each joint within a leg.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LegJoint {
    SideSwing = 0,
    Hip = 1,
    Knee = 2,
}

impl LegJoint {
    pub const ALL: [LegJoint; 3] = [LegJoint::SideSwing, LegJoint::Hip, LegJoint::Knee];

    /// The paper's name for the joint.
    pub fn name(self) -> &'static str {
        match self {
            LegJoint::SideSwing => "side-swing",
            LegJoint::Hip => "hip",
            LegJoint::Knee => "knee",
        }
    }
}

impl fmt::Display for LegJoint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The geometry of one leg: the paper's link lengths and the offsets of legs built otherwise.
///
/// `L1` side-swing offset (along the hip axis), `L2` thigh (hip axis to knee axis), `L3` shank
/// (knee axis to foot), m. The paper's chain (Table 1) has its hip axis through the side-swing
/// axis and thigh and shank straight along `x0` at zero angles; many legs are not built so. The
/// three offsets are the general modified D-H table's: `a1`, the hip axis's distance from the
/// side-swing axis along `x1`, m; `offset2` and `offset3`, constant angles added to `θ2` and `θ3`
/// (rad) — the thigh's direction at zero angles, and the shank's relative to the thigh's, in the
/// leg plane. All three are 0 for the paper's chain. Offsets across the leg plane (along the hip
/// axis) of the hip, knee or foot all add up into `L1`. `knee` is the way the knee bends, which
/// picks one of inverse kinematics' two solutions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegLengths {
    pub l1: f64,
    pub l2: f64,
    pub l3: f64,
    pub a1: f64,
    pub offset2: f64,
    pub offset3: f64,
    pub knee: KneeBend,
}

/// Which of the two knee solutions a leg takes: the sign of the shank's angle from the thigh
/// (`θ3 + offset3`, the paper's convention). The paper's legs bend at `θ3 < 0` (−60° in its check
/// pose); HyQ's hind legs, whose knees point the other way, at `θ3 > 0`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum KneeBend {
    #[default]
    Negative,
    Positive,
}

impl LegLengths {
    /// The paper's robot: L1 = 43.9 mm, L2 = L3 = 110 mm (fixed by its FK check values).
    pub const PAPER: LegLengths = LegLengths::straight(0.0439, 0.110, 0.110);

    /// The paper's chain with these lengths, m (no offsets).
    pub const fn straight(l1: f64, l2: f64, l3: f64) -> LegLengths {
        LegLengths { l1, l2, l3, a1: 0.0, offset2: 0.0, offset3: 0.0, knee: KneeBend::Negative }
    }

    /// Whether the leg has none of the offsets (the paper's chain).
    pub fn is_straight(&self) -> bool {
        self.a1 == 0.0 && self.offset2 == 0.0 && self.offset3 == 0.0
    }

    /// Longest distance from the hip-pitch axis to the foot, m.
    pub fn max_reach(&self) -> f64 {
        self.l2 + self.l3
    }

    /// Shortest distance from the hip-pitch axis to the foot, m.
    pub fn min_reach(&self) -> f64 {
        (self.l2 - self.l3).abs()
    }
}

/// Joint position limits of one leg in the paper's angle convention, rad.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    pub lower: JointAngles,
    pub upper: JointAngles,
}

impl JointLimits {
    /// The paper's ranges (section 3.3): side swing [−45°, 90°], hip [−60°, 120°], knee [−90°, 70°].
    pub fn paper() -> Self {
        JointLimits {
            lower: Vector3::new(-45f64, -60.0, -90.0).map(f64::to_radians),
            upper: Vector3::new(90f64, 120.0, 70.0).map(f64::to_radians),
        }
    }

    /// The first joint outside its range, if any.
    pub fn violation(&self, q: &JointAngles) -> Option<LegJoint> {
        LegJoint::ALL.into_iter().find(|&j| {
            let i = j as usize;
            !(q[i] >= self.lower[i] && q[i] <= self.upper[i])
        })
    }

    /// Smallest distance of any joint to its nearest limit (negative when outside), rad, with the joint.
    pub fn margin(&self, q: &JointAngles) -> (f64, LegJoint) {
        LegJoint::ALL
            .into_iter()
            .map(|j| {
                let i = j as usize;
                ((q[i] - self.lower[i]).min(self.upper[i] - q[i]), j)
            })
            .fold((f64::INFINITY, LegJoint::SideSwing), |a, b| if b.0 < a.0 { b } else { a })
    }
}

/// One modified D-H transform, eq. (1): `RotX(α_{i−1}) · TransX(a_{i−1}) · RotZ(θ_i) · TransZ(d_i)`.
pub fn modified_dh_transform(alpha_prev: f64, a_prev: f64, d: f64, theta: f64) -> Matrix4<f64> {
    let (st, ct) = theta.sin_cos();
    let (sa, ca) = alpha_prev.sin_cos();
    Matrix4::new(
        ct,
        -st,
        0.0,
        a_prev, //
        st * ca,
        ct * ca,
        -sa,
        -d * sa, //
        st * sa,
        ct * sa,
        ca,
        d * ca, //
        0.0,
        0.0,
        0.0,
        1.0,
    )
}

/// The frames {1}..{4} of the leg in {0}, by multiplying the D-H table (Table 1, eq. 2–6).
///
/// Row i of the table: `(α_{i−1}, a_{i−1}, d_i, θ_i)` = (0, 0, 0, θ1), (−90°, a1, L1, θ2 + offset2),
/// (0, L2, 0, θ3 + offset3), (0, L3, 0, 0) — the paper's with a1 = offset2 = offset3 = 0.
/// Element `k` of the result is `⁰T_{k+1}`.
pub fn dh_chain_in_leg_frame(lengths: &LegLengths, q: &JointAngles) -> [Matrix4<f64>; 4] {
    let rows = [
        (0.0, 0.0, 0.0, q[0]),
        (-std::f64::consts::FRAC_PI_2, lengths.a1, lengths.l1, q[1] + lengths.offset2),
        (0.0, lengths.l2, 0.0, q[2] + lengths.offset3),
        (0.0, lengths.l3, 0.0, 0.0),
    ];
    let mut frames = [Matrix4::identity(); 4];
    let mut t = Matrix4::identity();
    for (k, (alpha, a, d, theta)) in rows.into_iter().enumerate() {
        t *= modified_dh_transform(alpha, a, d, theta);
        frames[k] = t;
    }
    frames
}

/// The foot in the leg plane, before the side swing: `(u, w)`, its coordinates along `x1` and
/// `z1`, and the sines and cosines of the thigh's and shank's D-H angles `θ2 + offset2` and
/// `θ2 + θ3 + offset2 + offset3`.
fn in_leg_plane(lengths: &LegLengths, q: &JointAngles) -> (f64, f64, (f64, f64), (f64, f64)) {
    let LegLengths { l2, l3, a1, offset2, offset3, .. } = *lengths;
    let (s2, c2) = (q[1] + offset2).sin_cos();
    let (s23, c23) = (q[1] + q[2] + offset2 + offset3).sin_cos();
    (a1 + l2 * c2 + l3 * c23, -l3 * s23 - l2 * s2, (s2, c2), (s23, c23))
}

/// Foot position in the leg base frame {0}, m: the closed form of eq. (8) (with the offsets of
/// [`LegLengths`], which are 0 in the paper).
pub fn foot_position_in_leg_frame(lengths: &LegLengths, q: &JointAngles) -> Vector3<f64> {
    let l1 = lengths.l1;
    let (s1, c1) = q[0].sin_cos();
    // u: the reach within the leg plane along x1; w: along z1 (= z0).
    let (u, w, _, _) = in_leg_plane(lengths, q);
    Vector3::new(c1 * u - s1 * l1, s1 * u + c1 * l1, w)
}

/// Foot Jacobian `∂p/∂q` in the leg base frame {0}, m/rad (columns: θ1, θ2, θ3).
pub fn foot_jacobian_in_leg_frame(lengths: &LegLengths, q: &JointAngles) -> Matrix3<f64> {
    let LegLengths { l1, l3, a1, .. } = *lengths;
    let (s1, c1) = q[0].sin_cos();
    let (u, w, _, (s23, c23)) = in_leg_plane(lengths, q);
    // ∂u/∂θ2 = w and ∂w/∂θ2 = −(u − a1): the foot turns about the hip axis.
    Matrix3::new(
        -s1 * u - c1 * l1,
        c1 * w,
        -c1 * l3 * s23, //
        c1 * u - s1 * l1,
        s1 * w,
        -s1 * l3 * s23, //
        0.0,
        -(u - a1),
        -l3 * c23,
    )
}

/// Why a foot target has no joint solution.
#[derive(Debug, Clone, PartialEq)]
pub enum IkError {
    /// A coordinate of the target is NaN or infinite.
    NonFinite { target: Vector3<f64> },
    /// The target lies inside the cylinder of radius L1 around the side-swing axis.
    InsideSideSwingOffset { target: Vector3<f64>, radial_distance: f64, l1: f64 },
    /// The hip-to-foot distance is outside what thigh and shank can span.
    OutOfReach { target: Vector3<f64>, distance: f64, min_reach: f64, max_reach: f64 },
    /// A solution exists but a joint is outside its range.
    JointLimit { target: Vector3<f64>, joint: LegJoint, angle: f64, lower: f64, upper: f64 },
}

fn fmt_mm(v: &Vector3<f64>) -> String {
    format!("({:.4}, {:.4}, {:.4}) mm", v.x * 1e3, v.y * 1e3, v.z * 1e3)
}

impl fmt::Display for IkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            IkError::NonFinite { target } => {
                write!(f, "foot target {:?} m is not finite", target.as_slice())
            }
            IkError::InsideSideSwingOffset { target, radial_distance, l1 } => write!(
                f,
                "foot target {} is unreachable: its distance from the side-swing axis is {:.4} mm, \
                 less than the side-swing offset L1 = {:.4} mm",
                fmt_mm(target),
                radial_distance * 1e3,
                l1 * 1e3
            ),
            IkError::OutOfReach { target, distance, min_reach, max_reach } => write!(
                f,
                "foot target {} is unreachable: hip-to-foot distance {:.4} mm is outside the leg's \
                 reach [{:.4}, {:.4}] mm",
                fmt_mm(target),
                distance * 1e3,
                min_reach * 1e3,
                max_reach * 1e3
            ),
            IkError::JointLimit { target, joint, angle, lower, upper } => write!(
                f,
                "foot target {} needs the {joint} joint at {:.4} deg, outside its limit [{:.4}, {:.4}] deg",
                fmt_mm(target),
                angle.to_degrees(),
                lower.to_degrees(),
                upper.to_degrees()
            ),
        }
    }
}

impl std::error::Error for IkError {}

/// Below this hip-to-foot distance the hip angle is undefined (foot on the hip axis), m.
const SINGULAR_REACH: f64 = 1e-9;
/// How far past ±1 a cosine may drift by rounding before the target is called unreachable.
const COS_ROUNDING: f64 = 1e-12;

/// An angle in (−π, π], rad.
pub fn wrap_angle(a: f64) -> f64 {
    let wrapped = (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    // rem_euclid maps +π to −π; keep +π so that a limit of exactly 180° is usable.
    if wrapped == -std::f64::consts::PI {
        std::f64::consts::PI
    } else {
        wrapped
    }
}

/// Geometric inverse kinematics (eq. 9–19) without joint limits: the joint angles that put the
/// foot at `target` (leg base frame {0}, m).
///
/// Branch, chosen as the paper does: the leg points along +x1 (`L_yz > 0`, foot below the hip
/// when standing) and the knee angle is non-positive, `θ3 = −arccos(·)` (eq. 19), which puts every
/// knee behind its foot — the paper's all-elbow configuration. With offsets ([`LegLengths`]) the
/// same holds of the knee's D-H angle `θ3 + offset3`, and the planar triangle is taken from the
/// hip axis, `a1` along `x1`.
pub fn inverse_kinematics_unlimited(lengths: &LegLengths, target: &Vector3<f64>) -> Result<JointAngles, IkError> {
    let LegLengths { l1, l2, l3, a1, offset2, offset3, knee } = *lengths;
    if !target.iter().all(|c| c.is_finite()) {
        return Err(IkError::NonFinite { target: *target });
    }
    let (px, py, pz) = (target.x, target.y, target.z);
    let radial_sq = px * px + py * py;
    // Eq. (9): length of the leg's projection onto the plane normal to the side-swing axis.
    let lyz_sq = radial_sq - l1 * l1;
    if lyz_sq < 0.0 {
        return Err(IkError::InsideSideSwingOffset { target: *target, radial_distance: radial_sq.sqrt(), l1 });
    }
    let lyz = lyz_sq.sqrt();
    // Eq. (10)–(12): side-swing angle.
    let theta1 = wrap_angle(py.atan2(px) - l1.atan2(lyz));
    // Eq. (13): hip-to-foot distance in the leg plane (from the hip axis, a1 along x1).
    let along = lyz - a1;
    // (lyz_sq itself when a1 = 0: the paper's eq. 13 to the last bit.)
    let distance_sq = if a1 == 0.0 { lyz_sq } else { along * along } + pz * pz;
    let distance = distance_sq.sqrt();
    let out_of_reach = || IkError::OutOfReach {
        target: *target,
        distance,
        min_reach: lengths.min_reach(),
        max_reach: lengths.max_reach(),
    };
    if distance < SINGULAR_REACH {
        return Err(out_of_reach());
    }
    // Eq. (15) and (19): RB/L3 is the cosine of the knee angle.
    let mut cos_knee = (distance_sq - l2 * l2 - l3 * l3) / (2.0 * l2 * l3);
    if cos_knee.abs() > 1.0 + COS_ROUNDING {
        return Err(out_of_reach());
    }
    cos_knee = cos_knee.clamp(-1.0, 1.0);
    let knee_dh = match knee {
        KneeBend::Negative => -cos_knee.acos(),
        KneeBend::Positive => cos_knee.acos(),
    };
    // Eq. (16)–(18): hip angle = direction of the foot in the leg plane minus the knee's share.
    let (s3, c3) = knee_dh.sin_cos();
    let hip_dh = (-pz).atan2(along) - (l3 * s3).atan2(l2 + l3 * c3);
    // knee_dh is in [−π, 0] (or [0, π]): without an offset it needs no wrapping (and wrapping
    // would change its last bit, which a 10-s trot amplifies into a different run).
    let theta3 = if offset3 == 0.0 { knee_dh } else { wrap_angle(knee_dh - offset3) };
    Ok(Vector3::new(theta1, wrap_angle(hip_dh - offset2), theta3))
}

/// Inverse kinematics within the joint limits: [`inverse_kinematics_unlimited`], then a check of
/// every joint against `limits` (the paper's convention, rad).
pub fn inverse_kinematics_in_leg_frame(
    lengths: &LegLengths,
    limits: &JointLimits,
    target: &Vector3<f64>,
) -> Result<JointAngles, IkError> {
    let mut q = inverse_kinematics_unlimited(lengths, target)?;
    // The angles come in (−π, π]; a range past ±π (Go1's thigh: −40° to 258°) holds the same pose
    // a turn away.
    for i in 0..3 {
        for turn in [-std::f64::consts::TAU, std::f64::consts::TAU] {
            if !(limits.lower[i]..=limits.upper[i]).contains(&q[i])
                && (limits.lower[i]..=limits.upper[i]).contains(&(q[i] + turn))
            {
                q[i] += turn;
            }
        }
    }
    if let Some(joint) = limits.violation(&q) {
        let i = joint as usize;
        return Err(IkError::JointLimit {
            target: *target,
            joint,
            angle: q[i],
            lower: limits.lower[i],
            upper: limits.upper[i],
        });
    }
    Ok(q)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::paper::rng::SplitMix64;

    fn deg(a: f64, b: f64, c: f64) -> JointAngles {
        Vector3::new(a, b, c).map(f64::to_radians)
    }

    #[test]
    fn paper_check_values_closed_form_and_dh_product() {
        let cases = [
            (deg(0.0, 30.0, -60.0), Vector3::new(190.5256, 43.9, 0.0)),
            (deg(45.0, 60.0, -30.0), Vector3::new(75.2099, 137.2938, -150.2628)),
        ];
        for (q, expected_mm) in cases {
            let closed = foot_position_in_leg_frame(&LegLengths::PAPER, &q) * 1e3;
            let chain = dh_chain_in_leg_frame(&LegLengths::PAPER, &q)[3];
            let product = Vector3::new(chain[(0, 3)], chain[(1, 3)], chain[(2, 3)]) * 1e3;
            for k in 0..3 {
                // The paper prints 4 decimals: agreement to its rounding (5e-5 mm) is 1e-4 mm.
                assert!((closed[k] - expected_mm[k]).abs() < 1e-4, "{closed:?} vs {expected_mm:?}");
                assert!((product[k] - closed[k]).abs() < 1e-9, "{product:?} vs {closed:?}");
            }
        }
    }

    #[test]
    fn dh_rotation_matches_eq7() {
        let q = deg(20.0, 35.0, -70.0);
        let r = dh_chain_in_leg_frame(&LegLengths::PAPER, &q)[3];
        let (s1, c1) = q[0].sin_cos();
        let (s23, c23) = (q[1] + q[2]).sin_cos();
        let eq7 = Matrix3::new(c23 * c1, -s23 * c1, -s1, c23 * s1, -s23 * s1, c1, -s23, -c23, 0.0);
        assert!((r.fixed_view::<3, 3>(0, 0) - eq7).abs().max() < 1e-12);
    }

    #[test]
    fn a_range_past_half_a_turn_takes_the_angle_a_turn_away() {
        let target = foot_position_in_leg_frame(&LegLengths::PAPER, &deg(10.0, 30.0, -60.0));
        let mut limits = JointLimits::paper();
        limits.lower.y = 200f64.to_radians();
        limits.upper.y = 400f64.to_radians();
        let q = inverse_kinematics_in_leg_frame(&LegLengths::PAPER, &limits, &target).unwrap();
        assert!((q - deg(10.0, 390.0, -60.0)).norm() < 1e-12, "{:?}", q.map(f64::to_degrees));
        limits.upper.y = 380f64.to_radians();
        assert!(matches!(
            inverse_kinematics_in_leg_frame(&LegLengths::PAPER, &limits, &target),
            Err(IkError::JointLimit { joint: LegJoint::Hip, .. })
        ));
    }

    #[test]
    fn ik_of_check_values_returns_check_angles() {
        let limits = JointLimits::paper();
        let q = inverse_kinematics_in_leg_frame(&LegLengths::PAPER, &limits, &Vector3::new(0.1905256, 0.0439, 0.0))
            .unwrap();
        assert!((q - deg(0.0, 30.0, -60.0)).abs().max() < 1e-6);
        let q = inverse_kinematics_in_leg_frame(
            &LegLengths::PAPER,
            &limits,
            &Vector3::new(0.0752099, 0.1372938, -0.1502628),
        )
        .unwrap();
        assert!((q - deg(45.0, 60.0, -30.0)).abs().max() < 1e-6);
    }

    /// Joint angles drawn within the paper's limits on the leg's IK branch (knee strictly bent, leg
    /// pointing along +x1), so that IK(FK(q)) = q is well defined.
    fn random_branch_angles(rng: &mut SplitMix64, lengths: &LegLengths, limits: &JointLimits) -> JointAngles {
        loop {
            let q = Vector3::new(
                rng.uniform(limits.lower[0], limits.upper[0]),
                rng.uniform(limits.lower[1], limits.upper[1]),
                rng.uniform(limits.lower[2], limits.upper[2]),
            );
            let (u, ..) = in_leg_plane(lengths, &q);
            let bend = match lengths.knee {
                KneeBend::Negative => -(q[2] + lengths.offset3),
                KneeBend::Positive => q[2] + lengths.offset3,
            };
            if u > 1e-3 && bend > 1f64.to_radians() {
                return q;
            }
        }
    }

    /// A leg built otherwise: hip axis 20 mm below the side-swing axis, thigh leaning forward,
    /// shank back, longer L1.
    const OFFSET: LegLengths =
        LegLengths { l1: 0.05, l2: 0.21, l3: 0.23, a1: 0.02, offset2: -0.12, offset3: 0.2, knee: KneeBend::Negative };
    /// The same leg with its knee bent the other way (HyQ's hind legs).
    const OFFSET_KNEE_POSITIVE: LegLengths = LegLengths { knee: KneeBend::Positive, ..OFFSET };

    #[test]
    fn offsets_closed_form_equals_the_dh_product_and_zero_offsets_are_the_papers() {
        let mut rng = SplitMix64::new(11);
        for _ in 0..1000 {
            let q = Vector3::from_fn(|_, _| rng.uniform(-3.0, 3.0));
            let chain = dh_chain_in_leg_frame(&OFFSET, &q)[3];
            let product = Vector3::new(chain[(0, 3)], chain[(1, 3)], chain[(2, 3)]);
            assert!((product - foot_position_in_leg_frame(&OFFSET, &q)).norm() < 1e-12);
        }
        // At zero angles: the hip axis a1 down x0, then the thigh and shank at their angles.
        let p = foot_position_in_leg_frame(&OFFSET, &Vector3::zeros());
        let expected_x = 0.02 + 0.21 * (-0.12f64).cos() + 0.23 * 0.08f64.cos();
        let expected_z = -(0.21 * (-0.12f64).sin() + 0.23 * 0.08f64.sin());
        assert!((p - Vector3::new(expected_x, 0.05, expected_z)).norm() < 1e-15, "{p:?}");
    }

    #[test]
    fn round_trip_over_100k_random_configurations() {
        for (lengths, seed) in [(LegLengths::PAPER, 2024), (OFFSET, 2025), (OFFSET_KNEE_POSITIVE, 2026)] {
            round_trip(lengths, seed);
        }
    }

    fn round_trip(lengths: LegLengths, seed: u64) {
        let limits = JointLimits::paper();
        let mut rng = SplitMix64::new(seed);
        let (mut worst_p, mut worst_q) = (0.0f64, 0.0f64);
        for _ in 0..100_000 {
            let q = random_branch_angles(&mut rng, &lengths, &limits);
            let p = foot_position_in_leg_frame(&lengths, &q);
            let q_back = inverse_kinematics_in_leg_frame(&lengths, &limits, &p).unwrap();
            let p_back = foot_position_in_leg_frame(&lengths, &q_back);
            worst_p = worst_p.max((p_back - p).norm());
            worst_q = worst_q.max((q_back - q).abs().max());
        }
        println!(
            "round trip over 100000 configurations: FK(IK(p)) worst {worst_p:.3e} m, IK(FK(q)) worst {worst_q:.3e} rad"
        );
        assert!(worst_p <= 1e-9, "FK(IK(p)) worst error {worst_p} m");
        assert!(worst_q <= 1e-7, "IK(FK(q)) worst error {worst_q} rad");
    }

    #[test]
    fn jacobian_matches_central_differences() {
        for lengths in [LegLengths::PAPER, OFFSET, OFFSET_KNEE_POSITIVE] {
            jacobian_against_differences(lengths);
        }
    }

    fn jacobian_against_differences(lengths: LegLengths) {
        let mut rng = SplitMix64::new(5);
        let limits = JointLimits::paper();
        for _ in 0..1000 {
            let q = random_branch_angles(&mut rng, &lengths, &limits);
            let j = foot_jacobian_in_leg_frame(&lengths, &q);
            let h = 1e-6;
            let mut numeric = Matrix3::zeros();
            for k in 0..3 {
                let mut dq = Vector3::zeros();
                dq[k] = h;
                let d = (foot_position_in_leg_frame(&lengths, &(q + dq))
                    - foot_position_in_leg_frame(&lengths, &(q - dq)))
                    / (2.0 * h);
                numeric.set_column(k, &d);
            }
            let relative = (j - numeric).norm() / j.norm();
            assert!(relative <= 1e-7, "relative Jacobian error {relative} at {q:?}");
        }
    }

    #[test]
    fn unreachable_targets_are_typed_errors_never_nan() {
        let lengths = LegLengths::PAPER;
        let limits = JointLimits::paper();
        let far = Vector3::new(0.3, 0.0439, 0.0);
        match inverse_kinematics_in_leg_frame(&lengths, &limits, &far) {
            Err(IkError::OutOfReach { distance, max_reach, .. }) => {
                assert!((distance - 0.3).abs() < 1e-12);
                assert!((max_reach - 0.22).abs() < 1e-12);
            }
            other => panic!("expected OutOfReach, got {other:?}"),
        }
        let inside = Vector3::new(0.01, 0.01, 0.1);
        assert!(matches!(
            inverse_kinematics_in_leg_frame(&lengths, &limits, &inside),
            Err(IkError::InsideSideSwingOffset { .. })
        ));
        let nan = Vector3::new(f64::NAN, 0.0, 0.0);
        assert!(matches!(inverse_kinematics_in_leg_frame(&lengths, &limits, &nan), Err(IkError::NonFinite { .. })));
        // Reachable, but only with the hip at -70°, past its -60° limit (a unique solution:
        // the leg still points along +x1, so no other branch could serve).
        let q = deg(0.0, -70.0, -20.0);
        let p = foot_position_in_leg_frame(&lengths, &q);
        match inverse_kinematics_in_leg_frame(&lengths, &limits, &p) {
            Err(e @ IkError::JointLimit { joint: LegJoint::Hip, .. }) => {
                let text = e.to_string();
                assert!(text.contains("hip joint at -70.0000 deg") && text.contains("[-60.0000, 120.0000]"), "{text}");
            }
            other => panic!("expected a hip JointLimit, got {other:?}"),
        }
    }

    #[test]
    fn error_messages_name_target_and_reach() {
        let e = inverse_kinematics_unlimited(&LegLengths::PAPER, &Vector3::new(0.3, 0.0439, 0.0)).unwrap_err();
        let text = e.to_string();
        assert!(text.contains("300.0000") && text.contains("220.0000"), "{text}");
    }

    #[test]
    fn limits_margin_and_violation() {
        let limits = JointLimits::paper();
        let q = deg(0.0, 30.0, -60.0);
        let (margin, joint) = limits.margin(&q);
        assert!((margin - 30f64.to_radians()).abs() < 1e-12);
        assert_eq!(joint, LegJoint::Knee);
        assert_eq!(limits.violation(&deg(0.0, 30.0, -95.0)), Some(LegJoint::Knee));
        assert_eq!(limits.violation(&deg(0.0, f64::NAN, 0.0)), Some(LegJoint::Hip));
    }
}
