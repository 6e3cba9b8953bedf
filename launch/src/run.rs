//! `quadvtc run`: the launcher and supervisor of the multiprocess stack.
//!
//! It resolves a launch file ([`crate::launch_file`]), gives the run its own iceoryx2 isolation
//! (root directory and file prefix from a fresh run id), starts every service as a child
//! process, waits until each one's iceoryx2 node is up, lets physics run the clock (restarting a
//! process that died, when the launch file allows it; applying pause faults), then stops the
//! rest, removes the run's iceoryx2 files and writes `summary.json` ([`crate::summary`]).

use crate::launch_file::{resolve, ProcessSpec, ResolvedRun, Restart};
pub use crate::processes::ProcessOutcome;
use crate::processes::{
    apply_scheduling, describe, die_with_launcher, pin_child, resolve_binary, rss_kib, stop_all, Running,
};
use crate::summary::{summarise, RunFacts};
use anyhow::{Context, Result};
use quadvtc_ipc::faults::{Fault, FaultKind};
pub use quadvtc_ipc::{alive_node_names, remove_run_resources, run_resources_left};
use quadvtc_ipc::{claim_run, sweep_stale_runs};
use quadvtc_shared::run::options::{Clock, ControllerKind, Role, ViewerMode};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

pub use crate::request::RunRequest;

fn new_run_id() -> String {
    let nanos =
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.subsec_nanos()).unwrap_or(0);
    format!("{:04x}{:04x}", std::process::id() & 0xffff, (nanos >> 8) & 0xffff)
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
    let ResolvedRun {
        launch,
        config_path,
        sources,
        config,
        robot,
        clock,
        controller,
        duration,
        viewer: viewer_mode,
        dir,
        params,
    } = resolve(request, controller_override, dir_override, "")?;
    let is_viewer = |p: &ProcessSpec| p.role() == Role::Viewer;
    let mut specs: Vec<ProcessSpec> =
        launch.process.iter().filter(|p| viewer_mode != ViewerMode::None || !is_viewer(p)).cloned().collect();
    if let Some(endpoint) = &request.bridge {
        check_bridge(request)?;
        specs.retain(|p| p.role() != Role::Bridge);
        let mut spec = ProcessSpec::bridge(endpoint, &launch);
        if let Some(file) = &request.bridge_config {
            spec.args.extend(["--security".to_string(), absolute(file).display().to_string()]);
        }
        if request.insecure {
            spec.args.push("--insecure".to_string());
        }
        if let Some(rate) = request.bridge_rate_hz {
            spec.args.extend(["--rate-hz".to_string(), rate.to_string()]);
        }
        specs.push(spec);
    }
    // Physics waits for the Truth subscriptions of the processes beside the control loop (the
    // viewer, the bridge) before tick 0: a subscriber joining later makes the chain's publishers
    // map its segments in the middle of the first ticks, which can put tick 0 past the watchdog.
    let viewers = specs.iter().filter(|p| is_viewer(p) || p.role() == Role::Bridge).count();
    let grouping = crate::launch_file::grouping(&specs).map_err(|e| anyhow::anyhow!("the processes: {e}"))?;
    // What a killed launcher left behind goes first (its files finished, its iceoryx2 removed);
    // then this run is claimed.
    finish_left_over_files(None);
    for stale in sweep_stale_runs() {
        eprintln!("quadvtc run: removed the resources of run {stale}, whose launcher is gone");
    }
    let run_id = new_run_id();
    remove_run_resources(&run_id);
    claim_run(&run_id)?;
    quadvtc_ipc::record_run_dir(&run_id, &dir.canonicalize().unwrap_or_else(|_| dir.clone()))?;

    let common: Vec<String> = vec![
        "--config".into(),
        config_path.display().to_string(),
        "--run-id".into(),
        run_id.clone(),
        "--run-dir".into(),
        dir.display().to_string(),
        "--clock".into(),
        clock.to_string(),
        "--controller".into(),
        controller.to_string(),
        "--duration".into(),
        duration.to_string(),
        "--peer-timeout".into(),
        launch.peer_timeout_s.to_string(),
        "--expect-viewers".into(),
        viewers.to_string(),
        "--grouping".into(),
        grouping.to_string(),
    ];
    let mut common = common;
    if !launch.fault.is_empty() {
        let path = dir.join("faults.json");
        std::fs::write(&path, serde_json::to_string_pretty(&launch.fault)?)
            .with_context(|| format!("cannot write {}", path.display()))?;
        common.extend(["--faults".to_string(), path.display().to_string()]);
    }
    if !launch.command.is_empty() {
        let path = dir.join("commands.json");
        std::fs::write(&path, serde_json::to_string_pretty(&launch.command)?)
            .with_context(|| format!("cannot write {}", path.display()))?;
        common.extend(["--commands".to_string(), path.display().to_string()]);
    }
    // A run directory used again: its changes are this run's alone.
    let _ = std::fs::remove_file(dir.join("params.log"));
    if !params.is_empty() {
        let path = dir.join("params.json");
        std::fs::write(&path, serde_json::to_string_pretty(&params)?)
            .with_context(|| format!("cannot write {}", path.display()))?;
        common.extend(["--params".to_string(), path.display().to_string()]);
    }
    if request.record.unwrap_or(launch.record) {
        common.push("--record".into());
    }
    if let Some(handoff) = request.handoff {
        common.extend(["--handoff".to_string(), handoff.to_string()]);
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
        if spec.nodes.iter().any(|r| Role::CONTROL.contains(r)) {
            let nodes: Vec<&str> = spec.nodes.iter().map(|r| r.name()).collect();
            extra.extend(["--nodes".to_string(), nodes.join(",")]);
        }
        if is_viewer(spec) {
            extra.extend(["--viewer".to_string(), viewer_mode.to_string()]);
            if let Some(j) = join {
                extra.extend([
                    "--recording-id".to_string(),
                    j.recording_id.clone(),
                    "--prefix".to_string(),
                    j.prefix.clone(),
                ]);
            }
        }
        let mut command = Command::new(&binary);
        command.args(&common).args(&extra).args(&spec.args).stdin(Stdio::null()).stdout(log.try_clone()?).stderr(log);
        die_with_launcher(&mut command);
        pin_child(&mut command, &spec.cpus);
        let child =
            command.spawn().with_context(|| format!("cannot start process '{}' ({})", spec.name, binary.display()))?;
        if let Some(warning) = apply_scheduling(child.id(), spec, clock) {
            eprintln!("quadvtc run: warning: {warning}");
        }
        Ok(Running { spec: spec.clone(), child, outcome: None, restarts: 0, killed: false })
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
    // Pauses (SIGSTOP/SIGCONT): each stops its process when the simulation reaches `from_s` and
    // lets it go on `until_s - from_s` of wall time later (in lockstep the simulated world waits
    // for a stopped process, so its clock would never reach `until_s`): (fault, stopped at, done).
    let mut pauses: Vec<(Fault, Option<Instant>, bool)> =
        launch.fault.iter().filter(|f| f.kind == FaultKind::Pause).map(|f| (f.clone(), None, false)).collect();
    eprintln!(
        "quadvtc run: {} processes started (run id {run_id}, {clock} clock, {controller} controller, {duration} s) -> {}",
        processes.len(),
        dir.display()
    );

    // Ready: every service's node is alive.
    let ready_start = Instant::now();
    let mut failures = Vec::new();
    loop {
        let names = alive_node_names(&run_id).unwrap_or_default();
        if specs.iter().flat_map(|p| &p.nodes).all(|r| names.iter().any(|n| n == r.name())) {
            eprintln!("quadvtc run: all services ready after {:.0} ms", ready_start.elapsed().as_secs_f64() * 1e3);
            break;
        }
        if let Some(dead) = processes.iter_mut().find_map(|p| p.poll().cloned()) {
            let log = dir.join(format!("{}.log", dead.name));
            let said =
                crate::processes::last_log_line(&log).map(|l| format!(": {l} ({})", log.display())).unwrap_or_default();
            failures.push(format!("{} before the stack was ready{said}", describe(&dead)));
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
    let mut sim_clock = None;
    if !pauses.is_empty() && failures.is_empty() {
        match crate::sim_clock::SimClock::join(&run_id, clock, config.dt()) {
            Ok(c) => sim_clock = Some(c),
            Err(e) => failures.push(format!("cannot follow the simulation's clock for the pause faults: {e:#}")),
        }
    }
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
                            std::io::Write::write_all(
                                log,
                                format!("{t:.3},{},{},{kib}\n", p.spec.name, p.child.id()).as_bytes(),
                            )?;
                        }
                    }
                }
            }
            let sim_now = match sim_clock.as_mut().map(|c| c.now_s()) {
                Some(Ok(t)) => t,
                Some(Err(e)) => {
                    failures.push(format!("lost the simulation's clock for the pause faults: {e:#}"));
                    break;
                }
                None => None,
            };
            for (fault, stopped_at, done) in pauses.iter_mut().filter(|p| !p.2) {
                let Some(target) =
                    processes.iter_mut().find(|p| p.spec.answers_to(&fault.process) && p.outcome.is_none())
                else {
                    continue;
                };
                match *stopped_at {
                    None if sim_now.is_some_and(|t| t >= fault.from_s) => {
                        target.signal(libc::SIGSTOP);
                        *stopped_at = Some(Instant::now());
                        eprintln!(
                            "quadvtc run: fault: paused {} (pid {}) at simulation time {:.3} s",
                            fault.process,
                            target.child.id(),
                            sim_now.unwrap_or_default()
                        );
                    }
                    Some(at) if at.elapsed().as_secs_f64() >= fault.until_s - fault.from_s => {
                        target.signal(libc::SIGCONT);
                        *done = true;
                        eprintln!(
                            "quadvtc run: fault: resumed {} (pid {}) after {:.3} s",
                            fault.process,
                            target.child.id(),
                            at.elapsed().as_secs_f64()
                        );
                    }
                    _ => {}
                }
            }
            let mut physics_done = false;
            for p in processes.iter_mut() {
                let critical = p.spec.critical;
                if let Some(outcome) = p.poll().cloned() {
                    let failed = outcome.exit_code != Some(0);
                    if failed
                        && p.spec.restart == Restart::OnFailure
                        && clock == Clock::Realtime
                        && p.restarts < p.spec.max_restarts
                    {
                        let restarts = p.restarts + 1;
                        eprintln!(
                            "quadvtc run: {}; restarting it ({restarts} of at most {})",
                            describe(&outcome),
                            p.spec.max_restarts
                        );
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
                    } else if outcome.nodes.contains(&Role::Physics) {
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
    // The launcher's own node leaves before the run's iceoryx2 files are counted.
    drop(sim_clock.take());
    // Let the downstream services see physics leave and finish by themselves, then stop the rest.
    let grace_start = Instant::now();
    while failures.is_empty()
        && processes.iter_mut().any(|p| p.poll().is_none())
        && grace_start.elapsed() < Duration::from_secs(3)
    {
        std::thread::sleep(Duration::from_millis(5));
    }
    stop_all(&mut processes, Duration::from_secs(2));
    let wall_s = wall_start.elapsed().as_secs_f64();
    let last: Vec<ProcessOutcome> =
        processes.iter_mut().map(|p| p.poll().cloned().expect("every process has ended")).collect();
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
    eprintln!(
        "quadvtc run: removed {} iceoryx2 file(s) of run {run_id}; {} left",
        resources_removed.len(),
        resources_left.len()
    );

    // What a process that died had handed to its files' writers and they had not yet written
    // (every process has ended: nobody writes these files any more).
    let recovered = finish_left_over_files(Some(&dir));

    let end_config = crate::launch_file::write_end_config(&dir, &config);
    // A summary always, whatever died: the figures if the logs allow them, else what is known.
    let summary = summarise(
        &RunFacts { dir: &dir, config: &config, sources: &sources, robot: &robot, controller, clock, duration, wall_s },
        &outcomes,
        &recovered,
    );
    if let Some(e) = summary.get("figures_error").and_then(|e| e.as_str()) {
        failures.push(format!("the summary has no figures: {e}"));
    }
    std::fs::write(dir.join("summary.json"), serde_json::to_string_pretty(&summary)? + "\n")
        .with_context(|| format!("cannot write {}", dir.join("summary.json").display()))?;
    end_config?;
    Ok(RunResult { dir, run_id, resources_removed, resources_left, summary, failures })
}

/// Write out what dead writers left in their rings ([`quadvtc_shared::data::leftovers`]), for the files
/// inside `dir` (any, with `None`), saying so on stderr; returns what was finished.
pub fn finish_left_over_files(dir: Option<&Path>) -> Vec<quadvtc_shared::data::leftovers::Drained> {
    let mut finished = Vec::new();
    for result in quadvtc_shared::data::leftovers::drain_orphans(dir) {
        match result {
            Ok(d) => {
                if d.recovered > 0 || d.cut_bytes > 0 {
                    eprintln!(
                        "quadvtc run: {}: {} value(s) that process {} had handed over and not written, now written{}",
                        d.file.display(),
                        d.recovered,
                        d.writer_pid,
                        if d.cut_bytes > 0 {
                            format!(" (after removing the {} bytes of its interrupted last write)", d.cut_bytes)
                        } else {
                            String::new()
                        }
                    );
                }
                finished.push(d);
            }
            Err(e) => eprintln!("quadvtc run: warning: cannot finish a dead writer's file: {e} (the ring is kept)"),
        }
    }
    finished
}

/// `--bridge` with its `--bridge-config` and `--insecure`, checked before anything starts: a
/// bad endpoint, a bad config, or a listen beyond loopback that is not secured, named with
/// what to do (the bridge checks again itself, for launch files that start it).
pub fn check_bridge(request: &RunRequest) -> Result<()> {
    let Some(endpoint) = &request.bridge else { return Ok(()) };
    let security = request.bridge_config.as_deref().map(quadvtc_bridge::security::BridgeSecurity::load).transpose()?;
    quadvtc_bridge::security::check_listen(endpoint, security.as_ref(), request.insecure)?;
    if request.insecure {
        eprintln!(
            "quadvtc run: warning: --insecure: anyone who reaches {endpoint} may read every topic and steer the robot"
        );
    }
    Ok(())
}

fn absolute(path: &Path) -> PathBuf {
    std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf())
}
