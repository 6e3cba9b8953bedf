//! `quadvtc run`: the launcher of the multiprocess stack.
//!
//! It reads a launch file (`launch/trot.toml`), gives the run its own iceoryx2 isolation (root
//! directory and file prefix from a fresh run id), starts every service as a child process,
//! waits until each one's iceoryx2 node is up, lets physics run the clock, then stops the rest,
//! removes the run's iceoryx2 files and writes `summary.json` from the run's ground truth.

use anyhow::{anyhow, bail, Context, Result};
pub use quadvtc_ipc::{alive_node_names, remove_run_resources, run_resources_left};
use quadvtc_ipc::faults::{check_faults, Fault, FaultKind};
use quadvtc_ipc::{claim_run, sweep_stale_runs, Clock, ControllerKind};
use quadvtc_shared::config::Config;
use quadvtc_shared::logs;
use quadvtc_shared::metrics::{run_figures, EstimateRow, FallCriteria, RunFigures, TruthRow};
use quadvtc_shared::robot::RobotModel;
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A launch file: which processes, with which settings.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaunchFile {
    /// Run configuration, relative to the launch file.
    pub config: String,
    pub clock: String,
    pub controller: String,
    pub duration_s: Option<f64>,
    /// How long a service waits for a missing peer, s.
    pub peer_timeout_s: f64,
    /// How long the launcher waits for every service to come up, s.
    pub ready_timeout_s: f64,
    /// The viewer: `save` (run.rrd in the run directory), `spawn`, `connect=URL` or `none`.
    #[serde(default = "default_viewer")]
    pub viewer: String,
    pub process: Vec<ProcessSpec>,
    /// Faults to inject (see `quadvtc_ipc::faults`): none by default.
    #[serde(default)]
    pub fault: Vec<Fault>,
}

fn default_viewer() -> String {
    "save".into()
}

fn default_true() -> bool {
    true
}

/// One process of the stack.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProcessSpec {
    /// Its iceoryx2 node name (`physics`, `estimator`, `planner`, `controller`).
    pub name: String,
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

/// What the user asked for on the command line (overrides the launch file).
pub struct RunRequest {
    pub launch: PathBuf,
    pub controller: Option<ControllerKind>,
    pub clock: Option<Clock>,
    pub duration: Option<f64>,
    pub out: Option<PathBuf>,
    /// Viewer mode, overriding the launch file's.
    pub viewer: Option<String>,
    /// Sample every process's resident memory this often into RUN_DIR/rss.csv (the soak).
    pub rss_every: Option<Duration>,
}

impl RunRequest {
    /// A request for `launch` with everything else from the launch file.
    pub fn new(launch: &Path) -> Self {
        RunRequest { launch: launch.to_path_buf(), controller: None, clock: None, duration: None, out: None, viewer: None, rss_every: None }
    }
}

/// How one process ended.
#[derive(Debug, Clone)]
pub struct ProcessOutcome {
    pub name: String,
    pub pid: u32,
    pub exit_code: Option<i32>,
    /// What ended it, when not a normal exit (signal).
    pub signal: Option<i32>,
}


pub fn load_launch_file(path: &Path) -> Result<LaunchFile> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read the launch file {}", path.display()))?;
    let launch: LaunchFile = toml::from_str(&text).map_err(|e| anyhow!("{}: {}", path.display(), e.message().trim()))?;
    if launch.process.is_empty() {
        bail!("{}: field `process`: no processes to start", path.display());
    }
    for name in ["physics", "estimator", "planner", "controller"] {
        if !launch.process.iter().any(|p| p.name == name) {
            bail!("{}: field `process`: no process named '{name}'; the stack needs physics, estimator, planner and controller", path.display());
        }
    }
    check_viewer_mode(&launch.viewer).map_err(|e| anyhow!("{}: field `viewer`: {e}", path.display()))?;
    check_faults(&launch.fault).map_err(|e| anyhow!("{}: {e}", path.display()))?;
    for f in &launch.fault {
        if !launch.process.iter().any(|p| p.name == f.process) {
            bail!("{}: a {:?} fault names process '{}', which the launch file does not start", path.display(), f.kind, f.process);
        }
    }
    for p in &launch.process {
        if p.restart == Restart::OnFailure && !["estimator", "planner", "controller"].contains(&p.name.as_str()) {
            bail!(
                "{}: process '{}', field `restart`: \"on-failure\" is allowed only for the estimator, planner and controller (physics owns the world, the viewer its recording)",
                path.display(),
                p.name
            );
        }
        if p.fifo_priority > 99 {
            bail!("{}: process '{}', field `fifo_priority`: value {} is outside the allowed range 0..=99", path.display(), p.name, p.fifo_priority);
        }
        if !(-20..=19).contains(&p.nice) {
            bail!("{}: process '{}', field `nice`: value {} is outside the allowed range -20..=19", path.display(), p.name, p.nice);
        }
        check_cpus(&p.cpus, &launcher_cpus()).map_err(|e| anyhow!("{}: process '{}', field `cpus`: {e}", path.display(), p.name))?;
        if p.max_restarts > 100 {
            bail!("{}: process '{}', field `max_restarts`: value {} is outside the allowed range 0..=100", path.display(), p.name, p.max_restarts);
        }
    }
    for field in [("peer_timeout_s", launch.peer_timeout_s), ("ready_timeout_s", launch.ready_timeout_s)] {
        if !(field.1.is_finite() && field.1 > 0.0 && field.1 <= 600.0) {
            bail!("{}: field `{}`: value {} is outside the allowed range (0, 600] s", path.display(), field.0, field.1);
        }
    }
    Ok(launch)
}

/// `save`, `spawn`, `connect=URL` or `none`.
pub fn check_viewer_mode(mode: &str) -> Result<()> {
    match mode {
        "save" | "spawn" | "none" => Ok(()),
        m if m.starts_with("connect=") && m.len() > "connect=".len() => Ok(()),
        other => bail!("'{other}' is not one of save, spawn, connect=URL, none"),
    }
}

pub(crate) fn parse_clock(text: &str, file: &Path) -> Result<Clock> {
    match text {
        "lockstep" => Ok(Clock::Lockstep),
        "realtime" => Ok(Clock::Realtime),
        other => bail!("{}: field `clock`: '{other}' is not one of lockstep, realtime", file.display()),
    }
}

pub(crate) fn parse_controller(text: &str, file: &Path) -> Result<ControllerKind> {
    match text {
        "vtc" => Ok(ControllerKind::Vtc),
        "olc" => Ok(ControllerKind::Olc),
        other => bail!("{}: field `controller`: '{other}' is not one of vtc, olc", file.display()),
    }
}

fn clock_name(c: Clock) -> &'static str {
    match c {
        Clock::Lockstep => "lockstep",
        Clock::Realtime => "realtime",
    }
}

pub fn controller_name(c: ControllerKind) -> &'static str {
    match c {
        ControllerKind::Vtc => "vtc",
        ControllerKind::Olc => "olc",
    }
}

/// An executable: beside this one (a cargo build puts all binaries in one folder), else as given.
fn resolve_binary(binary: &str) -> PathBuf {
    if binary.contains('/') {
        return PathBuf::from(binary);
    }
    if let Some(dir) = std::env::current_exe().ok().and_then(|p| p.parent().map(Path::to_path_buf)) {
        let candidate = dir.join(binary);
        if candidate.exists() {
            return candidate;
        }
    }
    PathBuf::from(binary)
}

/// `YYYYmmdd-HHMMSS` in UTC.
pub(crate) fn timestamp() -> String {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    let (days, rem) = (secs / 86_400, secs % 86_400);
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!("{year:04}{month:02}{day:02}-{:02}{:02}{:02}", rem / 3600, rem % 3600 / 60, rem % 60)
}

fn new_run_id() -> String {
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.subsec_nanos()).unwrap_or(0);
    format!("{:04x}{:04x}", std::process::id() & 0xffff, (nanos >> 8) & 0xffff)
}

struct Running {
    spec: ProcessSpec,
    child: Child,
    outcome: Option<ProcessOutcome>,
    /// How many times this process was restarted before this incarnation.
    restarts: u32,
}

/// The launch file's scheduling for a started process: SCHED_FIFO (real-time clock only) and
/// nice. Returns a warning when the system refused.
fn apply_scheduling(pid: u32, spec: &ProcessSpec, clock: Clock) -> Option<String> {
    let pid = pid as libc::pid_t;
    let mut refused = Vec::new();
    if spec.fifo_priority > 0 && clock == Clock::Realtime {
        let param = libc::sched_param { sched_priority: i32::from(spec.fifo_priority) };
        // SAFETY: sched_setscheduler on our own child with a valid parameter.
        if unsafe { libc::sched_setscheduler(pid, libc::SCHED_FIFO, &param) } != 0 {
            refused.push(format!("SCHED_FIFO priority {} ({})", spec.fifo_priority, std::io::Error::last_os_error()));
        }
    }
    // SAFETY: setpriority on our own child.
    if spec.nice != 0 && unsafe { libc::setpriority(libc::PRIO_PROCESS, pid as libc::id_t, spec.nice) } != 0 {
        refused.push(format!("nice {} ({})", spec.nice, std::io::Error::last_os_error()));
    }
    (!refused.is_empty()).then(|| format!("{}: {} refused; it runs under the normal scheduler", spec.name, refused.join(", ")))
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

/// A `cpus` list is valid when it names each CPU once and only CPUs of `available`.
pub fn check_cpus(cpus: &[usize], available: &[usize]) -> Result<()> {
    for (i, cpu) in cpus.iter().enumerate() {
        if cpus[..i].contains(cpu) {
            bail!("CPU {cpu} is named twice");
        }
        if !available.contains(cpu) {
            bail!("CPU {cpu} is not one this launcher may run on ({}); pick from those or leave `cpus` out", cpu_list(available));
        }
    }
    Ok(())
}

/// Where a launch file puts its processes, e.g. `physics, estimator, planner, controller on CPU 0;
/// viewer on CPU 1` (a process without `cpus` runs on the launcher's CPUs).
pub fn placement(launch: &LaunchFile) -> String {
    let mut groups: Vec<(String, Vec<&str>)> = Vec::new();
    for p in &launch.process {
        let cpus = if p.cpus.is_empty() { format!("the launcher's CPUs ({})", cpu_list(&launcher_cpus())) } else {
            let mut sorted = p.cpus.clone();
            sorted.sort_unstable();
            format!("CPU {}", cpu_list(&sorted))
        };
        match groups.iter_mut().find(|g| g.0 == cpus) {
            Some(g) => g.1.push(&p.name),
            None => groups.push((cpus, vec![&p.name])),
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

/// The child runs on `cpus` from its first instruction: set between fork and exec, so that no
/// thread it starts (the viewer's rerun threads start at once) escapes to other cores.
fn pin_child(command: &mut Command, cpus: &[usize]) {
    use std::os::unix::process::CommandExt;
    if cpus.is_empty() {
        return;
    }
    // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET stays within it (cpus were checked
    // against the launcher's mask, whose CPUs are below CPU_SETSIZE).
    let set = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        for &cpu in cpus {
            libc::CPU_SET(cpu, &mut set);
        }
        set
    };
    // SAFETY: after the fork only sched_setaffinity, an async-signal-safe system call.
    unsafe {
        command.pre_exec(move || {
            if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
}

/// Resident memory of a process, KiB (VmRSS), if it is running.
fn rss_kib(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status.lines().find_map(|l| l.strip_prefix("VmRSS:")).and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

/// The child gets SIGTERM when the launcher dies, however it dies (even `kill -9`): no service
/// outlives the launcher. (A launcher that died before the child set this up is caught by the
/// parent-pid check.)
fn die_with_launcher(command: &mut Command) {
    use std::os::unix::process::CommandExt;
    // SAFETY: getpid before the fork; after it, only async-signal-safe calls (prctl, getppid, kill).
    let launcher = unsafe { libc::getpid() };
    unsafe {
        command.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM as libc::c_ulong, 0, 0, 0) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            if libc::getppid() != launcher {
                libc::kill(libc::getpid(), libc::SIGTERM);
            }
            Ok(())
        });
    }
}

impl Running {
    fn poll(&mut self) -> Option<&ProcessOutcome> {
        if self.outcome.is_none() {
            if let Ok(Some(status)) = self.child.try_wait() {
                use std::os::unix::process::ExitStatusExt;
                self.outcome = Some(ProcessOutcome { name: self.spec.name.clone(), pid: self.child.id(), exit_code: status.code(), signal: status.signal() });
            }
        }
        self.outcome.as_ref()
    }

    fn signal(&self, sig: libc::c_int) {
        if self.outcome.is_none() {
            // SAFETY: kill with a pid we own (our child, not yet reaped).
            unsafe { libc::kill(self.child.id() as libc::pid_t, sig) };
        }
    }
}

fn describe(outcome: &ProcessOutcome) -> String {
    match (outcome.exit_code, outcome.signal) {
        (Some(code), _) => format!("{} (pid {}) exited with code {code}", outcome.name, outcome.pid),
        (None, Some(sig)) => format!("{} (pid {}) was killed by signal {sig}", outcome.name, outcome.pid),
        _ => format!("{} (pid {}) ended", outcome.name, outcome.pid),
    }
}

/// Stop every process still running: SIGTERM, then SIGKILL after `grace`.
fn stop_all(processes: &mut [Running], grace: Duration) {
    for p in processes.iter() {
        // A paused process (fault injection) must run to see its SIGTERM.
        p.signal(libc::SIGCONT);
        p.signal(libc::SIGTERM);
    }
    let start = Instant::now();
    while processes.iter_mut().any(|p| p.poll().is_none()) {
        if start.elapsed() > grace {
            for p in processes.iter() {
                p.signal(libc::SIGKILL);
            }
            for p in processes.iter_mut() {
                let _ = p.child.wait();
                p.poll();
            }
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// The result of one run.
pub struct RunResult {
    pub dir: PathBuf,
    pub run_id: String,
    /// iceoryx2 files the processes left behind (removed by the launcher), and those still there.
    pub resources_removed: Vec<String>,
    pub resources_left: Vec<String>,
    pub summary: serde_json::Value,
    pub failures: Vec<String>,
}

/// How a run's viewer joins a comparison: one recording id, and an entity prefix per run.
pub struct ViewerJoin {
    pub recording_id: String,
    pub prefix: String,
}

/// One run of the stack; `dir` receives its outputs.
pub fn run_once(
    request: &RunRequest,
    controller_override: Option<ControllerKind>,
    dir_override: Option<PathBuf>,
    join: Option<&ViewerJoin>,
) -> Result<RunResult> {
    // The services' stop flag: iceoryx2, which the launcher uses too, would otherwise put its own
    // handlers over a launcher's.
    quadvtc_ipc::watch_stop_signals();
    let launch = load_launch_file(&request.launch)?;
    let base = request.launch.parent().unwrap_or(Path::new("."));
    let config_path = base.join(&launch.config);
    // Validate everything before anything starts: a bad config or URDF leaves no child behind.
    let config = Config::load(&config_path)?;
    let robot = RobotModel::from_urdf_file(&config.urdf)?;
    let clock = match request.clock {
        Some(c) => c,
        None => parse_clock(&launch.clock, &request.launch)?,
    };
    let controller = match controller_override.or(request.controller) {
        Some(c) => c,
        None => parse_controller(&launch.controller, &request.launch)?,
    };
    let duration = request.duration.or(launch.duration_s).unwrap_or(config.duration);
    if !(duration.is_finite() && duration > 0.0 && duration <= 3600.0) {
        bail!("--duration {duration} is outside the allowed range (0, 3600] s");
    }
    let dir = match dir_override.or_else(|| request.out.clone()) {
        Some(d) => d,
        None => PathBuf::from("runs").join(format!("{}-{}", timestamp(), controller_name(controller))),
    };
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create the run directory {}", dir.display()))?;
    let viewer_mode = request.viewer.clone().unwrap_or_else(|| launch.viewer.clone());
    check_viewer_mode(&viewer_mode).map_err(|e| anyhow!("--viewer: {e}"))?;
    let is_viewer = |p: &ProcessSpec| p.binary.ends_with("quadvtc-viewer") || p.name == "viewer";
    let specs: Vec<ProcessSpec> = launch.process.iter().filter(|p| viewer_mode != "none" || !is_viewer(p)).cloned().collect();
    let viewers = specs.iter().filter(|p| is_viewer(p)).count();
    // What a killed launcher left behind goes first; then this run is claimed.
    for stale in sweep_stale_runs() {
        eprintln!("quadvtc run: removed the resources of run {stale}, whose launcher is gone");
    }
    let run_id = new_run_id();
    remove_run_resources(&run_id);
    claim_run(&run_id)?;

    let common: Vec<String> = vec![
        "--config".into(),
        config_path.display().to_string(),
        "--run-id".into(),
        run_id.clone(),
        "--run-dir".into(),
        dir.display().to_string(),
        "--clock".into(),
        clock_name(clock).into(),
        "--controller".into(),
        controller_name(controller).into(),
        "--duration".into(),
        duration.to_string(),
        "--peer-timeout".into(),
        launch.peer_timeout_s.to_string(),
        "--expect-viewers".into(),
        viewers.to_string(),
    ];
    let mut common = common;
    if !launch.fault.is_empty() {
        let path = dir.join("faults.json");
        std::fs::write(&path, serde_json::to_string_pretty(&launch.fault)?).with_context(|| format!("cannot write {}", path.display()))?;
        common.extend(["--faults".to_string(), path.display().to_string()]);
    }
    let wall_start = Instant::now();
    let spawn = |spec: &ProcessSpec, append_log: bool| -> Result<Running> {
        let log_path = dir.join(format!("{}.log", spec.name));
        let log = std::fs::OpenOptions::new()
            .create(true)
            .write(true)
            .append(append_log)
            .truncate(!append_log)
            .open(&log_path)
            .with_context(|| format!("cannot create {}", log_path.display()))?;
        let binary = resolve_binary(&spec.binary);
        let mut extra: Vec<String> = Vec::new();
        if append_log {
            extra.push("--restarted".into());
        }
        if is_viewer(spec) {
            extra.extend(["--viewer".to_string(), viewer_mode.clone()]);
            if let Some(j) = join {
                extra.extend(["--recording-id".to_string(), j.recording_id.clone(), "--prefix".to_string(), j.prefix.clone()]);
            }
        }
        let mut command = Command::new(&binary);
        command.args(&common).args(&extra).args(&spec.args).stdin(Stdio::null()).stdout(log.try_clone()?).stderr(log);
        die_with_launcher(&mut command);
        pin_child(&mut command, &spec.cpus);
        let child = command.spawn().with_context(|| format!("cannot start process '{}' ({})", spec.name, binary.display()))?;
        if let Some(warning) = apply_scheduling(child.id(), spec, clock) {
            eprintln!("quadvtc run: warning: {warning}");
        }
        Ok(Running { spec: spec.clone(), child, outcome: None, restarts: 0 })
    };
    let mut processes: Vec<Running> = Vec::new();
    for spec in &specs {
        match spawn(spec, false) {
            Ok(running) => processes.push(running),
            Err(e) => {
                stop_all(&mut processes, Duration::from_secs(2));
                remove_run_resources(&run_id);
                return Err(e);
            }
        }
    }
    let mut ended: Vec<ProcessOutcome> = Vec::new();
    let mut rss_log = match request.rss_every {
        Some(_) => {
            let path = dir.join("rss.csv");
            let mut f = std::fs::File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
            std::io::Write::write_all(&mut f, b"time_s,name,pid,rss_kib\n")?;
            Some(f)
        }
        None => None,
    };
    let mut next_rss = Instant::now();
    // Pauses (SIGSTOP/SIGCONT), timed from the moment the stack is ready: (fault, stopped, done).
    let mut pauses: Vec<(Fault, bool, bool)> = launch.fault.iter().filter(|f| f.kind == FaultKind::Pause).map(|f| (f.clone(), false, false)).collect();
    eprintln!(
        "quadvtc run: {} processes started (run id {run_id}, {} clock, {} controller, {duration} s) -> {}",
        processes.len(),
        clock_name(clock),
        controller_name(controller),
        dir.display()
    );

    // Ready: every service's node is alive.
    let ready_start = Instant::now();
    let mut failures = Vec::new();
    loop {
        let names = alive_node_names(&run_id).unwrap_or_default();
        if specs.iter().all(|p| names.contains(&p.name)) {
            eprintln!("quadvtc run: all services ready after {:.0} ms", ready_start.elapsed().as_secs_f64() * 1e3);
            break;
        }
        if let Some(dead) = processes.iter_mut().find_map(|p| p.poll().cloned()) {
            failures.push(format!("{} before the stack was ready", describe(&dead)));
            break;
        }
        if ready_start.elapsed().as_secs_f64() > launch.ready_timeout_s || quadvtc_ipc::stop_requested() {
            failures.push(format!("not every service came up within {} s", launch.ready_timeout_s));
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }

    // Run: physics owns the clock; the others end when their upstream leaves.
    let mut warned: Vec<String> = Vec::new();
    let ready_at = Instant::now();
    if failures.is_empty() {
        loop {
            if quadvtc_ipc::stop_requested() {
                eprintln!("quadvtc run: stop requested; stopping every service");
                failures.push("stopped by a signal before the end of the run".into());
                break;
            }
            if let (Some(log), Some(every)) = (rss_log.as_mut(), request.rss_every) {
                if Instant::now() >= next_rss {
                    next_rss += every;
                    let t = wall_start.elapsed().as_secs_f64();
                    for p in processes.iter_mut().filter(|p| p.outcome.is_none()) {
                        if let Some(kib) = rss_kib(p.child.id()) {
                            std::io::Write::write_all(log, format!("{t:.3},{},{},{kib}\n", p.spec.name, p.child.id()).as_bytes())?;
                        }
                    }
                }
            }
            let since_ready = ready_at.elapsed().as_secs_f64();
            for (fault, stopped, done) in pauses.iter_mut().filter(|p| !p.2) {
                let Some(target) = processes.iter().find(|p| p.spec.name == fault.process && p.outcome.is_none()) else { continue };
                if !*stopped && since_ready >= fault.from_s {
                    target.signal(libc::SIGSTOP);
                    *stopped = true;
                    eprintln!("quadvtc run: fault: paused {} (pid {}) at {since_ready:.3} s", fault.process, target.child.id());
                } else if *stopped && since_ready >= fault.until_s {
                    target.signal(libc::SIGCONT);
                    *done = true;
                    eprintln!("quadvtc run: fault: resumed {} (pid {}) at {since_ready:.3} s", fault.process, target.child.id());
                }
            }
            let mut physics_done = false;
            for p in processes.iter_mut() {
                let critical = p.spec.critical;
                if let Some(outcome) = p.poll().cloned() {
                    let failed = outcome.exit_code != Some(0);
                    if failed && p.spec.restart == Restart::OnFailure && clock == Clock::Realtime && p.restarts < p.spec.max_restarts {
                        let restarts = p.restarts + 1;
                        eprintln!("quadvtc run: {}; restarting it ({restarts} of at most {})", describe(&outcome), p.spec.max_restarts);
                        match spawn(&p.spec, true) {
                            Ok(mut fresh) => {
                                fresh.restarts = restarts;
                                ended.push(outcome);
                                *p = fresh;
                                continue;
                            }
                            Err(e) => failures.push(format!("{}; the restart failed: {e:#}", describe(&outcome))),
                        }
                    }
                    if outcome.exit_code != Some(0) && critical {
                        failures.push(describe(&outcome));
                    } else if outcome.exit_code != Some(0) && !warned.contains(&outcome.name) {
                        eprintln!("quadvtc run: warning: {} (not critical; the run goes on)", describe(&outcome));
                        warned.push(outcome.name.clone());
                    } else if outcome.name == "physics" {
                        physics_done = true;
                    }
                }
            }
            if !failures.is_empty() && clock == Clock::Realtime && !physics_done {
                // The rest keeps running in real time — the controller's watchdog takes it to safe
                // damping — for a moment, so that the reaction is recorded before the stop.
                eprintln!("quadvtc run: {}; the rest runs on for 0.5 s, then the run stops", failures.join("; "));
                std::thread::sleep(Duration::from_millis(500));
            }
            if !failures.is_empty() || physics_done {
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    // Let the downstream services see physics leave and finish by themselves, then stop the rest.
    let grace_start = Instant::now();
    while failures.is_empty() && processes.iter_mut().any(|p| p.poll().is_none()) && grace_start.elapsed() < Duration::from_secs(3) {
        std::thread::sleep(Duration::from_millis(5));
    }
    stop_all(&mut processes, Duration::from_secs(2));
    let wall_s = wall_start.elapsed().as_secs_f64();
    let last: Vec<ProcessOutcome> = processes.iter_mut().map(|p| p.poll().cloned().expect("every process has ended")).collect();
    for (o, p) in last.iter().zip(&processes) {
        if o.exit_code != Some(0) && p.spec.critical && !failures.iter().any(|f| f.starts_with(&o.name)) {
            failures.push(describe(o));
        }
    }
    // Every incarnation of every process, restarted ones first.
    let outcomes: Vec<ProcessOutcome> = ended.into_iter().chain(last).collect();
    // Nodes clean up after themselves; what a node leaves by design (the global management
    // segment) or a killed process leaves behind is removed here.
    let resources_removed = run_resources_left(&run_id);
    remove_run_resources(&run_id);
    let resources_left = run_resources_left(&run_id);
    eprintln!("quadvtc run: removed {} iceoryx2 file(s) of run {run_id}; {} left", resources_removed.len(), resources_left.len());

    let summary = match summarise(&dir, &config, &robot, controller, clock, duration, wall_s, &outcomes) {
        Ok(s) => s,
        Err(e) if !failures.is_empty() => bail!("{}; and no summary: {e:#}", failures.join("; ")),
        Err(e) => return Err(e),
    };
    std::fs::write(dir.join("summary.json"), serde_json::to_string_pretty(&summary)? + "\n")
        .with_context(|| format!("cannot write {}", dir.join("summary.json").display()))?;
    Ok(RunResult { dir, run_id, resources_removed, resources_left, summary, failures })
}

fn read_stats(dir: &Path, name: &str) -> serde_json::Value {
    std::fs::read_to_string(dir.join(format!("{name}.stats.json")))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(serde_json::Value::Null)
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn summarise(
    dir: &Path,
    config: &Config,
    robot: &RobotModel,
    controller: ControllerKind,
    clock: Clock,
    duration: f64,
    wall_s: f64,
    outcomes: &[ProcessOutcome],
) -> Result<serde_json::Value> {
    let truth: Vec<TruthRow> = logs::read_truth(&dir.join("truth.csv"))?
        .iter()
        .map(|r| TruthRow { time: r.time_s, position: r.position_m, roll_deg: r.roll_deg, pitch_deg: r.pitch_deg, yaw_deg: r.yaw_deg })
        .collect();
    // No estimate.csv (an estimator that never started) leaves the estimator's figures empty; a
    // malformed one is an error like a malformed truth.csv.
    let estimate_path = dir.join("estimate.csv");
    let estimate: Vec<EstimateRow> = match estimate_path.exists() {
        true => logs::read_estimates(&estimate_path)?.iter().map(|r| EstimateRow { time: r.time_s, roll_deg: r.roll_deg, pitch_deg: r.pitch_deg }).collect(),
        false => Vec::new(),
    };
    let foot_radius = robot.legs.iter().map(|l| l.foot_radius).fold(0.0, f64::max);
    let fall = FallCriteria { min_height: 0.5 * (config.body_height + foot_radius), max_tilt_deg: 30.0 };
    let f: RunFigures = run_figures(&truth, &estimate, config.startup, config.gait.ideal_speed(), fall);
    let physics = read_stats(dir, "physics");
    let sim_ticks = physics["ticks"].as_u64().unwrap_or(truth.len() as u64);
    let seq_gaps: u64 = [
        physics["command_seq_gaps"].as_u64(),
        read_stats(dir, "estimator")["sensors_seq_gaps"].as_u64(),
        read_stats(dir, "planner")["estimate_seq_gaps"].as_u64(),
        read_stats(dir, "controller")["sensors_seq_gaps"].as_u64(),
        read_stats(dir, "controller")["setpoint_seq_gaps"].as_u64(),
    ]
    .iter()
    .map(|v| v.unwrap_or(0))
    .sum();
    let sim_seconds = sim_ticks as f64 / config.control_rate;
    let controller_stats = read_stats(dir, "controller");
    let count = |v: &serde_json::Value, key: &str| v[key].as_u64().unwrap_or(0);
    Ok(serde_json::json!({
        "controller": controller_name(controller),
        "clock": clock_name(clock),
        "duration_s": duration,
        "sim_ticks": sim_ticks,
        "fell": f.fell,
        "pitch_p2p_deg": f.pitch_p2p_deg,
        "roll_p2p_deg": f.roll_p2p_deg,
        "yaw_drift_deg": f.yaw_drift_deg,
        "pitch_max_abs_deg": f.pitch_max_abs_deg,
        "roll_max_abs_deg": f.roll_max_abs_deg,
        "travel_m": f.travel_m,
        "ideal_travel_m": f.ideal_travel_m,
        "estimator_attitude_rmse_deg": f.estimator_attitude_rmse_deg,
        "latency_us": {
            "p50": physics["latency_us"]["p50"],
            "p99": physics["latency_us"]["p99"],
            "max": physics["latency_us"]["max"],
        },
        "missed_ticks": physics["missed_ticks"].as_u64().unwrap_or(0),
        "seq_gaps": seq_gaps,
        // Issue 6: the safe damping mode, as the controller and physics recorded it. Entries are
        // episodes; reaction is in ticks from the last fresh input to safe damping (the slowest).
        "safe_mode": {
            "controller_ticks": count(&controller_stats, "safe_ticks"),
            "controller_entries": count(&controller_stats, "mode_changes").div_ceil(2),
            "controller_reaction_ticks": controller_stats["safe_reaction_ticks"],
            "physics_ticks": count(&physics, "safe_ticks"),
            "physics_entries": count(&physics, "safe_episodes"),
            "physics_reaction_ticks": physics["safe_reaction_ticks"],
            "gait_restarts": count(&read_stats(dir, "planner"), "gait_restarts"),
        },
        "wall_s": wall_s,
        "realtime_factor": if wall_s > 0.0 { sim_seconds / wall_s } else { 0.0 },
        "processes": outcomes.iter().map(|o| serde_json::json!({ "name": o.name, "pid": o.pid, "exit_code": o.exit_code })).collect::<Vec<_>>(),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn shipped() -> String {
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("trot.toml")).unwrap()
    }

    fn junk() -> impl Strategy<Value = String> {
        prop_oneof![
            Just("nan".to_string()),
            Just("-1".to_string()),
            Just("1e999".to_string()),
            Just("\"on-failure\"".to_string()),
            Just("\"sometimes\"".to_string()),
            Just("[]".to_string()),
            Just("true".to_string()),
            any::<i64>().prop_map(|v| v.to_string()),
            "[ -~]{0,10}",
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

        /// One value of the shipped launch file replaced, or an extra key added to a process:
        /// loaded, or refused with the file's name — never a panic.
        #[test]
        fn a_mutated_launch_file_is_loaded_or_refused_by_name(pick in any::<prop::sample::Index>(), value in junk(), extra in prop::option::of("(restart|max_restarts|fifo_priority|nice|critical|cpus|colour)")) {
            let text = shipped();
            let lines: Vec<&str> = text.lines().collect();
            let assignments: Vec<usize> = (0..lines.len()).filter(|&i| lines[i].contains(" = ") && !lines[i].starts_with('#')).collect();
            let i = assignments[pick.index(assignments.len())];
            let key = lines[i].split(" = ").next().unwrap().to_string();
            let mut out: Vec<String> = lines.iter().enumerate().map(|(j, l)| if j == i { format!("{key} = {value}") } else { l.to_string() }).collect();
            if let Some(extra) = extra {
                let at = out.iter().rposition(|l| l.starts_with("name = ")).unwrap();
                out.insert(at + 1, format!("{extra} = {value}"));
            }
            let dir = std::env::temp_dir().join(format!("quadvtc-launch-prop-{}", std::process::id()));
            std::fs::create_dir_all(&dir).unwrap();
            let path = dir.join("mutated.toml");
            std::fs::write(&path, out.join("\n")).unwrap();
            match load_launch_file(&path) {
                Ok(l) => {
                    prop_assert!(l.peer_timeout_s.is_finite() && l.peer_timeout_s > 0.0);
                    prop_assert!(l.process.iter().all(|p| p.fifo_priority <= 99 && (-20..=19).contains(&p.nice)));
                    prop_assert!(l.process.iter().all(|p| p.cpus.iter().all(|c| launcher_cpus().contains(c))));
                }
                Err(e) => prop_assert!(e.to_string().contains("mutated.toml"), "{e}"),
            }
        }
    }

    #[test]
    fn cpu_lists_are_printed_as_ranges() {
        assert_eq!(cpu_list(&[0, 1, 2, 5, 7, 8]), "0-2,5,7-8");
        assert_eq!(cpu_list(&[3]), "3");
        assert_eq!(cpu_list(&[]), "none");
    }

    #[test]
    fn cpus_must_be_the_launchers_and_named_once() {
        assert!(check_cpus(&[], &[0, 1]).is_ok());
        assert!(check_cpus(&[1, 0], &[0, 1]).is_ok());
        let e = check_cpus(&[0, 2], &[0, 1]).unwrap_err().to_string();
        assert_eq!(e, "CPU 2 is not one this launcher may run on (0-1); pick from those or leave `cpus` out");
        assert_eq!(check_cpus(&[1, 1], &[0, 1]).unwrap_err().to_string(), "CPU 1 is named twice");
    }

    #[test]
    fn a_process_on_a_cpu_the_machine_lacks_is_refused_by_file_process_and_field() {
        let text = shipped().replace("nice = 10\ncpus = [1]", "nice = 10\ncpus = [4096]");
        assert!(text.contains("cpus = [4096]"));
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("far.toml");
        std::fs::write(&path, text).unwrap();
        let e = load_launch_file(&path).unwrap_err().to_string();
        assert!(e.starts_with(&format!("{}: process 'viewer', field `cpus`: CPU 4096 is not one this launcher may run on", path.display())), "{e}");
    }

    #[test]
    fn the_shipped_layout_puts_the_chain_on_one_cpu_and_the_viewer_on_another() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("trot.toml");
        std::fs::write(&path, shipped()).unwrap();
        assert_eq!(placement(&load_launch_file(&path).unwrap()), "physics, estimator, planner, controller on CPU 0; viewer on CPU 1");
    }
}
