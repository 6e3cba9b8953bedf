//! The Monte Carlo leg workspace (paper section 3.3) and the feasibility of a gait within it.
//!
//! The workspace is sampled in a leg's base frame {0} (m) by drawing each joint uniformly over its
//! range — the paper's ranges are side swing [−45°, 90°], hip [−60°, 120°], knee [−90°, 70°]; ours
//! come from the URDF limits — and applying the forward kinematics.

use crate::paper::kinematics::{foot_position_in_leg_frame, IkError, JointAngles, JointLimits, LegJoint, LegLengths};
use crate::paper::posture::NominalStance;
use crate::paper::rng::SplitMix64;
use crate::paper::trajectory::GaitSchedule;
use crate::robot::{LegId, RobotModel};
use nalgebra::Vector3;
use std::fmt;

/// `n` foot positions in {0} (m) for joint angles drawn uniformly within `limits`; the same seed
/// gives the same points.
pub fn sample_workspace(lengths: &LegLengths, limits: &JointLimits, n: usize, seed: u64) -> Vec<Vector3<f64>> {
    let mut rng = SplitMix64::new(seed);
    (0..n)
        .map(|_| {
            let q = JointAngles::from_fn(|i, _| rng.uniform(limits.lower[i], limits.upper[i]));
            foot_position_in_leg_frame(lengths, &q)
        })
        .collect()
}

/// Axis-aligned bounds of a point set, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoundingBox {
    pub min: Vector3<f64>,
    pub max: Vector3<f64>,
}

impl BoundingBox {
    /// `None` for an empty set.
    pub fn of(points: &[Vector3<f64>]) -> Option<Self> {
        let first = *points.first()?;
        Some(
            points.iter().fold(BoundingBox { min: first, max: first }, |b, p| BoundingBox {
                min: b.min.inf(p),
                max: b.max.sup(p),
            }),
        )
    }
}

/// The tightest point of a feasible gait: the joint closest to a limit over the whole cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitMargin {
    /// Distance of that joint to its nearest limit, rad.
    pub margin: f64,
    pub leg: LegId,
    pub joint: LegJoint,
    /// Time into the gait cycle, s.
    pub cycle_time: f64,
}

/// Why a gait does not fit the leg.
#[derive(Debug, Clone, PartialEq)]
pub struct InfeasibleGait {
    pub leg: LegId,
    /// Time into the gait cycle at which the first infeasible foot target occurs, s.
    pub cycle_time: f64,
    pub cause: IkError,
}

impl fmt::Display for InfeasibleGait {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "gait infeasible on leg {} at {:.3} s into the cycle: {}", self.leg, self.cycle_time, self.cause)
    }
}

impl std::error::Error for InfeasibleGait {}

/// Foot target of `leg` in the body frame {B} (m) at gait time `t`, for a level body: the nominal
/// foot point plus the trajectory, whose forward range `[0, S]` is centred on the nominal point.
pub fn planned_foot_in_body(stance: &NominalStance, schedule: &GaitSchedule, leg: LegId, t: f64) -> Vector3<f64> {
    let sample = schedule.sample(leg, t);
    stance.foot_in_body(leg) + Vector3::new(sample.x.pos - schedule.gait.step_length / 2.0, 0.0, sample.z.pos)
}

/// Checks that every point of the planned gait (`samples_per_cycle` points per leg over one period)
/// has an inverse-kinematics solution within the joint limits, and reports the smallest margin.
pub fn gait_feasibility(
    robot: &RobotModel,
    stance: &NominalStance,
    schedule: &GaitSchedule,
    samples_per_cycle: usize,
) -> Result<GaitMargin, InfeasibleGait> {
    let mut tightest =
        GaitMargin { margin: f64::INFINITY, leg: LegId::Lf, joint: LegJoint::SideSwing, cycle_time: 0.0 };
    let period = schedule.gait.period;
    for leg_id in LegId::ALL {
        let leg = robot.leg(leg_id);
        for k in 0..samples_per_cycle.max(1) {
            // Time into this leg's own cycle, so the reported time reads the same on every leg.
            let cycle_time = period * k as f64 / samples_per_cycle.max(1) as f64;
            let t = cycle_time - schedule.phase_offset(leg_id) * period;
            let target = planned_foot_in_body(stance, schedule, leg_id, t);
            let q = leg.inverse_kinematics_in_body(&target).map_err(|cause| InfeasibleGait {
                leg: leg_id,
                cycle_time,
                cause,
            })?;
            let (margin, joint) = leg.limits.margin(&q);
            if margin < tightest.margin {
                tightest = GaitMargin { margin, leg: leg_id, joint, cycle_time };
            }
        }
    }
    Ok(tightest)
}

/// Whether every leg can take a step of length `step` (m) in every one of `directions` directions
/// in the ground plane, with the schedule's step height and timing: each foot's planned path
/// over one cycle (`samples_per_cycle` points), its swing centred on the nominal point, has an
/// inverse-kinematics solution within the joint limits.
pub fn steps_fit(
    robot: &RobotModel,
    stance: &NominalStance,
    schedule: &GaitSchedule,
    step: f64,
    directions: usize,
    samples_per_cycle: usize,
) -> bool {
    let unit =
        GaitSchedule { gait: crate::paper::trajectory::QuinticGait { step_length: 1.0, ..schedule.gait }, ..*schedule };
    (0..directions.max(1)).all(|k| {
        let angle = std::f64::consts::TAU * k as f64 / directions.max(1) as f64;
        let d = Vector3::new(angle.cos(), angle.sin(), 0.0) * step;
        LegId::ALL.iter().all(|&leg_id| {
            let leg = robot.leg(leg_id);
            (0..samples_per_cycle.max(1)).all(|i| {
                let t = schedule.gait.period * i as f64 / samples_per_cycle.max(1) as f64;
                let s = unit.sample(leg_id, t);
                let target = stance.foot_in_body(leg_id) + d * (s.x.pos - 0.5) + Vector3::new(0.0, 0.0, s.z.pos);
                leg.inverse_kinematics_in_body(&target).is_ok()
            })
        })
    })
}

/// The longest step every leg can take in any direction, up to `cap` (m): [`steps_fit`] by
/// bisection to 0.1 mm; 0 when not even a step in place fits.
pub fn longest_step(
    robot: &RobotModel,
    stance: &NominalStance,
    schedule: &GaitSchedule,
    cap: f64,
    samples_per_cycle: usize,
) -> f64 {
    const DIRECTIONS: usize = 16;
    let fits = |step: f64| steps_fit(robot, stance, schedule, step, DIRECTIONS, samples_per_cycle);
    if fits(cap) {
        return cap;
    }
    if !fits(0.0) {
        return 0.0;
    }
    let (mut lo, mut hi) = (0.0, cap);
    while hi - lo > 1e-4 {
        let mid = 0.5 * (lo + hi);
        if fits(mid) {
            lo = mid
        } else {
            hi = mid
        }
    }
    lo
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::paper::trajectory::QuinticGait;
    use std::path::Path;

    fn robot() -> RobotModel {
        RobotModel::from_urdf_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/quadvtc.urdf")).unwrap()
    }

    fn trot(step_length: f64, step_height: f64) -> GaitSchedule {
        GaitSchedule::trot(QuinticGait { step_length, step_height, period: 1.0, duty: 0.5 })
    }

    #[test]
    fn sampling_is_seeded_and_stays_within_reach() {
        let lengths = LegLengths::PAPER;
        let limits = JointLimits::paper();
        let a = sample_workspace(&lengths, &limits, 10_000, 1);
        let b = sample_workspace(&lengths, &limits, 10_000, 1);
        let c = sample_workspace(&lengths, &limits, 10_000, 2);
        assert_eq!(a, b);
        assert_ne!(a, c);
        let reach = (lengths.max_reach().powi(2) + lengths.l1.powi(2)).sqrt();
        assert!(a.iter().all(|p| p.norm() <= reach + 1e-12));
        let bounds = BoundingBox::of(&a).unwrap();
        // Farthest along x0: the straight leg turned so the L1 offset adds, sqrt(220² + 43.9²) mm.
        let x_reach = (lengths.max_reach().powi(2) + lengths.l1.powi(2)).sqrt();
        assert!(bounds.max.x > 0.21 && bounds.max.x <= x_reach + 1e-12, "{bounds:?}");
    }

    #[test]
    fn papers_step_is_feasible_with_margin() {
        let robot = robot();
        let stance = NominalStance::below_hips(&robot, 0.1905256);
        let margin = gait_feasibility(&robot, &stance, &trot(0.030, 0.010), 1000).unwrap();
        // The knee is the tightest joint: the nominal -60° is 30° from its -90° limit, and the
        // stretched leg at either end of the step bends it less.
        assert_eq!(margin.joint, LegJoint::Knee);
        assert!(margin.margin > 20f64.to_radians() && margin.margin < 30f64.to_radians(), "{margin:?}");
    }

    #[test]
    fn the_longest_step_fits_every_direction_and_a_longer_one_does_not() {
        let robot = robot();
        let stance = NominalStance::below_hips(&robot, 0.1905256);
        let schedule = trot(0.030, 0.010);
        assert_eq!(longest_step(&robot, &stance, &schedule, 0.045, 200), 0.045, "the shipped robot reaches 1.5 S");
        let reach = longest_step(&robot, &stance, &schedule, 1.0, 200);
        assert!(
            steps_fit(&robot, &stance, &schedule, reach, 16, 200)
                && !steps_fit(&robot, &stance, &schedule, reach + 2e-4, 16, 200),
            "{reach}"
        );
        // The forward gait itself agrees: the longest forward step is at least as long.
        assert!(gait_feasibility(&robot, &stance, &trot(reach, 0.010), 200).is_ok());
        assert!(reach > 0.045 && reach < 0.4, "{reach}");
    }

    #[test]
    fn absurd_step_is_infeasible_with_a_reason() {
        let robot = robot();
        let stance = NominalStance::below_hips(&robot, 0.1905256);
        let e = gait_feasibility(&robot, &stance, &trot(0.400, 0.010), 1000).unwrap_err();
        assert!(matches!(e.cause, IkError::OutOfReach { .. }), "{e}");
        let text = e.to_string();
        assert!(text.contains("unreachable") && text.contains("reach [0.0000, 220.0000] mm"), "{text}");
    }
}
