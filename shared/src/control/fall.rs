//! A fall, and what the robot does once it has fallen.
//!
//! The planner checks every estimate against [`FallSettings`]: `|roll|` or `|pitch|` from
//! gravity (the estimator's attitude) past `max_tilt`, or the body lower than `min_height` over
//! the ground while the stack tracks, held for `confirm_time`, is a fall. From then on, for the
//! rest of the run, the gait is over: the legs fold from their last set-point to the crouch (feet
//! under the hips, `crouch_height` below them) over `crouch_time` on the quintic blend, tracked
//! by the run's law without feed-forward ([`Mode::Crouch`]); then the joints are only damped
//! ([`Mode::Damp`]: the controller's safe damping torque), the way a legged robot's damping mode
//! lets it lie. It never keeps trotting on its side.
//!
//! A fall is latched: standing up again from any pose is a controller of its own, and a robot
//! that fell is one to look at before it walks again. A new run starts it afresh.
//!
//! [`Mode::Crouch`]: crate::data::messages::Mode::Crouch
//! [`Mode::Damp`]: crate::data::messages::Mode::Damp

use crate::paper::posture::{joint_targets, NominalStance};
use crate::paper::trajectory::quintic_blend;
use crate::robot::RobotModel;

/// `control.fall`, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FallSettings {
    /// Detect falls at all (a bench test with the robot held may not want it).
    pub enabled: bool,
    /// Largest |roll| or |pitch| from gravity before it is a fall, rad.
    pub max_tilt: f64,
    /// Lowest height of the body origin over the ground before it is a fall, m.
    pub min_height: f64,
    /// How long either must hold, s (an estimate's blip is not a fall).
    pub confirm_time: f64,
    /// How long the legs take to fold into the crouch, s.
    pub crouch_time: f64,
    /// The crouch's body height above the foot spheres' centres, m.
    pub crouch_height: f64,
}

/// Why the planner called a fall.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FallReason {
    /// Rolled or pitched past `max_tilt`.
    Tilted,
    /// The body below `min_height`.
    Low,
}

/// The fall as the planner saw it (in `planner.stats.json`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Fall {
    /// The tick it was confirmed at.
    pub tick: u64,
    pub time_s: f64,
    pub why: FallReason,
    /// The estimate at that tick: roll and pitch from gravity (deg), the body origin's height over
    /// the ground (m).
    pub roll_deg: f64,
    pub pitch_deg: f64,
    pub height_m: f64,
}

impl std::fmt::Display for Fall {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let why = match self.why {
            FallReason::Tilted => "tilted",
            FallReason::Low => "too low",
        };
        write!(
            f,
            "tick {}: fallen ({why}: roll {:.1}°, pitch {:.1}°, height {:.0} mm): the gait stops, the legs fold into the crouch, then the joints are damped",
            self.tick,
            self.roll_deg,
            self.pitch_deg,
            self.height_m * 1e3
        )
    }
}

/// Watches the estimates for a fall; see the module documentation.
#[derive(Debug, Clone)]
pub struct FallDetector {
    settings: FallSettings,
    /// When the current excursion past a limit began, s.
    since: Option<f64>,
    fall: Option<Fall>,
}

impl FallDetector {
    pub fn new(settings: FallSettings) -> Self {
        FallDetector { settings, since: None, fall: None }
    }

    pub fn settings(&self) -> &FallSettings {
        &self.settings
    }

    /// One estimate: roll and pitch from gravity (rad), the body origin's height over the ground
    /// (m), and whether the stack tracks (a body sagging under the damping of an outage
    /// is not a fall: the gait starts again from a stand). `Some` once, at the tick the fall is
    /// confirmed.
    pub fn check(&mut self, tick: u64, time: f64, roll: f64, pitch: f64, height: f64, tracking: bool) -> Option<Fall> {
        let s = &self.settings;
        if !s.enabled || self.fall.is_some() {
            return None;
        }
        let tilted = roll.abs() > s.max_tilt || pitch.abs() > s.max_tilt;
        let low = tracking && height < s.min_height;
        if !(tilted || low) {
            self.since = None;
            return None;
        }
        let since = *self.since.get_or_insert(time);
        // Half a tick's slack: `confirm_time` of 0 is the first tick past the limit.
        if time - since + 1e-9 < s.confirm_time {
            return None;
        }
        let why = if tilted { FallReason::Tilted } else { FallReason::Low };
        let fall = Fall {
            tick,
            time_s: time,
            why,
            roll_deg: roll.to_degrees(),
            pitch_deg: pitch.to_degrees(),
            height_m: height,
        };
        self.fall = Some(fall);
        Some(fall)
    }

    /// The fall, once there has been one.
    pub fn fallen(&self) -> Option<&Fall> {
        self.fall.as_ref()
    }
}

/// The crouch's joint angles (URDF convention, rad) and its body height (m): the feet under the
/// hips as in `stance`, the body at `height`, or as low toward it as the joints reach (the
/// shipped robot's −90° knee stops at 0.8·h); `None` when not even the stance is reachable.
pub fn crouch_pose(robot: &RobotModel, stance: &NominalStance, height: f64) -> Option<([f64; 12], f64)> {
    let at = |h: f64| {
        joint_targets(robot, h, &nalgebra::Rotation3::identity(), &stance.feet).ok().map(|q| robot.urdf_angles(&q))
    };
    if let Some(q) = at(height) {
        return Some((q, height));
    }
    // Bisect between the wanted height (out of reach) and the stance's (in reach).
    let (mut low, mut high) = (height, stance.body_height);
    let mut best = (at(high)?, high);
    for _ in 0..16 {
        let mid = 0.5 * (low + high);
        match at(mid) {
            Some(q) => {
                best = (q, mid);
                high = mid;
            }
            None => low = mid,
        }
    }
    Some(best)
}

/// What the joints do after a fall.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CrouchStage {
    /// Folding into the crouch (tracked).
    Folding,
    /// In the crouch: damped only.
    Damping,
}

/// The legs' way from their last set-point to the crouch, in joint space (URDF convention, rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crouch {
    from: [f64; 12],
    to: [f64; 12],
    /// When folding began, s.
    start: f64,
    /// s.
    duration: f64,
}

impl Crouch {
    pub fn new(from: [f64; 12], to: [f64; 12], start: f64, duration: f64) -> Self {
        Crouch { from, to, start, duration }
    }

    /// The joint set-points and rates at time `t` (s), and the stage.
    pub fn sample(&self, t: f64) -> ([f64; 12], [f64; 12], CrouchStage) {
        // Half a tick's slack against the simulation time's rounding: the stage changes on the tick.
        if self.duration <= 0.0 || t - self.start + 1e-9 >= self.duration {
            return (self.to, [0.0; 12], CrouchStage::Damping);
        }
        let (b, db, _) = quintic_blend(((t - self.start) / self.duration).max(0.0));
        let mut q = [0.0; 12];
        let mut rate = [0.0; 12];
        for k in 0..12 {
            let span = self.to[k] - self.from[k];
            q[k] = self.from[k] + span * b;
            rate[k] = span * db / self.duration;
        }
        (q, rate, CrouchStage::Folding)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SETTINGS: FallSettings = FallSettings {
        enabled: true,
        max_tilt: 0.7,
        min_height: 0.08,
        confirm_time: 0.05,
        crouch_time: 0.3,
        crouch_height: 0.12,
    };

    #[test]
    fn a_tilt_past_the_limit_for_the_confirm_time_is_a_fall_once() {
        let mut d = FallDetector::new(SETTINGS);
        // Below the limit: nothing, however long.
        for tick in 0..100 {
            assert_eq!(d.check(tick, tick as f64 * 1e-3, 0.69, -0.69, 0.2, true), None);
        }
        // Past it for 49 ms: a blip, and it starts counting again.
        for tick in 100..149 {
            assert_eq!(d.check(tick, tick as f64 * 1e-3, 0.75, 0.0, 0.2, true), None);
        }
        assert_eq!(d.check(149, 0.149, 0.1, 0.0, 0.2, true), None);
        let mut fall = None;
        for tick in 150..260 {
            if let Some(f) = d.check(tick, tick as f64 * 1e-3, 0.0, -0.8, 0.2, true) {
                assert!(fall.is_none(), "reported twice");
                fall = Some(f);
            }
        }
        let fall = fall.expect("a fall");
        assert_eq!((fall.tick, fall.why), (200, FallReason::Tilted));
        assert!((fall.pitch_deg + 0.8f64.to_degrees()).abs() < 1e-9);
        assert_eq!(d.fallen(), Some(&fall));
    }

    #[test]
    fn a_low_body_is_a_fall_only_while_the_stack_tracks() {
        let mut d = FallDetector::new(SETTINGS);
        for tick in 0..200 {
            assert_eq!(d.check(tick, tick as f64 * 1e-3, 0.0, 0.0, 0.05, false), None);
        }
        let at = (200..300).find_map(|tick| d.check(tick, tick as f64 * 1e-3, 0.0, 0.0, 0.05, true));
        assert_eq!(at.map(|f| (f.tick, f.why)), Some((250, FallReason::Low)));
    }

    #[test]
    fn a_detector_that_is_off_never_calls_a_fall() {
        let mut d = FallDetector::new(FallSettings { enabled: false, ..SETTINGS });
        assert!((0..500).all(|tick| d.check(tick, tick as f64 * 1e-3, 1.5, 1.5, 0.0, true).is_none()));
    }

    #[test]
    fn the_crouch_folds_on_the_quintic_then_damps() {
        let from = [0.5; 12];
        let mut to = [0.0; 12];
        to[2] = -1.0;
        let c = Crouch::new(from, to, 1.0, 0.3);
        let (q, rate, stage) = c.sample(1.0);
        assert_eq!((q, rate, stage), (from, [0.0; 12], CrouchStage::Folding));
        // Half way: half way, at the quintic's peak rate 15/8 · span / T.
        let (q, rate, _) = c.sample(1.15);
        assert!((q[2] - (-0.25)).abs() < 1e-12 && (q[0] - 0.25).abs() < 1e-12);
        assert!((rate[2] - 15.0 / 8.0 * -1.5 / 0.3).abs() < 1e-9, "{}", rate[2]);
        let (q, rate, stage) = c.sample(1.3);
        assert_eq!((q, rate, stage), (to, [0.0; 12], CrouchStage::Damping));
    }
}
