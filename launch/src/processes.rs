//! The launcher's child processes: starting one where and how its launch file says (binary,
//! CPUs, scheduling, death with the launcher), watching it, stopping it, and saying how it ended.

use crate::launch_file::ProcessSpec;
use quadvtc_shared::run::options::{Clock, Role};
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

/// How one process ended.
#[derive(Debug, Clone)]
pub struct ProcessOutcome {
    /// The process's name in the launch file, and the nodes it ran.
    pub name: String,
    pub nodes: Vec<Role>,
    pub pid: u32,
    pub exit_code: Option<i32>,
    /// What ended it, when not a normal exit (signal).
    pub signal: Option<i32>,
    /// The launcher killed it (SIGKILL), as it did not stop within the grace after SIGTERM.
    pub killed_by_launcher: bool,
}

/// An executable: beside this one (a cargo build puts all binaries in one folder), else as given.
pub fn resolve_binary(binary: &str) -> PathBuf {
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

pub(crate) struct Running {
    pub(crate) spec: ProcessSpec,
    pub(crate) child: Child,
    pub(crate) outcome: Option<ProcessOutcome>,
    /// How many times this process was restarted before this incarnation.
    pub(crate) restarts: u32,
    /// The launcher sent it SIGKILL.
    pub(crate) killed: bool,
}

/// The launch file's scheduling for a started process: SCHED_FIFO (real-time clock only) and
/// nice. Returns a warning when the system refused.
pub(crate) fn apply_scheduling(pid: u32, spec: &ProcessSpec, clock: Clock) -> Option<String> {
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
    (!refused.is_empty())
        .then(|| format!("{}: {} refused; it runs under the normal scheduler", spec.name, refused.join(", ")))
}

/// The child runs on `cpus` from its first instruction: set between fork and exec, so that no
/// thread it starts (the viewer's rerun threads start at once) escapes to other cores.
pub(crate) fn pin_child(command: &mut Command, cpus: &[usize]) {
    use std::os::unix::process::CommandExt;
    if cpus.is_empty() {
        return;
    }
    let set = crate::launch_file::cpu_set(cpus);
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
pub(crate) fn rss_kib(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

/// The child gets SIGTERM when the launcher dies, however it dies (even `kill -9`): no service
/// outlives the launcher. (A launcher that died before the child set this up is caught by the
/// parent-pid check.)
pub(crate) fn die_with_launcher(command: &mut Command) {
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
    pub(crate) fn poll(&mut self) -> Option<&ProcessOutcome> {
        if self.outcome.is_none() {
            if let Ok(Some(status)) = self.child.try_wait() {
                use std::os::unix::process::ExitStatusExt;
                self.outcome = Some(ProcessOutcome {
                    name: self.spec.name.clone(),
                    nodes: self.spec.nodes.clone(),
                    pid: self.child.id(),
                    exit_code: status.code(),
                    signal: status.signal(),
                    killed_by_launcher: self.killed,
                });
            }
        }
        self.outcome.as_ref()
    }

    pub(crate) fn signal(&mut self, sig: libc::c_int) {
        if self.outcome.is_none() {
            self.killed |= sig == libc::SIGKILL;
            // SAFETY: kill with a pid we own (our child, not yet reaped).
            unsafe { libc::kill(self.child.id() as libc::pid_t, sig) };
        }
    }
}

pub(crate) fn describe(outcome: &ProcessOutcome) -> String {
    format!("{} (pid {}) {}", outcome.name, outcome.pid, outcome.how())
}

impl ProcessOutcome {
    /// How it ended, as a phrase: `exited with code 1`, `was killed by signal 9 (SIGKILL)`.
    pub fn how(&self) -> String {
        match (self.exit_code, self.signal) {
            (Some(code), _) => format!("exited with code {code}"),
            (None, Some(sig)) if self.killed_by_launcher => {
                format!("was killed by the launcher (signal {sig}, {}) after it did not stop in time", signal_name(sig))
            }
            (None, Some(sig)) => format!("was killed by signal {sig} ({})", signal_name(sig)),
            _ => "ended".into(),
        }
    }
}

/// The usual name of a Linux signal.
pub fn signal_name(sig: i32) -> &'static str {
    match sig {
        libc::SIGHUP => "SIGHUP",
        libc::SIGINT => "SIGINT",
        libc::SIGQUIT => "SIGQUIT",
        libc::SIGILL => "SIGILL",
        libc::SIGABRT => "SIGABRT",
        libc::SIGBUS => "SIGBUS",
        libc::SIGFPE => "SIGFPE",
        libc::SIGKILL => "SIGKILL",
        libc::SIGSEGV => "SIGSEGV",
        libc::SIGPIPE => "SIGPIPE",
        libc::SIGTERM => "SIGTERM",
        _ => "a signal",
    }
}

/// How long a process may take to stop after SIGTERM before it is killed: the viewer closes its
/// recording files then, which may take longer after a run it fell behind in (it has released its
/// iceoryx2 resources first).
pub(crate) fn stop_grace(role: Role, grace: Duration) -> Duration {
    match role {
        Role::Viewer => grace.max(VIEWER_CLOSE_GRACE),
        _ => grace,
    }
}

/// See [`stop_grace`].
pub const VIEWER_CLOSE_GRACE: Duration = Duration::from_secs(20);

/// Stop every process still running: SIGTERM, then SIGKILL after `grace` (the viewer's own, longer
/// one: [`stop_grace`]).
pub(crate) fn stop_all(processes: &mut [Running], grace: Duration) {
    for p in processes.iter_mut() {
        // A paused process (fault injection) must run to see its SIGTERM.
        p.signal(libc::SIGCONT);
        p.signal(libc::SIGTERM);
    }
    let start = Instant::now();
    while processes.iter_mut().any(|p| p.poll().is_none()) {
        for p in processes.iter_mut().filter(|p| !p.killed && start.elapsed() > stop_grace(p.spec.role(), grace)) {
            p.signal(libc::SIGKILL);
        }
        if processes.iter_mut().all(|p| p.killed || p.poll().is_some()) {
            for p in processes.iter_mut() {
                let _ = p.child.wait();
                p.poll();
            }
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// The last non-empty line of a process's log (what a process that died early said last), without
/// the log's timestamp and level when they are there; `None` for a missing or empty log.
pub(crate) fn last_log_line(log: &Path) -> Option<String> {
    let text = std::fs::read(log).ok()?;
    let text = String::from_utf8_lossy(&text);
    // A panic's last line is Rust's hint about backtraces; the panic message is the line before.
    let line = text
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| !l.is_empty() && !l.starts_with("note: run with `RUST_BACKTRACE"))?;
    // tracing's format: `2026-12-21T14:00:00.123456Z ERROR physics: why`.
    let message = match line.split_once(": ") {
        Some((head, rest)) if head.contains("ERROR") || head.contains("WARN") || head.contains("INFO") => rest,
        _ => line,
    };
    Some(message.chars().take(300).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_last_line_of_a_log_is_its_message() {
        let dir = std::env::temp_dir().join(format!("quadvtc-last-line-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let log = dir.join("bridge.log");
        std::fs::write(&log, "2026-12-21T14:00:00.1Z  INFO bridge: starting\n2026-12-21T14:00:00.2Z ERROR bridge: cannot listen on tcp/127.0.0.1:7447: Address in use\n\n").unwrap();
        assert_eq!(last_log_line(&log).as_deref(), Some("cannot listen on tcp/127.0.0.1:7447: Address in use"));
        std::fs::write(&log, "").unwrap();
        assert_eq!(last_log_line(&log), None);
        assert_eq!(last_log_line(&dir.join("none.log")), None);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
