//! The run configuration (`assets/quadvtc.toml`): parsed with serde + toml, unknown fields
//! refused, every value range-checked.
//!
//! The file speaks the paper's units (mm, degrees) because people write it; [`Config`] holds SI.
//! Every error names the file, the field, the bad value and the allowed range.

use crate::paper::kinematics::KneeBend;
use crate::paper::trajectory::{GaitPattern, GaitSchedule, QuinticGait};
use std::fmt;
use std::path::{Path, PathBuf};

/// A configuration problem, naming where it is.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    pub file: PathBuf,
    /// Dotted path of the field, e.g. `gait.step_length_mm` (empty when the file as a whole is bad).
    pub field: String,
    pub problem: String,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.field.is_empty() {
            write!(f, "{}: {}", self.file.display(), self.problem)
        } else {
            write!(f, "{}: field `{}`: {}", self.file.display(), self.field, self.problem)
        }
    }
}

impl std::error::Error for ConfigError {}

mod fall_file;
mod file;
mod placement_file;
mod toml_error;
mod world_file;
pub use toml_error::{describe_toml_error, describe_toml_error_in};
pub use world_file::read_height_map;

/// The longest run a config allows (`gait.duration_s`), s.
pub const MAX_DURATION_S: f64 = 3600.0;

/// PD gains per joint kind (side swing, hip, knee).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointGains {
    /// N·m/rad.
    pub kp: [f64; 3],
    /// N·m·s/rad.
    pub kd: [f64; 3],
}

/// Sensor model settings, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorConfig {
    pub seed: u64,
    pub encoder_counts_per_rev: u32,
    /// rad (1σ).
    pub encoder_noise: f64,
    /// rad/s (1σ).
    pub gyro_noise: f64,
    /// rad/s, bias magnitude per axis.
    pub gyro_bias: f64,
    /// m/s² (1σ).
    pub accel_noise: f64,
    /// N: a foot is in contact above this normal force.
    pub contact_force_threshold: f64,
}

/// The physics engine a run steps its world with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Engine {
    /// rapier3d (f64), the default.
    Rapier,
    /// MuJoCo 3.17, in a build with the physics crate's `mujoco` feature.
    Mujoco,
}

impl Engine {
    pub const ALL: [Engine; 2] = [Engine::Rapier, Engine::Mujoco];

    /// The name configs and the command line use.
    pub fn name(self) -> &'static str {
        match self {
            Engine::Rapier => "rapier",
            Engine::Mujoco => "mujoco",
        }
    }
}

impl std::fmt::Display for Engine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Engine {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Engine::ALL.into_iter().find(|e| e.name() == s).ok_or_else(|| format!("'{s}' is not one of rapier, mujoco"))
    }
}

/// The simulated world, for the physics process and the in-process stack.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhysicsConfig {
    /// Which engine steps it.
    pub engine: Engine,
    /// Velocity-solver iterations per step (rapier's `num_solver_iterations`: its substeps).
    pub solver_iterations: usize,
    /// Position-stabilization iterations per solver iteration (rapier's
    /// `num_internal_stabilization_iterations`).
    pub stabilization_iterations: usize,
    /// Coulomb friction coefficient of the feet on the ground (the terrain's, unless
    /// `terrain.friction` says otherwise).
    pub friction: f64,
    /// Every link's mass and inertia in the simulator, times this (the controller's model keeps
    /// the URDF's).
    pub mass_scale: f64,
    /// Every joint's effort limit in the simulator, times this (weaker or stronger motors).
    pub effort_scale: f64,
    /// MuJoCo only: each joint's armature (reflected rotor inertia), kg·m² (docs/engines.md).
    pub armature: f64,
    /// MuJoCo only: the ground's torsional friction per unit of its sliding friction, m (a foot's
    /// resistance to spinning about the contact normal). The default, 0.005, is MuJoCo's own; 0:
    /// none, as in rapier (docs/engines.md, "Torsional friction").
    pub torsional_friction_per_mu: f64,
}

impl PhysicsConfig {
    /// `assets/quadvtc.toml`'s `[physics]` (and the values of a file without one).
    pub const SHIPPED: PhysicsConfig = PhysicsConfig {
        engine: Engine::Rapier,
        solver_iterations: 2,
        stabilization_iterations: 1,
        friction: 0.9,
        mass_scale: 1.0,
        effort_scale: 1.0,
        armature: 1e-3,
        torsional_friction_per_mu: 0.005,
    };
}

/// Monte Carlo workspace settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorkspaceConfig {
    pub samples: usize,
    pub seed: u64,
    /// Points per gait cycle in the feasibility check.
    pub feasibility_samples: usize,
}

/// The validated configuration, SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    /// Where it was loaded from.
    pub file: PathBuf,
    /// The URDF, resolved relative to the config file.
    pub urdf: PathBuf,
    /// The contact sphere's radius of feet that have no sphere collision, m (`None`: the
    /// loader's, from the foot's collision geometry).
    pub foot_radius: Option<f64>,
    /// Folders searched for `package://` meshes, resolved relative to the config file.
    pub package_paths: Vec<PathBuf>,
    /// Which way each leg's knee bends (lf, rf, lh, rh; `None`: the loader's, from the URDF).
    pub knee_bend: Option<[KneeBend; 4]>,
    /// `robot.joint_limits_deg`: URDF joint name and its range in the URDF's angle, rad.
    pub joint_limits: Vec<(String, f64, f64)>,
    pub gait: QuinticGait,
    /// Which leg swings when.
    pub pattern: GaitPattern,
    /// Where the feet land and how they stand (`[gait.placement]`).
    pub placement: crate::control::footholds::PlacementSettings,
    /// Length of a run, s.
    pub duration: f64,
    /// Start-up phase before walking (the paper's first 0.5 s), s.
    pub startup: f64,
    /// Nominal body height above the foot-sphere centres, m.
    pub body_height: f64,
    /// Control rate, Hz.
    pub control_rate: f64,
    pub vtc: JointGains,
    pub olc: JointGains,
    /// Damping of the safe mode, N·m·s/rad.
    pub safe_kd: [f64; 3],
    /// A set-point older than this many ticks puts the controller in safe damping mode.
    pub watchdog_ticks: u32,
    /// After an outage, the time over which the controller blends its set-point in from where
    /// the joints are, s (0: no blend). At most the start-up time.
    pub recovery_blend: f64,
    /// Share of the robot's weight the stance legs' joints carry by feed-forward (`τ = −Jᵀ·F`),
    /// added to the PD law of both controllers; 0: eq. 34 alone.
    pub stance_load: f64,
    /// The most a stand on command damps each joint kind (side swing, hip, knee) at, N·m·s/rad;
    /// `None`: each kind's stability limit on the robot ([`crate::run::rules::damping_limit`]).
    pub stand_kd_max: Option<[f64; 3]>,
    /// Posture control (VTC only).
    pub posture: crate::control::planner::PostureGains,
    /// When the robot has fallen, and the crouch it then goes to (`[control.fall]`).
    pub fall: crate::control::fall::FallSettings,
    pub estimator: crate::control::estimator::EstimatorGains,
    pub sensors: SensorConfig,
    pub workspace: WorkspaceConfig,
    pub physics: PhysicsConfig,
    /// The terrain, pushes and payload (the simulator's only): flat and undisturbed by default.
    pub world: crate::world::WorldConfig,
    /// How velocity commands are followed.
    pub command: crate::control::command::CommandSettings,
    /// The text it was read from: a live parameter change edits it and checks it again
    /// ([`crate::run::params`]).
    pub text: String,
}

impl Config {
    /// The control period, s: one tick of the run.
    pub fn dt(&self) -> f64 {
        1.0 / self.control_rate
    }

    /// The robot this configuration names, with its settings applied (`robot.foot_radius_mm`,
    /// `robot.package_path`, `robot.joint_limits_deg`, `robot.knee_bend`).
    pub fn load_robot(&self) -> Result<crate::robot::RobotModel, crate::robot::RobotError> {
        let mut robot = crate::robot::RobotModel::from_urdf_file_with_packages(&self.urdf, &self.package_paths)?;
        if let Some(r) = self.foot_radius {
            robot.set_contact_radius(r);
        }
        for (name, lower, upper) in &self.joint_limits {
            let found = robot
                .legs
                .iter()
                .enumerate()
                .find_map(|(i, leg)| leg.joint_names.iter().position(|n| n == name).map(|k| (i, k)));
            let Some((i, k)) = found else {
                let names: Vec<&str> =
                    robot.legs.iter().flat_map(|l| l.joint_names.iter().map(String::as_str)).collect();
                return Err(crate::robot::RobotError {
                    file: self.file.clone(),
                    element: format!("robot.joint_limits_deg.{name}"),
                    problem: format!(
                        "{} has no leg joint of that name; its leg joints are {}",
                        self.urdf.display(),
                        names.join(", ")
                    ),
                });
            };
            robot.legs[i].set_urdf_range(k, *lower, *upper, crate::robot::RangeSource::Config);
        }
        if let Some(bends) = self.knee_bend {
            for (leg, bend) in robot.legs.iter_mut().zip(bends) {
                leg.set_knee_bend(bend);
            }
        }
        Ok(robot)
    }

    /// The gait's timing for all four legs.
    pub fn gait_schedule(&self) -> GaitSchedule {
        GaitSchedule { gait: self.gait, pattern: self.pattern }
    }

    /// Read, parse and validate a configuration file.
    pub fn load(path: &Path) -> Result<Config, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError {
            file: path.to_path_buf(),
            field: String::new(),
            problem: format!("cannot read the configuration: {e}"),
        })?;
        Self::parse(&text, path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped_path() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/quadvtc.toml")
    }

    fn shipped_text() -> String {
        std::fs::read_to_string(shipped_path()).unwrap()
    }

    fn parse_modified(from: &str, to: &str) -> Result<Config, ConfigError> {
        let text = shipped_text();
        assert!(text.contains(from), "the shipped config has no `{from}`");
        Config::parse(&text.replacen(from, to, 1), Path::new("/tmp/test.toml"))
    }

    #[test]
    fn shipped_config_loads_in_si() {
        let c = Config::load(&shipped_path()).unwrap();
        assert_eq!(c.gait.step_length, 0.030);
        assert_eq!(c.gait.step_height, 0.010);
        assert_eq!((c.gait.period, c.gait.duty, c.duration, c.startup), (1.0, 0.5, 10.0, 0.5));
        assert!(c.urdf.ends_with("quadvtc.urdf") && c.urdf.exists(), "{:?}", c.urdf);
    }

    #[test]
    fn package_paths_are_the_files_and_a_missing_folder_is_named() {
        let c = parse_modified("urdf = \"quadvtc.urdf\"", "urdf = \"quadvtc.urdf\"\npackage_path = [\".\"]").unwrap();
        assert_eq!(c.package_paths, vec![PathBuf::from("/tmp/.")]);
        let e = parse_modified(
            "urdf = \"quadvtc.urdf\"",
            "urdf = \"quadvtc.urdf\"\npackage_path = [\".\", \"no/such/dir\"]",
        )
        .unwrap_err();
        assert_eq!(e.field, "robot.package_path[1]");
        assert!(e.to_string().contains("/tmp/no/such/dir") && e.to_string().contains("does not exist"), "{e}");
    }

    #[test]
    fn out_of_range_values_name_file_field_value_and_range() {
        let e = parse_modified("step_length_mm = 30.0", "step_length_mm = -5.0").unwrap_err();
        let text = e.to_string();
        assert_eq!(e.field, "gait.step_length_mm");
        assert!(text.contains("/tmp/test.toml") && text.contains("-5") && text.contains("[0, 500] mm"), "{text}");

        let e = parse_modified("duty = 0.5", "duty = 0.2").unwrap_err();
        assert_eq!(e.field, "gait.duty");
        let e = parse_modified("period_s = 1.0", "period_s = nan").unwrap_err();
        assert_eq!(e.field, "gait.period_s");
        assert!(e.to_string().contains("NaN"), "{e}");
        let e = parse_modified("body_height_mm = 190.5256", "body_height_mm = 1e300").unwrap_err();
        assert_eq!(e.field, "stance.body_height_mm");
        let e = parse_modified("startup_s = 0.5", "startup_s = 20.0").unwrap_err();
        assert_eq!(e.field, "gait.startup_s");
        let e = parse_modified("watchdog_ticks = 3", "watchdog_ticks = 0").unwrap_err();
        assert_eq!(e.field, "control.watchdog_ticks");
        let e = parse_modified("recovery_blend_s = 0.5", "recovery_blend_s = 0.6").unwrap_err();
        assert_eq!(e.field, "control.recovery_blend_s");
        assert!(e.to_string().contains("gait.startup_s = 0.5"), "{e}");
        let e = parse_modified("stance_load = 0.0", "stance_load = 0.0\nstand_kd_max = [0.2, -0.1, 0.2]").unwrap_err();
        assert_eq!(e.field, "control.stand_kd_max[1]");
        assert!(e.to_string().contains("-0.1") && e.to_string().contains("N·m·s/rad"), "{e}");
        let e = parse_modified("recovery_kp = 5.0", "recovery_kp = -1.0").unwrap_err();
        assert_eq!(e.field, "estimator.recovery_kp");
        let e = parse_modified("recovery_time_s = 0.5", "recovery_time_s = inf").unwrap_err();
        assert_eq!(e.field, "estimator.recovery_time_s");
        let e = parse_modified("samples = 100000", "samples = 0").unwrap_err();
        assert_eq!(e.field, "workspace.samples");
        let e = parse_modified("encoder_counts_per_rev = 4096", "encoder_counts_per_rev = 3").unwrap_err();
        assert_eq!(e.field, "sensors.encoder_counts_per_rev");
        let e = parse_modified("urdf = \"quadvtc.urdf\"", "urdf = \"\"").unwrap_err();
        assert_eq!(e.field, "robot.urdf");
        let e = parse_modified("stabilization_iterations = 1", "stabilization_iterations = 0").unwrap_err();
        assert_eq!(e.field, "physics.stabilization_iterations");
    }

    #[test]
    fn foot_placement_and_the_posture_reference_are_read_and_checked() {
        let c = parse_modified("mode = \"paper\"", "mode = \"placed\"\nreach_down_limit_mm = 20.0").unwrap();
        assert_eq!(c.placement.mode, crate::control::footholds::PlacementMode::Placed);
        assert_eq!(c.placement.reach_down_limit, 0.020);
        // The rest from the stance and the gait: k = 0.25·√(h/g), grace a quarter swing.
        assert!((c.placement.feedback - 0.25 * (0.1905256f64 / 9.81).sqrt()).abs() < 1e-12);
        assert_eq!(c.placement.touch_down_grace, 0.125);
        // The landing point's rate along the heading, 2h/T_sw (the paper's swing is 0.5 s).
        assert!((c.placement.landing_rate - 2.0 * 0.1905256 / 0.5).abs() < 1e-12);
        let e = parse_modified("mode = \"paper\"", "mode = \"placed\"\nlanding_rate_mps = -0.1").unwrap_err();
        assert_eq!(e.field, "gait.placement.landing_rate_mps");
        // The stance at the commanded speed unless a share is given way to; a share is 0–1.
        assert_eq!(c.placement.stance_follow, 0.0);
        let c = parse_modified("mode = \"paper\"", "mode = \"placed\"\nstance_follow = 0.25").unwrap();
        assert_eq!(c.placement.stance_follow, 0.25);
        let e = parse_modified("mode = \"paper\"", "mode = \"placed\"\nstance_follow = 1.5").unwrap_err();
        assert_eq!(e.field, "gait.placement.stance_follow");
        let e = parse_modified("mode = \"paper\"", "mode = \"raibert\"").unwrap_err();
        assert_eq!(e.field, "gait.placement.mode");
        assert!(e.to_string().contains("'raibert' is not one of paper, placed"), "{e}");
        let e = parse_modified("mode = \"paper\"", "mode = \"placed\"\nfeedback_s = -1.0").unwrap_err();
        assert_eq!(e.field, "gait.placement.feedback_s");
        let e = parse_modified("reference = \"level\"", "reference = \"ground\"").unwrap_err();
        assert_eq!(e.field, "control.posture.reference");
        assert!(e.to_string().contains("not one of level, terrain"), "{e}");
    }

    #[test]
    fn per_joint_gain_errors_name_the_index() {
        let text = shipped_text();
        let start = text.find("[control.vtc]").unwrap();
        let kp_at = start + text[start..].find("kp = [").unwrap();
        let end = kp_at + text[kp_at..].find(']').unwrap() + 1;
        let modified = format!("{}kp = [10.0, -1.0, 10.0]{}", &text[..kp_at], &text[end..]);
        let e = Config::parse(&modified, Path::new("x.toml")).unwrap_err();
        assert_eq!(e.field, "control.vtc.kp[1]");
    }

    #[test]
    fn wrong_types_unknown_and_missing_fields_are_parse_errors_naming_the_key() {
        let e = parse_modified("period_s = 1.0", "period_s = \"one\"").unwrap_err();
        assert!(e.to_string().contains("period_s"), "{e}");
        let e = parse_modified("[gait]", "[gait]\nstep_lenght_mm = 3.0").unwrap_err();
        assert!(e.to_string().contains("unknown field") && e.to_string().contains("step_lenght_mm"), "{e}");
        let e = parse_modified("duty = 0.5\n", "").unwrap_err();
        assert!(e.to_string().contains("missing field") && e.to_string().contains("duty"), "{e}");
        let e = Config::parse("this is = = not toml", Path::new("bad.toml")).unwrap_err();
        assert!(e.to_string().starts_with("bad.toml: "), "{e}");
    }

    #[test]
    fn missing_file_is_named() {
        let e = Config::load(Path::new("/nonexistent/quadvtc.toml")).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/quadvtc.toml") && e.to_string().contains("cannot read"), "{e}");
    }

    #[test]
    fn the_gait_pattern_is_read_and_checked() {
        assert_eq!(
            parse_modified("pattern = \"trot\"", "pattern = \"walk\"\nphase_offsets = [0.0, 0.5, 0.5, 0.0]")
                .unwrap_err()
                .field,
            "gait.phase_offsets"
        );
        let c = parse_modified("pattern = \"trot\"", "pattern = \"custom\"\nphase_offsets = [0.0, 0.5, 0.25, 0.75]")
            .unwrap();
        assert_eq!(c.pattern, GaitPattern::Custom([0.0, 0.5, 0.25, 0.75]));
        let e = parse_modified("pattern = \"trot\"", "pattern = \"custom\"\nphase_offsets = [0.0, 1.0, 0.5, 0.5]")
            .unwrap_err();
        assert!(
            e.field == "gait.phase_offsets"
                && e.to_string().contains("rf: value 1 is outside the allowed range [0, 1)"),
            "{e}"
        );
        assert_eq!(
            parse_modified("pattern = \"trot\"", "pattern = \"custom\"").unwrap_err().field,
            "gait.phase_offsets"
        );
        let e = parse_modified("pattern = \"trot\"", "pattern = \"gallop\"").unwrap_err();
        assert!(
            e.field == "gait.pattern" && e.to_string().contains("'gallop' is not one of trot, pace, walk, custom"),
            "{e}"
        );
        // All four feet up at once: refused, with where in the cycle.
        let e = parse_modified("pattern = \"trot\"", "pattern = \"custom\"\nphase_offsets = [0.0, 0.0, 0.0, 0.0]")
            .unwrap_err();
        assert!(
            e.field == "gait.duty" && e.to_string().contains("only 0 of 4 feet are on the ground at 0.000 s"),
            "{e}"
        );
        assert_eq!(parse_modified("pattern = \"trot\"", "pattern = \"walk\"").unwrap().pattern, GaitPattern::Walk);
    }
}
