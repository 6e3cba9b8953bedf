//! The config's `[control.fall]` as written (deg, mm) and its checks into
//! [`FallSettings`](crate::control::fall::FallSettings) in SI, with defaults from the stance
//! height and the gait.

use super::file::Checker;
use super::ConfigError;
use crate::paper::trajectory::QuinticGait;
use serde::Deserialize;

/// Tilt past which the robot has fallen, deg: beyond the 30° at which a run counts as a fall
/// (`quadvtc robustness`, the summary), so that the detector never cuts short a run that the
/// campaign would call survived.
const MAX_TILT_DEG: f64 = 40.0;

/// The body origin's height over the ground below which the robot has fallen, per stance height
/// `h`: below the half of `h` plus the foot's radius at which a run counts as a fall.
const MIN_HEIGHT_PER_STANCE: f64 = 0.4;

/// The crouch's height per stance height: low enough to lie on the trunk's underside, high enough
/// that the knees stay clear of their limits on the robots in docs/robots.md.
const CROUCH_HEIGHT_PER_STANCE: f64 = 0.6;

/// How long a limit must hold, in pendulum times `√(h/g)`: 70 ms on the shipped robot, past an
/// estimate's blip at a touch-down.
const CONFIRM_PER_PENDULUM_TIME: f64 = 0.5;

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct RawFall {
    enabled: Option<bool>,
    max_tilt_deg: Option<f64>,
    min_height_mm: Option<f64>,
    confirm_s: Option<f64>,
    crouch_s: Option<f64>,
    crouch_height_mm: Option<f64>,
}

impl Checker<'_> {
    /// `[control.fall]`, its defaults from the stance height `h` and the gait: 40° of tilt or the
    /// body below `0.4·h` for `0.5·√(h/g)`, then the legs fold over one gait period into a crouch
    /// `0.6·h` high.
    pub(super) fn fall(
        &self,
        raw: Option<&RawFall>,
        h: f64,
        gait: &QuinticGait,
    ) -> Result<crate::control::fall::FallSettings, ConfigError> {
        let none = RawFall::default();
        let raw = raw.unwrap_or(&none);
        let g = crate::control::stance_load::GRAVITY;
        let or = |v: Option<f64>, d: f64| v.unwrap_or(d);
        let min_height = self.range(
            "control.fall.min_height_mm",
            or(raw.min_height_mm, MIN_HEIGHT_PER_STANCE * h * 1e3),
            0.0,
            5000.0,
            "mm",
        )? * 1e-3;
        let crouch_height = self.range(
            "control.fall.crouch_height_mm",
            or(raw.crouch_height_mm, CROUCH_HEIGHT_PER_STANCE * h * 1e3),
            1.0,
            5000.0,
            "mm",
        )? * 1e-3;
        Ok(crate::control::fall::FallSettings {
            enabled: raw.enabled.unwrap_or(true),
            max_tilt: self
                .range("control.fall.max_tilt_deg", or(raw.max_tilt_deg, MAX_TILT_DEG), 1.0, 180.0, "deg")?
                .to_radians(),
            min_height,
            confirm_time: self.range(
                "control.fall.confirm_s",
                or(raw.confirm_s, CONFIRM_PER_PENDULUM_TIME * (h / g).sqrt()),
                0.0,
                10.0,
                "s",
            )?,
            crouch_time: self.range("control.fall.crouch_s", or(raw.crouch_s, gait.period), 0.0, 60.0, "s")?,
            crouch_height,
        })
    }
}

#[cfg(test)]
mod tests {
    use crate::config::Config;
    use std::path::Path;

    fn shipped_text() -> String {
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/quadvtc.toml")).unwrap()
    }

    #[test]
    fn the_fall_defaults_come_from_the_stance_and_the_gait_and_a_bad_value_is_named() {
        let text = shipped_text();
        let c = Config::parse(&text, Path::new("/tmp/test.toml")).unwrap();
        let (h, f) = (c.body_height, c.fall);
        assert!(f.enabled);
        assert!((f.max_tilt - 40f64.to_radians()).abs() < 1e-12);
        assert!((f.min_height - 0.4 * h).abs() < 1e-12 && (f.crouch_height - 0.6 * h).abs() < 1e-12);
        assert!((f.confirm_time - 0.5 * (h / 9.81).sqrt()).abs() < 1e-12);
        assert_eq!(f.crouch_time, c.gait.period);
        let set = |line: &str| text.replacen("[control.fall]\n", &format!("[control.fall]\n{line}\n"), 1);
        let c = Config::parse(&set("enabled = false\nmin_height_mm = 50.0"), Path::new("/tmp/test.toml")).unwrap();
        assert!(!c.fall.enabled && (c.fall.min_height - 0.05).abs() < 1e-12);
        let e = Config::parse(&set("confirm_s = -1.0"), Path::new("/tmp/test.toml")).unwrap_err();
        assert_eq!(e.field, "control.fall.confirm_s");
        assert!(e.to_string().contains("-1") && e.to_string().contains("[0, 10] s"), "{e}");
    }
}
