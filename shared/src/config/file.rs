//! The configuration file as written (paper units, serde + toml, unknown fields refused) and
//! its checks: every value range-checked into a [`Config`] in SI, every error naming the file,
//! the field, the bad value and the allowed range.

use super::*;
use serde::Deserialize;

/// The file as written (paper units). Private: use [`Config::load`].
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawConfig {
    robot: RawRobot,
    gait: RawGait,
    stance: RawStance,
    control: RawControl,
    estimator: RawEstimator,
    sensors: RawSensors,
    workspace: RawWorkspace,
    /// Older files have no `[physics]`: the defaults below.
    #[serde(default)]
    physics: RawPhysics,
    /// Older files have no `[command]`: the defaults below.
    #[serde(default)]
    command: RawCommand,
    /// The world beyond the robot (`crate::world`): flat and undisturbed without them.
    #[serde(default)]
    terrain: Option<super::world_file::RawTerrain>,
    #[serde(default)]
    push: Vec<super::world_file::RawPush>,
    #[serde(default)]
    pushes: Option<super::world_file::RawRandomPushes>,
    #[serde(default)]
    payload: Option<super::world_file::RawPayload>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCommand {
    timeout_s: f64,
    ramp_s: f64,
    max_step_scale: f64,
}

impl Default for RawCommand {
    fn default() -> Self {
        RawCommand { timeout_s: 0.5, ramp_s: 1.0, max_step_scale: 1.5 }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRobot {
    urdf: String,
    /// The contact sphere of feet without a sphere collision, mm (default: sized by the loader
    /// from the foot's collision geometry).
    #[serde(default)]
    foot_radius_mm: Option<f64>,
    /// Folders searched for `package://NAME/…` meshes, relative to this file (before
    /// `ROS_PACKAGE_PATH`'s).
    #[serde(default)]
    package_path: Option<Vec<String>>,
    /// Which way each knee bends, "negative" or "positive" (one for all legs or one per leg, lf,
    /// rf, lh, rh; default: from the knee's range in the URDF).
    #[serde(default)]
    knee_bend: Option<KneeBendSetting>,
    /// Ranges for leg joints by URDF joint name, `[lower, upper]` in degrees of the URDF's
    /// angle; overrides the URDF's `<limit>` and a continuous joint's default for its role.
    #[serde(default)]
    joint_limits_deg: std::collections::BTreeMap<String, Vec<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum KneeBendSetting {
    All(String),
    PerLeg(Vec<String>),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGait {
    step_length_mm: f64,
    step_height_mm: f64,
    period_s: f64,
    duty: f64,
    duration_s: f64,
    startup_s: f64,
    /// `trot` (the default), `pace`, `walk` or `custom` (with `phase_offsets`).
    #[serde(default)]
    pattern: Option<String>,
    /// Each leg's cycle start, fraction of the period, `[lf, rf, lh, rh]`: with `pattern = "custom"`.
    #[serde(default)]
    phase_offsets: Option<[f64; 4]>,
    #[serde(default)]
    placement: Option<super::placement_file::RawPlacement>,
}

/// `[gait.placement]`: every number defaults to one derived from the stance and the gait.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStance {
    body_height_mm: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGains {
    kp: [f64; 3],
    kd: [f64; 3],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawControl {
    rate_hz: f64,
    vtc: RawGains,
    olc: RawGains,
    safe_kd: [f64; 3],
    watchdog_ticks: u32,
    recovery_blend_s: f64,
    /// Share of the weight the stance legs carry by feed-forward (`shared/src/control/stance_load.rs`).
    #[serde(default = "default_stance_load")]
    stance_load: f64,
    /// The most a stand on command damps each joint kind at; default each one's stability limit.
    stand_kd_max: Option<[f64; 3]>,
    posture: RawPosture,
    /// `[control.fall]`: every value has a default.
    #[serde(default)]
    fall: Option<super::fall_file::RawFall>,
}

fn default_stance_load() -> f64 {
    0.0
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPosture {
    kp: f64,
    ki: f64,
    max_correction_deg: f64,
    /// `level` (the default) or `terrain`.
    #[serde(default)]
    reference: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEstimator {
    kp: f64,
    ki: f64,
    accel_time_constant_s: f64,
    accel_gate_mps2: f64,
    velocity_time_constant_s: f64,
    recovery_kp: f64,
    recovery_time_s: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSensors {
    seed: u64,
    encoder_counts_per_rev: u32,
    encoder_noise_deg: f64,
    gyro_noise_dps: f64,
    gyro_bias_dps: f64,
    accel_noise_mps2: f64,
    contact_force_threshold_n: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawWorkspace {
    samples: usize,
    seed: u64,
    feasibility_samples: usize,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPhysics {
    #[serde(default = "default_engine")]
    engine: String,
    solver_iterations: usize,
    #[serde(default = "default_stabilization_iterations")]
    stabilization_iterations: usize,
    friction: f64,
    #[serde(default = "default_scale")]
    mass_scale: f64,
    #[serde(default = "default_scale")]
    effort_scale: f64,
    #[serde(default = "default_armature")]
    armature_kgm2: f64,
    #[serde(default = "default_torsional_friction")]
    torsional_friction_per_mu_m: f64,
}

fn default_torsional_friction() -> f64 {
    PhysicsConfig::SHIPPED.torsional_friction_per_mu
}

fn default_armature() -> f64 {
    PhysicsConfig::SHIPPED.armature
}

fn default_engine() -> String {
    PhysicsConfig::SHIPPED.engine.name().to_string()
}

fn default_scale() -> f64 {
    1.0
}

fn default_stabilization_iterations() -> usize {
    PhysicsConfig::SHIPPED.stabilization_iterations
}

impl Default for RawPhysics {
    fn default() -> Self {
        let PhysicsConfig {
            engine,
            solver_iterations,
            stabilization_iterations,
            friction,
            mass_scale,
            effort_scale,
            armature,
            torsional_friction_per_mu,
        } = PhysicsConfig::SHIPPED;
        RawPhysics {
            engine: engine.name().to_string(),
            solver_iterations,
            stabilization_iterations,
            friction,
            mass_scale,
            effort_scale,
            armature_kgm2: armature,
            torsional_friction_per_mu_m: torsional_friction_per_mu,
        }
    }
}

pub(super) struct Checker<'a> {
    pub(super) file: &'a Path,
}

impl Checker<'_> {
    fn pattern(&self, gait: &RawGait) -> Result<GaitPattern, ConfigError> {
        let named = match gait.pattern.as_deref().unwrap_or("trot") {
            "trot" => GaitPattern::Trot,
            "pace" => GaitPattern::Pace,
            "walk" => GaitPattern::Walk,
            "custom" => {
                let Some(offsets) = gait.phase_offsets else {
                    return Err(self.error(
                        "gait.phase_offsets",
                        "pattern \"custom\" needs phase_offsets = [lf, rf, lh, rh] (fractions of the period)".into(),
                    ));
                };
                for (leg, o) in crate::robot::LegId::ALL.iter().zip(offsets) {
                    if !(o.is_finite() && (0.0..1.0).contains(&o)) {
                        return Err(self.error(
                            "gait.phase_offsets",
                            format!("{leg}: value {o} is outside the allowed range [0, 1) (fraction of the period)"),
                        ));
                    }
                }
                return Ok(GaitPattern::Custom(offsets));
            }
            other => {
                return Err(self.error("gait.pattern", format!("'{other}' is not one of trot, pace, walk, custom")))
            }
        };
        if gait.phase_offsets.is_some() {
            return Err(self.error(
                "gait.phase_offsets",
                format!("read only with pattern = \"custom\" (this file says pattern = \"{}\")", named.name()),
            ));
        }
        Ok(named)
    }

    pub(super) fn error(&self, field: &str, problem: String) -> ConfigError {
        ConfigError { file: self.file.to_path_buf(), field: field.to_string(), problem }
    }

    /// `value` must be finite and within `[lo, hi]`.
    pub(super) fn range(&self, field: &str, value: f64, lo: f64, hi: f64, unit: &str) -> Result<f64, ConfigError> {
        if value.is_finite() && value >= lo && value <= hi {
            Ok(value)
        } else {
            Err(self.error(field, format!("value {value} is outside the allowed range [{lo}, {hi}] {unit}")))
        }
    }

    fn range3(&self, field: &str, values: [f64; 3], lo: f64, hi: f64, unit: &str) -> Result<[f64; 3], ConfigError> {
        for (k, v) in values.iter().enumerate() {
            self.range(&format!("{field}[{k}]"), *v, lo, hi, unit)?;
        }
        Ok(values)
    }

    fn count(&self, field: &str, value: usize, lo: usize, hi: usize) -> Result<usize, ConfigError> {
        if (lo..=hi).contains(&value) {
            Ok(value)
        } else {
            Err(self.error(field, format!("value {value} is outside the allowed range [{lo}, {hi}]")))
        }
    }

    fn gains(&self, field: &str, raw: &RawGains) -> Result<JointGains, ConfigError> {
        Ok(JointGains {
            kp: self.range3(&format!("{field}.kp"), raw.kp, 0.0, 10_000.0, "N·m/rad")?,
            kd: self.range3(&format!("{field}.kd"), raw.kd, 0.0, 1000.0, "N·m·s/rad")?,
        })
    }
}

impl Config {
    /// Parse and validate configuration text; `file` names it in errors and anchors relative paths.
    pub fn parse(text: &str, file: &Path) -> Result<Config, ConfigError> {
        Config::parse_merged(text, file, None)
    }

    /// As [`Config::parse`], for `text` merged from `written`, the text of `file`: a syntax or
    /// type error is placed in `written`.
    pub fn parse_merged(text: &str, file: &Path, written: Option<&str>) -> Result<Config, ConfigError> {
        let raw: RawConfig = toml::from_str(text).map_err(|e| ConfigError {
            file: file.to_path_buf(),
            field: String::new(),
            problem: describe_toml_error_in(text, &e, written),
        })?;
        let c = Checker { file };
        let step_length = c.range("gait.step_length_mm", raw.gait.step_length_mm, 0.0, 500.0, "mm")? * 1e-3;
        let step_height = c.range("gait.step_height_mm", raw.gait.step_height_mm, 0.0, 200.0, "mm")? * 1e-3;
        let period = c.range("gait.period_s", raw.gait.period_s, 0.1, 10.0, "s")?;
        let duty = c.range("gait.duty", raw.gait.duty, 0.5, 0.9, "(fraction of the period in stance)")?;
        let pattern = c.pattern(&raw.gait)?;
        let (standing, at) = GaitSchedule { gait: QuinticGait { step_length, step_height, period, duty }, pattern }
            .fewest_in_stance(1000);
        if standing < 2 {
            return Err(c.error(
                "gait.duty",
                format!("with pattern '{}' and duty {duty}, only {standing} of 4 feet are on the ground at {at:.3} s into the cycle; a gait needs at least two (raise the duty or spread the phase offsets)", pattern.name()),
            ));
        }
        let duration = c.range("gait.duration_s", raw.gait.duration_s, 0.001, MAX_DURATION_S, "s")?;
        let startup = c.range("gait.startup_s", raw.gait.startup_s, 0.0, 60.0, "s")?;
        if startup >= duration {
            return Err(
                c.error("gait.startup_s", format!("value {startup} must be less than gait.duration_s = {duration} s"))
            );
        }
        let body_height = c.range("stance.body_height_mm", raw.stance.body_height_mm, 10.0, 2000.0, "mm")? * 1e-3;
        let control_rate = c.range("control.rate_hz", raw.control.rate_hz, 100.0, 10_000.0, "Hz")?;
        let vtc = c.gains("control.vtc", &raw.control.vtc)?;
        let olc = c.gains("control.olc", &raw.control.olc)?;
        let safe_kd = c.range3("control.safe_kd", raw.control.safe_kd, 0.0, 1000.0, "N·m·s/rad")?;
        let watchdog_ticks = raw.control.watchdog_ticks;
        if !(1..=10_000).contains(&watchdog_ticks) {
            return Err(c.error(
                "control.watchdog_ticks",
                format!("value {watchdog_ticks} is outside the allowed range [1, 10000] ticks"),
            ));
        }
        let recovery_blend = c.range("control.recovery_blend_s", raw.control.recovery_blend_s, 0.0, 60.0, "s")?;
        let stance_load =
            c.range("control.stance_load", raw.control.stance_load, 0.0, 1.5, "(share of the robot's weight)")?;
        let stand_kd = |kd| c.range3("control.stand_kd_max", kd, 0.0, 1000.0, "N·m·s/rad");
        let stand_kd_max = raw.control.stand_kd_max.map(stand_kd).transpose()?;
        if recovery_blend > startup {
            return Err(c.error(
                "control.recovery_blend_s",
                format!("value {recovery_blend} must be at most gait.startup_s = {startup} s (the gait starts again after the start-up stand)"),
            ));
        }
        let rp = &raw.control.posture;
        let posture = crate::control::planner::PostureGains {
            kp: c.range("control.posture.kp", rp.kp, 0.0, 100.0, "rad/rad")?,
            ki: c.range("control.posture.ki", rp.ki, 0.0, 1000.0, "1/s")?,
            max_correction: c
                .range("control.posture.max_correction_deg", rp.max_correction_deg, 0.0, 30.0, "deg")?
                .to_radians(),
            reference: match rp.reference.as_deref().unwrap_or("level") {
                "level" => crate::control::planner::PostureReference::Level,
                "terrain" => crate::control::planner::PostureReference::Terrain,
                other => {
                    return Err(c.error("control.posture.reference", format!("'{other}' is not one of level, terrain")))
                }
            },
        };
        let placement = c.placement(
            raw.gait.placement.as_ref(),
            body_height,
            &QuinticGait { step_length, step_height, period, duty },
        )?;
        let fall =
            c.fall(raw.control.fall.as_ref(), body_height, &QuinticGait { step_length, step_height, period, duty })?;
        let re = &raw.estimator;
        let estimator = crate::control::estimator::EstimatorGains {
            kp: c.range("estimator.kp", re.kp, 0.0, 100.0, "rad/s")?,
            ki: c.range("estimator.ki", re.ki, 0.0, 100.0, "rad/s²")?,
            accel_time_constant: c.range(
                "estimator.accel_time_constant_s",
                re.accel_time_constant_s,
                0.0,
                10.0,
                "s",
            )?,
            accel_gate: c.range("estimator.accel_gate_mps2", re.accel_gate_mps2, 0.0, 100.0, "m/s²")?,
            velocity_time_constant: c.range(
                "estimator.velocity_time_constant_s",
                re.velocity_time_constant_s,
                0.0,
                10.0,
                "s",
            )?,
            recovery_kp: c.range("estimator.recovery_kp", re.recovery_kp, 0.0, 100.0, "rad/s")?,
            recovery_time: c.range("estimator.recovery_time_s", re.recovery_time_s, 0.0, 60.0, "s")?,
        };
        let s = &raw.sensors;
        let encoder_counts_per_rev = s.encoder_counts_per_rev;
        if !(16..=1 << 24).contains(&encoder_counts_per_rev) {
            return Err(c.error(
                "sensors.encoder_counts_per_rev",
                format!("value {encoder_counts_per_rev} is outside the allowed range [16, 16777216]"),
            ));
        }
        let sensors = SensorConfig {
            seed: s.seed,
            encoder_counts_per_rev,
            encoder_noise: c.range("sensors.encoder_noise_deg", s.encoder_noise_deg, 0.0, 10.0, "deg")?.to_radians(),
            gyro_noise: c.range("sensors.gyro_noise_dps", s.gyro_noise_dps, 0.0, 100.0, "deg/s")?.to_radians(),
            gyro_bias: c.range("sensors.gyro_bias_dps", s.gyro_bias_dps, 0.0, 100.0, "deg/s")?.to_radians(),
            accel_noise: c.range("sensors.accel_noise_mps2", s.accel_noise_mps2, 0.0, 100.0, "m/s²")?,
            contact_force_threshold: c.range(
                "sensors.contact_force_threshold_n",
                s.contact_force_threshold_n,
                0.0,
                1000.0,
                "N",
            )?,
        };
        let physics = PhysicsConfig {
            engine: raw.physics.engine.parse().map_err(|e: String| c.error("physics.engine", e))?,
            solver_iterations: c.count("physics.solver_iterations", raw.physics.solver_iterations, 1, 64)?,
            stabilization_iterations: c.count(
                "physics.stabilization_iterations",
                raw.physics.stabilization_iterations,
                1,
                64,
            )?,
            friction: c.range("physics.friction", raw.physics.friction, 0.0, 10.0, "")?,
            mass_scale: c.range("physics.mass_scale", raw.physics.mass_scale, 0.01, 100.0, "(times the URDF's)")?,
            effort_scale: c.range(
                "physics.effort_scale",
                raw.physics.effort_scale,
                0.01,
                100.0,
                "(times the URDF's)",
            )?,
            armature: c.range("physics.armature_kgm2", raw.physics.armature_kgm2, 0.0, 1.0, "kg·m²")?,
            torsional_friction_per_mu: c.range(
                "physics.torsional_friction_per_mu_m",
                raw.physics.torsional_friction_per_mu_m,
                0.0,
                0.1,
                "m",
            )?,
        };
        let world = super::world_file::check_world(
            super::world_file::RawWorld {
                terrain: &raw.terrain,
                push: &raw.push,
                pushes: &raw.pushes,
                payload: &raw.payload,
            },
            file,
            physics.friction,
            startup,
            duration,
        )?;
        let workspace = WorkspaceConfig {
            samples: c.count("workspace.samples", raw.workspace.samples, 1, 100_000_000)?,
            seed: raw.workspace.seed,
            feasibility_samples: c.count(
                "workspace.feasibility_samples",
                raw.workspace.feasibility_samples,
                1,
                10_000_000,
            )?,
        };
        let command = crate::control::command::CommandSettings {
            timeout: c.range("command.timeout_s", raw.command.timeout_s, 0.01, 60.0, "s")?,
            ramp: c.range("command.ramp_s", raw.command.ramp_s, 0.0, 60.0, "s")?,
            max_step_scale: c.range(
                "command.max_step_scale",
                raw.command.max_step_scale,
                0.0,
                10.0,
                "(multiples of gait.step_length_mm)",
            )?,
        };
        if raw.robot.urdf.trim().is_empty() {
            return Err(c.error("robot.urdf", "must name a URDF file".into()));
        }
        let base = file.parent().unwrap_or(Path::new("."));
        let urdf = base.join(&raw.robot.urdf);
        let foot_radius = match raw.robot.foot_radius_mm {
            Some(r) => Some(c.range("robot.foot_radius_mm", r, 0.1, 500.0, "mm")? * 1e-3),
            None => None,
        };
        let bend = |field: &str, text: &str| {
            match text {
            "negative" => Ok(KneeBend::Negative),
            "positive" => Ok(KneeBend::Positive),
            _ => Err(c.error(field, format!("'{text}' is not a knee bend: \"negative\" (the paper's legs) or \"positive\"; one for all legs or four (lf, rf, lh, rh)"))),
        }
        };
        let knee_bend = match &raw.robot.knee_bend {
            None => None,
            Some(KneeBendSetting::All(text)) => Some([bend("robot.knee_bend", text)?; 4]),
            Some(KneeBendSetting::PerLeg(list)) if list.len() == 4 => {
                let mut bends = [KneeBend::Negative; 4];
                for (k, text) in list.iter().enumerate() {
                    bends[k] = bend(&format!("robot.knee_bend[{k}]"), text)?;
                }
                Some(bends)
            }
            Some(KneeBendSetting::PerLeg(list)) => {
                return Err(c.error(
                    "robot.knee_bend",
                    format!("has {} entries: give one for all legs or four (lf, rf, lh, rh)", list.len()),
                ))
            }
        };
        let mut joint_limits = Vec::new();
        for (name, range) in &raw.robot.joint_limits_deg {
            let field = format!("robot.joint_limits_deg.{name}");
            let [lower, upper] = range.as_slice() else {
                return Err(c.error(&field, format!("has {} values: give [lower, upper] in degrees", range.len())));
            };
            let lower = c.range(&format!("{field}[0]"), *lower, -360.0, 360.0, "deg")?;
            let upper = c.range(&format!("{field}[1]"), *upper, -360.0, 360.0, "deg")?;
            if lower >= upper {
                return Err(c.error(&field, format!("lower {lower} must be less than upper {upper} (deg)")));
            }
            joint_limits.push((name.clone(), lower.to_radians(), upper.to_radians()));
        }
        let mut package_paths = Vec::new();
        for (k, dir) in raw.robot.package_path.iter().flatten().enumerate() {
            if dir.trim().is_empty() {
                return Err(c.error(
                    &format!("robot.package_path[{k}]"),
                    "is empty: give a folder holding ROS packages, or a package's own folder".into(),
                ));
            }
            let folder = base.join(dir);
            if !folder.is_dir() {
                return Err(c.error(
                    &format!("robot.package_path[{k}]"),
                    format!("folder '{}' does not exist", folder.display()),
                ));
            }
            package_paths.push(folder);
        }
        Ok(Config {
            file: file.to_path_buf(),
            urdf,
            foot_radius,
            knee_bend,
            joint_limits,
            package_paths,
            gait: QuinticGait { step_length, step_height, period, duty },
            pattern,
            placement,
            duration,
            startup,
            body_height,
            control_rate,
            vtc,
            olc,
            safe_kd,
            watchdog_ticks,
            recovery_blend,
            stance_load,
            stand_kd_max,
            posture,
            fall,
            estimator,
            sensors,
            workspace,
            physics,
            world,
            command,
            text: text.to_string(),
        })
    }
}
