//! The config's `[gait.placement]` as written (mm) and its checks into
//! [`PlacementSettings`](crate::control::footholds::PlacementSettings) in SI, with defaults
//! from the stance height and the gait.

use super::file::Checker;
use super::ConfigError;
use crate::paper::trajectory::QuinticGait;
use serde::Deserialize;

/// Raibert's gain per pendulum time `√(h/g)`: on Go1, 0.25 walked 15° uphill where 1 (the capture
/// point's lead) walked 7.5°, with the same push figures (docs/control.md, "Foot placement").
const FEEDBACK_PER_PENDULUM_TIME: f64 = 0.25;

/// A swing's landing point moves along the heading at most `2h/T_sw`: the default landing offset
/// (h/2) in a quarter swing, the best of the rates measured on the five robots' push maps
/// (docs/control.md, "Foot placement").
const LANDING_RATE_PER_STANCE_HEIGHT: f64 = 2.0;

/// The share of the velocity error the stance feet follow: off by default, because giving way to
/// a push also gives way to a steady lag, which shortens the travel of big and loaded robots
/// (docs/control.md, "Foot placement").
const STANCE_FOLLOW: f64 = 0.0;

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct RawPlacement {
    mode: Option<String>,
    feedback_s: Option<f64>,
    reach_down_speed_mps: Option<f64>,
    reach_down_limit_mm: Option<f64>,
    touch_down_grace_s: Option<f64>,
    height_time_constant_s: Option<f64>,
    max_offset_mm: Option<f64>,
    landing_rate_mps: Option<f64>,
    stance_follow: Option<f64>,
}

impl Checker<'_> {
    /// `[gait.placement]`, its defaults from the stance height `h` and the gait: Raibert's gain
    /// `0.25·√(h/g)`, reaching down at the swing's mean descent rate `2H/T_sw` to `1.5·H` after a
    /// quarter of the swing time, the height back over one period, landing offsets up to `h/2`,
    /// moving along the heading during a swing at up to `2h/T_sw`, the stance feet at the
    /// commanded speed (`stance_follow` 0).
    pub(super) fn placement(
        &self,
        raw: Option<&RawPlacement>,
        h: f64,
        gait: &QuinticGait,
    ) -> Result<crate::control::footholds::PlacementSettings, ConfigError> {
        use crate::control::footholds::{PlacementMode, PlacementSettings};
        let none = RawPlacement::default();
        let raw = raw.unwrap_or(&none);
        let mode = match raw.mode.as_deref().unwrap_or("paper") {
            "paper" => PlacementMode::Paper,
            "placed" => PlacementMode::Placed,
            other => return Err(self.error("gait.placement.mode", format!("'{other}' is not one of paper, placed"))),
        };
        let g = crate::control::stance_load::GRAVITY;
        let or = |v: Option<f64>, d: f64| v.unwrap_or(d);
        Ok(PlacementSettings {
            mode,
            feedback: self.range(
                "gait.placement.feedback_s",
                or(raw.feedback_s, FEEDBACK_PER_PENDULUM_TIME * (h / g).sqrt()),
                0.0,
                10.0,
                "s",
            )?,
            reach_down_speed: self.range(
                "gait.placement.reach_down_speed_mps",
                or(raw.reach_down_speed_mps, 2.0 * gait.step_height / gait.swing_time()),
                0.0,
                10.0,
                "m/s",
            )?,
            reach_down_limit: self.range(
                "gait.placement.reach_down_limit_mm",
                or(raw.reach_down_limit_mm, 1.5 * gait.step_height * 1e3),
                0.0,
                1000.0,
                "mm",
            )? * 1e-3,
            touch_down_grace: self.range(
                "gait.placement.touch_down_grace_s",
                or(raw.touch_down_grace_s, 0.25 * gait.swing_time()),
                0.0,
                10.0,
                "s",
            )?,
            height_time_constant: self.range(
                "gait.placement.height_time_constant_s",
                or(raw.height_time_constant_s, gait.period),
                0.001,
                100.0,
                "s",
            )?,
            max_offset: self.range(
                "gait.placement.max_offset_mm",
                or(raw.max_offset_mm, 0.5 * h * 1e3),
                0.0,
                2000.0,
                "mm",
            )? * 1e-3,
            landing_rate: self.range(
                "gait.placement.landing_rate_mps",
                or(raw.landing_rate_mps, LANDING_RATE_PER_STANCE_HEIGHT * h / gait.swing_time()),
                0.0,
                100.0,
                "m/s",
            )?,
            stance_follow: self.range(
                "gait.placement.stance_follow",
                or(raw.stance_follow, STANCE_FOLLOW),
                0.0,
                1.0,
                "",
            )?,
        })
    }
}
