//! A run configuration for any robot from its URDF: every robot-dependent setting gets a default
//! derived from the robot, everything else the shipped defaults, and a user's file (which may
//! hold only what it changes) goes over both. Each value's source is kept: the URDF, the
//! defaults, or the file.
//!
//! The defaults are the shipped configuration (`assets/quadvtc.toml`, its comments kept, so
//! `quadvtc init` writes a commented file). The robot-dependent values scale from the shipped
//! robot (leg `L = L2 + L3` = 0.22 m, mass `m` = 1.885 kg), for which they reproduce its file's
//! stance, step length and gains (but the damping: the cap below gives 0.243 instead of the tuned
//! 0.3 N·m·s/rad). The gait is not the paper's slow one but a trot that walks (docs/robots.md):
//! - stance height `h`: the paper's check pose (hip 30°, knee −60°), `L·cos 30°` (plus a hip
//!   axis's drop below the side-swing axis);
//! - step length: 30 mm × `L / 0.22 m`; step height: `0.12·h`; both shrunk until the planned
//!   gait keeps inside the joint limits (the Monte Carlo feasibility check);
//! - gait period: a stance of `1.0·√(h/g)`, i.e. `T = √(h/g) / duty`. On two feet the body
//!   is an inverted pendulum about the stance diagonal with time constant `√(h/g)`: the longer
//!   the stance against it, the more the body turns toward a swing foot before it lands (the
//!   paper's 1-s period is 3.6 of them on its robot, 0.5 s of stance);
//! - the stance-load feed-forward on (`control.stance_load = 1`): the stance legs carry the
//!   weight, so that the swing legs come off the ground;
//! - joint stiffness (both controllers): 20 N·m/rad × `m·L / (1.885 kg · 0.22 m)` (the torque
//!   that holds the weight grows with both), damping and the safe damping likewise times
//!   `√(L / 0.22 m)` (the leg's time constant), at most `I/dt` (`I` the lightest joint's
//!   inertia about its axis, `dt` the control period: what the discrete law holds);
//! - MuJoCo's joint armature (a URDF has no rotors): `2·dt` times that damping, before any tuned
//!   factor on it, which keeps the delayed damping at half its stability limit on any link
//!   (`rules::armature_for_damping`);
//! - the posture loop's integral gain: 30/s ÷ `√(L / 0.22 m)` (one gait period's worth);
//! - the contact threshold of the sensor model: 1 N × `m / 1.885 kg`.

use super::rules::Rules;
use super::rules::{armature_for_damping, damping_cap_share, lightest_joint_inertia};
use crate::config::{Config, ConfigError};
use crate::paper::posture::NominalStance;
use crate::paper::trajectory::{GaitSchedule, QuinticGait};
use crate::robot::RobotModel;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use toml_edit::{value, Array, DocumentMut, Item, TableLike};

/// The shipped defaults, with their comments.
const DEFAULTS: &str = include_str!("../../../assets/quadvtc.toml");

/// Fields a file may set that the defaults leave out (they have no default value).
const OPTIONAL_FIELDS: [&str; 21] = [
    "robot.foot_radius_mm",
    "robot.package_path",
    "robot.knee_bend",
    "gait.phase_offsets",
    "physics.mass_scale",
    "physics.effort_scale",
    "gait.placement.feedback_s",
    "gait.placement.reach_down_speed_mps",
    "gait.placement.reach_down_limit_mm",
    "gait.placement.touch_down_grace_s",
    "gait.placement.height_time_constant_s",
    "gait.placement.max_offset_mm",
    "gait.placement.landing_rate_mps",
    "gait.placement.stance_follow",
    "control.stand_kd_max",
    "control.fall.enabled",
    "control.fall.max_tilt_deg",
    "control.fall.min_height_mm",
    "control.fall.confirm_s",
    "control.fall.crouch_s",
    "control.fall.crouch_height_mm",
];

/// What the derived trot sets that is the same for every robot.
const NOT_FROM_THE_URDF: [&str; 3] = ["gait.duty", "gait.placement.mode", "control.posture.reference"];

/// The world's sections (`crate::world`): nothing in them is derived from the robot, so a
/// user's file brings them whole.
const WORLD_SECTIONS: [&str; 4] = ["terrain", "push", "pushes", "payload"];

/// A height map's path, relative to the file that names it: made absolute like the URDF's.
fn absolute_height_map(document: &mut DocumentMut, file: &Path) {
    if let Some(item) = slot(document, "terrain.heightmap.file") {
        *item = absolute_paths(item.clone(), file);
    }
}

/// The shipped robot the rules scale from.
const REFERENCE_LEG_M: f64 = 0.22;
const REFERENCE_MASS_KG: f64 = 1.885;

/// Where a value of the resolved configuration came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Source {
    /// Derived from the robot's URDF.
    Urdf,
    /// The shipped default (the same for every robot).
    Default,
    /// The user's configuration file.
    File,
    /// A command-line option (`--package-path`).
    Option,
}

/// A resolved configuration document and where each of its values came from.
#[derive(Debug, Clone)]
pub struct DerivedConfig {
    document: DocumentMut,
    /// Dotted field path → source, for every value.
    pub sources: BTreeMap<String, Source>,
    /// The text of the file merged over the derivation ([`DerivedConfig::with_file`]), where its
    /// errors are placed.
    written: Option<String>,
}

fn error(file: &Path, field: &str, problem: String) -> ConfigError {
    ConfigError { file: file.to_path_buf(), field: field.to_string(), problem }
}

fn leaves(table: &dyn TableLike, prefix: &str, out: &mut Vec<(String, Item)>) {
    for (key, item) in table.iter() {
        let path = if prefix.is_empty() { key.to_string() } else { format!("{prefix}.{key}") };
        match item.as_table_like() {
            Some(inner) => leaves(inner, &path, out),
            None => out.push((path, item.clone())),
        }
    }
}

fn read_document(file: &Path) -> Result<DocumentMut, ConfigError> {
    let text =
        std::fs::read_to_string(file).map_err(|e| error(file, "", format!("cannot read the configuration: {e}")))?;
    text.parse().map_err(|e: toml_edit::TomlError| error(file, "", e.to_string().replace('\n', " ")))
}

/// `robot.urdf` of a document read from `file`, resolved against the file's folder.
fn urdf_of(document: &DocumentMut, file: &Path) -> Option<PathBuf> {
    let urdf = document.get("robot")?.get("urdf")?.as_str()?;
    let joined = file.parent().unwrap_or(Path::new(".")).join(urdf);
    Some(std::path::absolute(&joined).unwrap_or(joined))
}

/// The URDF a (possibly partial) config file names, if it names one.
pub fn urdf_named_by(file: &Path) -> Result<Option<PathBuf>, ConfigError> {
    Ok(urdf_of(&read_document(file)?, file))
}

/// A path (or array of paths) of a document read from `file`, resolved against its folder.
fn absolute_paths(item: Item, file: &Path) -> Item {
    let base = file.parent().unwrap_or(Path::new("."));
    let absolute = |p: &str| std::path::absolute(base.join(p)).unwrap_or_else(|_| base.join(p)).display().to_string();
    if let Some(p) = item.as_str() {
        return value(absolute(p));
    }
    match item.as_array() {
        Some(list) => {
            value(list.iter().map(|v| v.as_str().map_or_else(|| v.clone(), |p| absolute(p).into())).collect::<Array>())
        }
        None => item,
    }
}

fn slot<'a>(document: &'a mut DocumentMut, path: &str) -> Option<&'a mut Item> {
    let mut item = document.as_item_mut();
    for key in path.split('.') {
        item = item.as_table_like_mut()?.get_mut(key)?;
    }
    Some(item)
}

/// Three significant digits: derived gains print as people would write them.
fn round3(x: f64) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let digits = 2 - x.abs().log10().floor() as i32;
    let scale = 10f64.powi(digits);
    (x * scale).round() / scale
}

fn triple(x: f64) -> Item {
    let mut a = Array::new();
    for _ in 0..3 {
        a.push(x);
    }
    value(a)
}

impl DerivedConfig {
    /// The defaults for the robot in `urdf` (loaded and checked here).
    pub fn for_urdf(urdf: &Path) -> Result<DerivedConfig, ConfigError> {
        let robot = RobotModel::from_urdf_file(urdf).map_err(|e| error(&e.file, "", e.what()))?;
        let absolute = std::path::absolute(urdf).unwrap_or_else(|_| urdf.to_path_buf());
        Self::for_robot(&robot, &absolute)
    }

    /// The defaults for `robot`, loaded from `urdf`.
    pub fn for_robot(robot: &RobotModel, urdf: &Path) -> Result<DerivedConfig, ConfigError> {
        Self::for_robot_with(robot, urdf, &Rules::default())
    }

    /// The configuration `rules` derive for `robot`, loaded from `urdf`.
    pub fn for_robot_with(robot: &RobotModel, urdf: &Path, rules: &Rules) -> Result<DerivedConfig, ConfigError> {
        let mut document: DocumentMut = DEFAULTS.parse().expect("the shipped defaults are valid TOML");
        let mut all = Vec::new();
        leaves(document.as_table(), "", &mut all);
        let mut sources: BTreeMap<String, Source> = all.into_iter().map(|(k, _)| (k, Source::Default)).collect();
        let leg = robot.legs.iter().map(|l| l.lengths.l2 + l.lengths.l3).fold(f64::INFINITY, f64::min);
        let (s_l, s_m) = (leg / REFERENCE_LEG_M, robot.total_mass / REFERENCE_MASS_KG);
        let body_height = rules.body_height(robot);
        let duty = 0.5;
        let (mut step_length, mut step_height) = (0.030 * s_l, rules.step_height_per_stance_height * body_height);
        let period =
            round3(rules.stance_per_pendulum_time * (body_height / crate::control::stance_load::GRAVITY).sqrt() / duty);
        // The planned gait must stay inside the joint limits: shrink the step until it does.
        let stance = NominalStance::below_hips(robot, body_height);
        let mut fits = false;
        for _ in 0..12 {
            let schedule = GaitSchedule::trot(QuinticGait { step_length, step_height, period, duty });
            if crate::paper::workspace::gait_feasibility(robot, &stance, &schedule, 1000).is_ok() {
                fits = true;
                break;
            }
            step_length *= 0.8;
            step_height *= 0.8;
        }
        if !fits {
            return Err(error(&robot.source, "", format!("no trot fits the joint limits at the derived stance height {:.1} mm (leg {:.1} mm): set stance.body_height_mm, gait.step_length_mm and gait.step_height_mm in a config file", body_height * 1e3, leg * 1e3)));
        }
        // The joints are driven at the control rate: a damping gain above I/dt (I the lightest
        // joint's inertia about its axis, dt the control period) is past what the discrete law
        // holds once the torque does not saturate (Solo-12, 1000 N·m in its URDF, shook itself
        // off the ground within 20 ms at 1.3 I/dt and trotted at 0.65).
        let dt = 1.0 / 1000.0;
        let lightest = lightest_joint_inertia(robot, body_height).into_iter().fold(f64::INFINITY, f64::min);
        let damping_cap = if lightest > 0.0 && lightest.is_finite() { lightest / dt } else { f64::INFINITY };
        let damping_cap = damping_cap * damping_cap_share(robot);
        let stiffness = round3(20.0 * s_m * s_l * rules.stiffness_factor);
        let rule_damping = (0.3 * s_m * s_l * s_l.sqrt()).min(damping_cap);
        let damping = round3(rule_damping * rules.damping_factor);
        // The plant's rotors, from the damping the robot's rules give (not a tuned factor on it:
        // a candidate's gain must not change the robot it runs on).
        let armature = round3(armature_for_damping(rule_damping, dt));
        let safe_damping = round3((0.2 * s_m * s_l * s_l.sqrt()).min(damping_cap));
        let derived: [(&str, Item); 17] = [
            ("robot.urdf", value(urdf.display().to_string())),
            ("stance.body_height_mm", value((body_height * 1e7).round() / 1e4)),
            ("gait.step_length_mm", value(round3(step_length * 1e3))),
            ("gait.step_height_mm", value(round3(step_height * 1e3))),
            ("gait.period_s", value(period)),
            ("control.stance_load", value(rules.stance_load)),
            ("control.vtc.kp", triple(stiffness)),
            ("control.vtc.kd", triple(damping)),
            ("control.olc.kp", triple(stiffness)),
            ("control.olc.kd", triple(damping)),
            ("control.safe_kd", triple(safe_damping)),
            ("physics.armature_kgm2", value(armature)),
            ("control.posture.ki", value(round3(30.0 / s_l.sqrt()))),
            ("sensors.contact_force_threshold_n", value(round3(s_m))),
            ("gait.duty", value(duty)),
            ("gait.placement.mode", value("placed")),
            ("control.posture.reference", value("terrain")),
        ];
        for (path, item) in derived {
            let target = slot(&mut document, path).unwrap_or_else(|| panic!("the shipped defaults have `{path}`"));
            // Keep the line's comment: replace the value, not its decoration.
            let decor = target.as_value().map(|v| v.decor().clone());
            *target = item;
            if let (Some(decor), Some(v)) = (decor, target.as_value_mut()) {
                *v.decor_mut() = decor;
                if !NOT_FROM_THE_URDF.contains(&path) {
                    v.decor_mut().set_suffix(" # from the URDF");
                }
            }
            if !NOT_FROM_THE_URDF.contains(&path) {
                sources.insert(path.to_string(), Source::Urdf);
            }
        }
        Ok(DerivedConfig { document, sources, written: None })
    }

    /// `file`'s values over these: it may hold any subset of the fields; a field the defaults
    /// do not have is an error naming the file and the field.
    pub fn with_file(mut self, file: &Path) -> Result<DerivedConfig, ConfigError> {
        let mut user = read_document(file)?;
        self.written = std::fs::read_to_string(file).ok();
        absolute_height_map(&mut user, file);
        for section in WORLD_SECTIONS {
            if let Some(item) = user.remove(section) {
                self.document.insert(section, item);
                self.sources.insert(section.to_string(), Source::File);
            }
        }
        // Keyed by the robot's joint names, so it too comes whole.
        let limits =
            user.get_mut("robot").and_then(|r| r.as_table_like_mut()).and_then(|r| r.remove("joint_limits_deg"));
        if let Some(item) = limits {
            if let Some(robot) = self.document.get_mut("robot").and_then(|r| r.as_table_like_mut()) {
                robot.insert("joint_limits_deg", item);
                self.sources.insert("robot.joint_limits_deg".to_string(), Source::File);
            }
        }
        let mut values = Vec::new();
        leaves(user.as_table(), "", &mut values);
        for (path, item) in values {
            if slot(&mut self.document, &path).is_none() && OPTIONAL_FIELDS.contains(&path.as_str()) {
                let (table, key) = path.rsplit_once('.').expect("optional fields are in a table");
                if let Some(t) = slot(&mut self.document, table).and_then(|t| t.as_table_like_mut()) {
                    t.insert(key, value(0));
                }
            }
            let Some(target) = slot(&mut self.document, &path) else {
                return Err(error(file, &path, "unknown field (the fields are those of assets/quadvtc.toml)".into()));
            };
            // Relative paths are the file's: resolve them before the document moves.
            let item = match path.as_str() {
                "robot.urdf" | "robot.package_path" => absolute_paths(item, file),
                _ => item,
            };
            *target = item;
            self.sources.insert(path, Source::File);
        }
        Ok(self)
    }

    /// A complete configuration file as it is (every value its own), its URDF path made
    /// absolute so that the document can be written anywhere.
    pub fn from_file(file: &Path) -> Result<DerivedConfig, ConfigError> {
        let mut document = read_document(file)?;
        for key in ["urdf", "package_path"] {
            if let Some(item) = document.get_mut("robot").and_then(|r| r.get_mut(key)) {
                *item = absolute_paths(item.clone(), file);
            }
        }
        absolute_height_map(&mut document, file);
        let mut all = Vec::new();
        leaves(document.as_table(), "", &mut all);
        Ok(DerivedConfig {
            document,
            sources: all.into_iter().map(|(k, _)| (k, Source::File)).collect(),
            written: None,
        })
    }

    /// `dirs` searched for `package://` meshes before the file's `robot.package_path` (the
    /// command line's `--package-path`), made absolute.
    pub fn with_package_paths(mut self, dirs: &[PathBuf]) -> DerivedConfig {
        if dirs.is_empty() {
            return self;
        }
        let mut all = Array::new();
        for dir in dirs {
            all.push(std::path::absolute(dir).unwrap_or_else(|_| dir.clone()).display().to_string());
        }
        if let Some(old) = self.document.get("robot").and_then(|r| r.get("package_path")).and_then(|p| p.as_array()) {
            all.extend(old.iter().cloned());
        }
        self.document["robot"]["package_path"] = value(all);
        self.sources.insert("robot.package_path".into(), Source::Option);
        self
    }

    /// The physics engine the command line asked for (`--engine`), over the file's.
    pub fn with_engine(self, engine: crate::config::Engine) -> DerivedConfig {
        self.with_physics_option("engine", value(engine.name()))
    }

    /// The ground's torsional friction per unit of μ (m) a caller asked for, over the file's
    /// (`quadvtc bench --only engines` runs MuJoCo with point contacts too).
    pub fn with_torsional_friction(self, per_mu_m: f64) -> DerivedConfig {
        self.with_physics_option("torsional_friction_per_mu_m", value(per_mu_m))
    }

    /// The sensors' noise seed a caller asked for, over the file's (`quadvtc robustness
    /// --seeds` maps the same campaign at several).
    pub fn with_sensor_seed(self, seed: u64) -> DerivedConfig {
        self.with_option("sensors", "seed", value(seed as i64))
    }

    /// `[physics] key = item`, set by an option over the file.
    fn with_physics_option(self, key: &str, item: toml_edit::Item) -> DerivedConfig {
        self.with_option("physics", key, item)
    }

    /// `[section] key = item`, set by an option over the file.
    fn with_option(mut self, section: &str, key: &str, item: toml_edit::Item) -> DerivedConfig {
        if self.document.get(section).and_then(|p| p.as_table_like()).is_none() {
            self.document[section] = toml_edit::table();
        }
        self.document[section][key] = item;
        self.sources.insert(format!("{section}.{key}"), Source::Option);
        self
    }

    /// Check the document as a config file named `name` (in messages) is checked.
    pub fn load(&self, name: &Path) -> Result<Config, ConfigError> {
        Config::parse_merged(&self.text(), name, self.written.as_deref())
    }

    /// The URDF this configuration names.
    pub fn urdf(&self) -> PathBuf {
        PathBuf::from(self.document["robot"]["urdf"].as_str().unwrap_or_default())
    }

    /// The document as TOML text (comments of the defaults kept).
    pub fn text(&self) -> String {
        self.document.to_string()
    }

    /// Write the document to `path` and load it, checked as any config file is.
    pub fn write_and_load(&self, path: &Path) -> Result<Config, ConfigError> {
        std::fs::write(path, self.text()).map_err(|e| error(path, "", format!("cannot write: {e}")))?;
        Config::load(path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped_urdf() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/quadvtc.urdf")
    }

    /// The rules reproduce the shipped robot's own file, value for value, but for the damping,
    /// which the discrete-stability cap lowers to its knee's `I/dt`, and the gait: the derived
    /// trot (a stance of 1.2 pendulum times, steps 0.12 of the stance height, the stance load
    /// carried) instead of the paper's.
    #[test]
    fn the_shipped_robot_gets_its_shipped_configuration_but_the_gait() {
        use crate::control::footholds::PlacementMode;
        use crate::control::planner::PostureReference;
        let derived = DerivedConfig::for_urdf(&shipped_urdf()).unwrap();
        let dir = std::env::temp_dir().join(format!("quadvtc-derived-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let config = derived.write_and_load(&dir.join("config.toml")).unwrap();
        let shipped = Config::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/quadvtc.toml")).unwrap();
        assert_eq!(config.vtc.kd, [0.243; 3]);
        assert_eq!(config.olc.kd, [0.243; 3]);
        // h = 190.5256 mm: T = √(h/g)/0.5 = 0.2787 s, H = 0.12·h = 22.86 mm.
        assert_eq!((config.gait.period, config.gait.step_height, config.stance_load), (0.279, 0.0229, 1.0));
        assert_eq!((shipped.gait.period, shipped.gait.step_height, shipped.stance_load), (1.0, 0.010, 0.0));
        let mut expected = shipped.clone();
        expected.vtc.kd = config.vtc.kd;
        expected.olc.kd = config.olc.kd;
        expected.gait = config.gait;
        expected.stance_load = config.stance_load;
        // MuJoCo's armature, 2·dt·0.243: the paper's run keeps its measured 1e-3 (docs/engines.md).
        assert_eq!((config.physics.armature, shipped.physics.armature), (0.000486, 0.001));
        expected.physics.armature = config.physics.armature;
        // The derived trot places its feet and holds the body to the ground; the paper's does not.
        assert_eq!(
            (config.placement.mode, config.posture.reference),
            (PlacementMode::Placed, PostureReference::Terrain)
        );
        assert_eq!(
            (shipped.placement.mode, shipped.posture.reference),
            (PlacementMode::Paper, PostureReference::Level)
        );
        // Its numbers from the stance and the gait: 0.25·√(h/g), 2H/T_sw, 1.5·H, T, 2h/T_sw.
        assert!((config.placement.feedback - 0.25 * (0.1905256f64 / 9.81).sqrt()).abs() < 1e-12);
        assert!((config.placement.reach_down_speed - 2.0 * 0.0229 / 0.1395).abs() < 1e-12);
        assert!((config.placement.reach_down_limit - 1.5 * 0.0229).abs() < 1e-12);
        assert_eq!(config.placement.height_time_constant, 0.279);
        assert!((config.placement.landing_rate - 2.0 * 0.1905256 / 0.1395).abs() < 1e-12);
        expected.placement = config.placement;
        // The crouch after a fall takes one gait period.
        assert_eq!(config.fall.crouch_time, 0.279);
        expected.fall = config.fall;
        expected.posture.reference = config.posture.reference;
        assert_eq!(
            Config { file: shipped.file.clone(), urdf: shipped.urdf.clone(), text: shipped.text.clone(), ..config },
            expected
        );
        assert_eq!(derived.sources["stance.body_height_mm"], Source::Urdf);
        assert_eq!(derived.sources["estimator.kp"], Source::Default);
        assert!(derived.text().contains("# Virtual torque control"), "the comments are kept");
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn a_file_changes_only_what_it_holds_and_an_unknown_field_is_named() {
        let dir = std::env::temp_dir().join(format!("quadvtc-derived-file-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("mine.toml");
        std::fs::write(&file, "[gait]\nperiod_s = 0.8\n[control.vtc]\nkp = [25.0, 25.0, 25.0]\n").unwrap();
        let derived = DerivedConfig::for_urdf(&shipped_urdf()).unwrap().with_file(&file).unwrap();
        let config = derived.write_and_load(&dir.join("config.toml")).unwrap();
        assert_eq!((config.gait.period, config.vtc.kp, config.gait.step_length), (0.8, [25.0; 3], 0.030));
        assert_eq!(
            (derived.sources["gait.period_s"], derived.sources["gait.step_length_mm"]),
            (Source::File, Source::Urdf)
        );
        // A field the defaults leave out (no value of its own) is still the file's to set.
        std::fs::write(&file, "[control]\nstand_kd_max = [0.2, 0.2, 0.1]\n").unwrap();
        let derived = DerivedConfig::for_urdf(&shipped_urdf()).unwrap().with_file(&file).unwrap();
        let config = derived.write_and_load(&dir.join("config.toml")).unwrap();
        assert_eq!(config.stand_kd_max, Some([0.2, 0.2, 0.1]));
        std::fs::write(&file, "[gait]\nperiod = 0.8\n").unwrap();
        let e = DerivedConfig::for_urdf(&shipped_urdf()).unwrap().with_file(&file).unwrap_err();
        assert_eq!(e.field, "gait.period");
        assert!(e.to_string().contains("mine.toml") && e.to_string().contains("unknown field"), "{e}");
        std::fs::write(&file, "[gait\n").unwrap();
        assert!(DerivedConfig::for_urdf(&shipped_urdf())
            .unwrap()
            .with_file(&file)
            .unwrap_err()
            .to_string()
            .contains("mine.toml"));
        std::fs::remove_dir_all(dir).unwrap();
    }
}
