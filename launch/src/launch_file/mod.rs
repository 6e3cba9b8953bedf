//! Launch files (`launch/trot.toml`): which processes a run starts, with which settings, each
//! value checked with an error that names the file, the process and the field; and resolving a
//! run from one (the command line's overrides, the config, the robot).

use crate::request::{timestamp, RunRequest};
use anyhow::{anyhow, bail, Context, Result};
use quadvtc_ipc::faults::{check_faults, Fault};
use quadvtc_shared::config::{describe_toml_error, Config};
use quadvtc_shared::control::command::{check_script, ScriptedCommandFile};
use quadvtc_shared::robot::RobotModel;
use quadvtc_shared::run::derived::{self, DerivedConfig, Source};
use quadvtc_shared::run::graph::Grouping;
use quadvtc_shared::run::options::{Clock, ControllerKind, Role, ViewerMode};
use quadvtc_shared::run::params::ScriptedParam;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A launch file: which processes, with which settings.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaunchFile {
    /// Run configuration, relative to the launch file.
    pub config: String,
    pub clock: Clock,
    pub controller: ControllerKind,
    pub duration_s: Option<f64>,
    /// How long a service waits for a missing peer, s.
    pub peer_timeout_s: f64,
    /// How long the launcher waits for every service to come up, s.
    pub ready_timeout_s: f64,
    /// The viewer: `save` (run.rrd in the run directory), `spawn`, `connect=URL` or `none`.
    #[serde(default = "default_viewer")]
    pub viewer: ViewerMode,
    pub process: Vec<ProcessSpec>,
    /// Faults to inject (see `quadvtc_ipc::faults`): none by default.
    #[serde(default)]
    pub fault: Vec<Fault>,
    /// Scripted velocity commands, in time order (`quadvtc_shared::control::command`): none by default
    /// (the gait walks straight ahead).
    #[serde(default)]
    pub command: Vec<ScriptedCommandFile>,
    /// Record the control path (Sensors, Estimate, Setpoint, Command) into `RUN_DIR/record/`,
    /// for `quadvtc replay`: on by default.
    #[serde(default = "default_true")]
    pub record: bool,
    /// Scripted parameter changes, in time order (`quadvtc_shared::run::params`): none by default.
    #[serde(default)]
    pub param: Vec<ScriptedParamFile>,
}

/// A `[[param]]` table: at simulation time `at_s`, set live `key` to `value` (a number or an
/// array, in the config file's units).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScriptedParamFile {
    pub at_s: f64,
    pub key: String,
    pub value: toml::Value,
}

impl ScriptedParamFile {
    pub fn script(entries: &[ScriptedParamFile]) -> Vec<ScriptedParam> {
        entries.iter().map(|p| ScriptedParam { at_s: p.at_s, key: p.key.clone(), value: p.value.to_string() }).collect()
    }
}

/// The config at the end of a run: `config` with each change of `RUN_DIR/params.log` applied,
/// written to `RUN_DIR/config.end.toml` beside the start one.
pub fn write_end_config(dir: &Path, config: &Config) -> Result<()> {
    let log = quadvtc_shared::run::params::read_log(&dir.join("params.log")).map_err(|e| anyhow!(e))?;
    let end = quadvtc_shared::run::params::apply_log(config, &log)
        .map_err(|e| anyhow!("{}: {e}", dir.join("params.log").display()))?;
    let path = dir.join("config.end.toml");
    std::fs::write(&path, &end.text).with_context(|| format!("cannot write {}", path.display()))
}

fn default_viewer() -> ViewerMode {
    ViewerMode::Save
}

fn default_true() -> bool {
    true
}

/// One process of the stack.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProcessSpec {
    /// The process's name, and the name of its log (`RUN_DIR/<name>.log`). Without `nodes`, it
    /// is what the process runs: `physics`, `estimator`, `planner`, `controller`, `viewer` or
    /// `bridge`.
    pub name: String,
    /// The loop's nodes the process runs, in the loop's order (e.g. `["estimator", "planner",
    /// "controller"]` in `quadvtc-control`): hand-offs between them are calls. Each node keeps
    /// its iceoryx2 node name and its stats file. Default: `[name]`.
    #[serde(default)]
    pub nodes: Vec<Role>,
    /// Executable: a name found beside `quadvtc` or on PATH, or a path.
    pub binary: String,
    /// Extra arguments after the common ones.
    #[serde(default)]
    pub args: Vec<String>,
    /// Whether the run fails when this process fails. The viewer is not critical: losing it
    /// must leave the control loop running.
    #[serde(default = "default_true")]
    pub critical: bool,
    /// `never` (the default) or `on-failure`: in real time, a process that dies (non-zero exit
    /// or a signal) is started again, at most `max_restarts` times; it rejoins the running stack
    /// and the gait resumes from a stand. Only the estimator, planner and controller: physics
    /// owns the simulated world and the viewer its recording.
    #[serde(default)]
    pub restart: Restart,
    #[serde(default = "default_max_restarts")]
    pub max_restarts: u32,
    /// Real-time scheduling (SCHED_FIFO) priority 1–99 with the real-time clock; 0 (the default)
    /// keeps the normal scheduler. Needs CAP_SYS_NICE; without it the run goes on under the
    /// normal scheduler, with a warning.
    #[serde(default)]
    pub fifo_priority: u8,
    /// Nice value, −20..=19 (e.g. 10 for the viewer: best effort, behind the control loop).
    #[serde(default)]
    pub nice: i32,
    /// The CPUs the process (and every thread it starts) may run on, e.g. `[0]`; empty (the
    /// default): the launcher's own. One tick is a serial chain through the four control
    /// processes, so they share one core: a hand-off on the same core costs a few µs, a wake-up
    /// across cores tens of µs on a VM (see docs/benchmarks.md).
    #[serde(default)]
    pub cpus: Vec<usize>,
}

impl ProcessSpec {
    /// What it runs first (what it is, for a process of one node).
    pub fn role(&self) -> Role {
        self.nodes.first().copied().unwrap_or(Role::Viewer)
    }

    /// Whether it runs `node` (a node's name), or is named `name`.
    pub fn answers_to(&self, name: &str) -> bool {
        self.name == name || self.nodes.iter().any(|r| r.name() == name)
    }

    /// The network bridge listening on `endpoint` (`quadvtc run --bridge`): not critical, beside
    /// the viewer (its CPUs, at its niceness), off the control chain's core.
    pub fn bridge(endpoint: &str, launch: &LaunchFile) -> ProcessSpec {
        let viewer = launch.process.iter().find(|p| p.role() == Role::Viewer);
        ProcessSpec {
            name: Role::Bridge.name().into(),
            nodes: vec![Role::Bridge],
            binary: "quadvtc-bridge".into(),
            args: vec!["--listen".into(), endpoint.into()],
            critical: false,
            restart: Restart::Never,
            max_restarts: 0,
            fifo_priority: 0,
            nice: viewer.map_or(10, |v| v.nice),
            cpus: viewer.map(|v| v.cpus.clone()).unwrap_or_default(),
        }
    }
}

/// How `processes` group the loop's nodes (the viewer and the bridge are beside the loop).
pub fn grouping(processes: &[ProcessSpec]) -> Result<Grouping, String> {
    let groups: Vec<Vec<Role>> = processes
        .iter()
        .map(|p| p.nodes.iter().copied().filter(|r| Role::CONTROL.contains(r)).collect::<Vec<_>>())
        .filter(|g| !g.is_empty())
        .collect();
    Grouping::new(groups)
}

fn default_max_restarts() -> u32 {
    3
}

/// A process's restart policy.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Restart {
    #[default]
    Never,
    OnFailure,
}

pub fn load_launch_file(path: &Path) -> Result<LaunchFile> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read the launch file {}", path.display()))?;
    let mut launch: LaunchFile =
        toml::from_str(&text).map_err(|e| anyhow!("{}: {}", path.display(), describe_toml_error(&text, &e)))?;
    if launch.process.is_empty() {
        bail!("{}: field `process`: no processes to start", path.display());
    }
    for p in &mut launch.process {
        if p.nodes.is_empty() {
            let role = p.name.parse::<Role>().map_err(|e| {
                anyhow!(
                    "{}: process '{}', field `name`: `name = \"{}\"`: without `nodes`, the name says what the process runs: {e}",
                    path.display(),
                    p.name,
                    p.name
                )
            })?;
            p.nodes = vec![role];
        } else if let Some(r) = p.nodes.iter().find(|r| !Role::CONTROL.contains(r)) {
            bail!(
                "{}: process '{}', field `nodes`: '{r}' is not a node of the control loop (physics, estimator, planner, controller); the {r} runs in a process of its own",
                path.display(),
                p.name
            );
        }
    }
    for (i, p) in launch.process.iter().enumerate() {
        if launch.process[..i].iter().any(|q| q.name == p.name) {
            bail!("{}: field `process`: '{}' is started twice", path.display(), p.name);
        }
        if let Some(r) = p.nodes.iter().find(|r| launch.process[..i].iter().any(|q| q.nodes.contains(r))) {
            bail!("{}: field `process`: node '{r}' runs in two processes (the second: '{}')", path.display(), p.name);
        }
    }
    grouping(&launch.process).map_err(|e| anyhow!("{}: field `process`: {e}", path.display()))?;
    check_faults(&launch.fault).map_err(|e| anyhow!("{}: {e}", path.display()))?;
    for f in &launch.fault {
        if !launch.process.iter().any(|p| p.answers_to(&f.process)) {
            bail!(
                "{}: a {:?} fault names process '{}', which the launch file does not start",
                path.display(),
                f.kind,
                f.process
            );
        }
    }
    for p in &launch.process {
        if p.restart == Restart::OnFailure && !p.nodes.iter().all(|r| r.restartable()) {
            bail!(
                "{}: process '{}', field `restart`: \"on-failure\" is allowed only for the estimator, planner and controller (physics owns the world, the viewer its recording)",
                path.display(),
                p.name
            );
        }
        if p.fifo_priority > 99 {
            bail!(
                "{}: process '{}', field `fifo_priority`: value {} is outside the allowed range 0..=99",
                path.display(),
                p.name,
                p.fifo_priority
            );
        }
        if !(-20..=19).contains(&p.nice) {
            bail!(
                "{}: process '{}', field `nice`: value {} is outside the allowed range -20..=19",
                path.display(),
                p.name,
                p.nice
            );
        }
        check_cpus(&p.cpus, &launcher_cpus())
            .map_err(|e| anyhow!("{}: process '{}', field `cpus`: {e}", path.display(), p.name))?;
        if p.max_restarts > 100 {
            bail!(
                "{}: process '{}', field `max_restarts`: value {} is outside the allowed range 0..=100",
                path.display(),
                p.name,
                p.max_restarts
            );
        }
    }
    check_script(&launch.command).map_err(|e| anyhow!("{}: {e}", path.display()))?;
    for field in [("peer_timeout_s", launch.peer_timeout_s), ("ready_timeout_s", launch.ready_timeout_s)] {
        if !(field.1.is_finite() && field.1 > 0.0 && field.1 <= 600.0) {
            bail!("{}: field `{}`: value {} is outside the allowed range (0, 600] s", path.display(), field.0, field.1);
        }
    }
    Ok(launch)
}

/// Where a run starts from: the launch file with the command line's overrides applied, its
/// config and robot loaded and checked, and its run directory made. Checked before anything
/// starts: a bad config or URDF leaves no process behind.
pub struct ResolvedRun {
    pub launch: LaunchFile,
    /// `RUN_DIR/config.toml`: the configuration the services read.
    pub config_path: PathBuf,
    /// Where each of its values came from.
    pub sources: BTreeMap<String, Source>,
    pub config: Config,
    pub robot: RobotModel,
    pub clock: Clock,
    pub controller: ControllerKind,
    /// Simulated seconds.
    pub duration: f64,
    pub viewer: ViewerMode,
    pub dir: PathBuf,
    /// The launch file's `[[param]]` changes, checked against the config.
    pub params: Vec<ScriptedParam>,
}

/// Resolve `request`; `controller` and `dir` override it (a comparison's runs), and a run
/// directory named by default ends in `dir_suffix` (e.g. `-in-process`).
pub fn resolve(
    request: &RunRequest,
    controller: Option<ControllerKind>,
    dir: Option<PathBuf>,
    dir_suffix: &str,
) -> Result<ResolvedRun> {
    let launch = load_launch_file(&request.launch)?;
    let launch_config = request.launch.parent().unwrap_or(Path::new(".")).join(&launch.config);
    let (document, config) = configuration(request, &launch_config)?;
    let params = ScriptedParamFile::script(&launch.param);
    quadvtc_shared::run::params::check_script(&config, &params)
        .map_err(|e| anyhow!("{}: {e}", request.launch.display()))?;
    let robot = config.load_robot()?;
    let clock = request.clock.unwrap_or(launch.clock);
    let controller = controller.or(request.controller).unwrap_or(launch.controller);
    let duration = request.duration.or(launch.duration_s).unwrap_or(config.duration);
    if !(duration.is_finite() && duration > 0.0 && duration <= 3600.0) {
        bail!("--duration {duration} is outside the allowed range (0, 3600] s");
    }
    let viewer = request.viewer.clone().unwrap_or_else(|| launch.viewer.clone());
    let dir = dir
        .or_else(|| request.out.clone())
        .unwrap_or_else(|| PathBuf::from("runs").join(format!("{}-{controller}{dir_suffix}", timestamp())));
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create the run directory {}", dir.display()))?;
    // The run directory keeps the configuration the services read (its URDF path absolute).
    let config_path = dir.join("config.toml");
    let (config, sources) = match document {
        Some(d) => (d.write_and_load(&config_path)?, d.sources),
        None => {
            let d = DerivedConfig::from_file(&launch_config)?;
            (d.write_and_load(&config_path)?, d.sources)
        }
    };
    let law = controller.law();
    let (field, kd) = (format!("{}.kd", law.gains_table), (law.gains)(&config).kd);
    for warning in quadvtc_shared::run::rules::damping_past_its_limit(&robot, &config, &field, &kd) {
        let file = request.config.as_deref().unwrap_or(&launch_config);
        eprintln!("quadvtc run: warning: {}: {warning}", file.display());
    }
    Ok(ResolvedRun { launch, config_path, sources, config, robot, clock, controller, duration, viewer, dir, params })
}

/// The CPUs this launcher may run on (its affinity mask), ascending.
pub fn launcher_cpus() -> Vec<usize> {
    // SAFETY: a zeroed cpu_set_t is a valid empty set for sched_getaffinity to fill.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return (0..std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)).collect();
        }
        (0..libc::CPU_SETSIZE as usize).filter(|&cpu| libc::CPU_ISSET(cpu, &set)).collect()
    }
}

/// The CPU set holding `cpus` (those below `CPU_SETSIZE`).
pub fn cpu_set(cpus: &[usize]) -> libc::cpu_set_t {
    // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET is given CPUs below CPU_SETSIZE.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        for &cpu in cpus.iter().filter(|&&c| c < libc::CPU_SETSIZE as usize) {
            libc::CPU_SET(cpu, &mut set);
        }
        set
    }
}

/// Pin the calling thread (and the threads it starts from now on) to `cpus`.
pub fn pin_current_thread(cpus: &[usize]) -> Result<()> {
    let set = cpu_set(cpus);
    // SAFETY: sched_setaffinity on the calling thread with a valid set.
    if unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) } != 0 {
        bail!("cannot run on CPU {}: {}", cpu_list(cpus), std::io::Error::last_os_error());
    }
    Ok(())
}

/// A `cpus` list is valid when it names each CPU once and only CPUs of `available`.
pub fn check_cpus(cpus: &[usize], available: &[usize]) -> Result<()> {
    for (i, cpu) in cpus.iter().enumerate() {
        if cpus[..i].contains(cpu) {
            bail!("CPU {cpu} is named twice");
        }
        if !available.contains(cpu) {
            bail!(
                "CPU {cpu} is not one this launcher may run on ({}); pick from those or leave `cpus` out",
                cpu_list(available)
            );
        }
    }
    Ok(())
}

/// The run's configuration, checked before anything starts: the launch file's (`launch_config`),
/// or one derived from the user's URDF with their file over it (then also its document).
fn configuration(request: &RunRequest, launch_config: &Path) -> Result<(Option<DerivedConfig>, Config)> {
    if let Some(d) = request.package_paths.iter().find(|d| !d.is_dir()) {
        anyhow::bail!("--package-path {}: not a folder", d.display());
    }
    let document = if request.urdf.is_none() && request.config.is_none() && request.package_paths.is_empty() {
        None
    } else {
        // The robot: the one asked for, else the one the file names, else the launch file's.
        let urdf = match (&request.urdf, &request.config) {
            (Some(u), _) => u.clone(),
            (None, Some(f)) => match derived::urdf_named_by(f)? {
                Some(u) => u,
                None => Config::load(launch_config)?.urdf,
            },
            (None, None) => Config::load(launch_config)?.urdf,
        };
        // Without --urdf or --config, the launch file's config as it is (not re-derived).
        let base = if request.urdf.is_none() && request.config.is_none() {
            DerivedConfig::from_file(launch_config)?
        } else {
            DerivedConfig::for_urdf(&urdf)?
        };
        let with_file = match &request.config {
            Some(f) => base.with_file(f)?,
            None => base,
        };
        Some(with_file.with_package_paths(&request.package_paths))
    };
    let mut config = match (&document, &request.config) {
        (Some(d), Some(file)) => d.load(file)?,
        (Some(d), None) if request.urdf.is_none() => d.load(launch_config)?,
        (Some(d), None) => d.load(&d.urdf())?,
        (None, _) => Config::load(launch_config)?,
    };
    // `--engine`, the bench's point contacts and `robustness --seeds`: over whatever the file
    // says, in the document the services read too.
    let document =
        if request.engine.is_none() && request.torsional_friction_per_mu_m.is_none() && request.sensor_seed.is_none() {
            document
        } else {
            let mut d = match document {
                Some(d) => d,
                None => DerivedConfig::from_file(launch_config)?,
            };
            if let Some(engine) = request.engine {
                config.physics.engine = engine;
                d = d.with_engine(engine);
            }
            if let Some(t) = request.torsional_friction_per_mu_m {
                config.physics.torsional_friction_per_mu = t;
                d = d.with_torsional_friction(t);
            }
            if let Some(seed) = request.sensor_seed {
                config.sensors.seed = seed;
                d = d.with_sensor_seed(seed);
            }
            Some(d)
        };
    check_gait_fits(&config)?;
    Ok((document, config))
}

/// The planned gait inside every leg's joint limits, or an error that says where it is not: a
/// step or stance a file set, or a knee bend it chose, that the legs cannot follow would
/// otherwise show only as the planner's IK failures once the robot is walking.
fn check_gait_fits(config: &Config) -> Result<()> {
    let robot = config.load_robot()?;
    let stance = quadvtc_shared::paper::posture::NominalStance::below_hips(&robot, config.body_height);
    if let Err(e) = quadvtc_shared::paper::workspace::gait_feasibility(
        &robot,
        &stance,
        &config.gait_schedule(),
        config.workspace.feasibility_samples,
    ) {
        anyhow::bail!(
            "{}: {e} (step {:.1} × {:.1} mm, stance height {:.1} mm, period {} s): set gait.step_length_mm, gait.step_height_mm or stance.body_height_mm{}",
            config.file.display(),
            config.gait.step_length * 1e3,
            config.gait.step_height * 1e3,
            config.body_height * 1e3,
            config.gait.period,
            match (config.knee_bend.is_some(), !config.joint_limits.is_empty()) {
                (true, true) => ", or check robot.knee_bend and robot.joint_limits_deg",
                (true, false) => ", or check robot.knee_bend",
                (false, true) => ", or check robot.joint_limits_deg",
                (false, false) => "",
            }
        );
    }
    Ok(())
}

/// The configuration `request` runs with (see [`resolve`]), without making a run directory.
pub fn resolve_config(request: &RunRequest) -> Result<Config> {
    let launch = load_launch_file(&request.launch)?;
    let launch_config = request.launch.parent().unwrap_or(Path::new(".")).join(&launch.config);
    Ok(configuration(request, &launch_config)?.1)
}

/// Where a launch file puts its processes, e.g. `physics, estimator, planner, controller on CPU 0;
/// viewer on CPU 1` (a process without `cpus` runs on the launcher's CPUs).
pub fn placement(launch: &LaunchFile) -> String {
    let mut groups: Vec<(String, Vec<&str>)> = Vec::new();
    for p in &launch.process {
        let cpus = if p.cpus.is_empty() {
            format!("the launcher's CPUs ({})", cpu_list(&launcher_cpus()))
        } else {
            let mut sorted = p.cpus.clone();
            sorted.sort_unstable();
            format!("CPU {}", cpu_list(&sorted))
        };
        match groups.iter_mut().find(|g| g.0 == cpus) {
            Some(g) => g.1.push(p.name.as_str()),
            None => groups.push((cpus, vec![p.name.as_str()])),
        }
    }
    groups.iter().map(|(cpus, names)| format!("{} on {cpus}", names.join(", "))).collect::<Vec<_>>().join("; ")
}

/// `0-3,6` style, as `taskset` and /proc print CPU lists.
pub fn cpu_list(cpus: &[usize]) -> String {
    let mut parts: Vec<String> = Vec::new();
    let mut i = 0;
    while i < cpus.len() {
        let mut j = i;
        while j + 1 < cpus.len() && cpus[j + 1] == cpus[j] + 1 {
            j += 1;
        }
        parts.push(if j == i { cpus[i].to_string() } else { format!("{}-{}", cpus[i], cpus[j]) });
        i = j + 1;
    }
    if parts.is_empty() {
        "none".into()
    } else {
        parts.join(",")
    }
}

#[cfg(test)]
mod tests;
