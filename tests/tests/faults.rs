//! Fault injection from the launch file's `[[fault]]` tables: each scenario and its expected
//! reaction — counted, safe mode, recovery.

use quadvtc_shared::data::messages::{Command as CommandSample, Mode};
use quadvtc_tests::{
    assert_recovered, bin, launch_file, realtime_slot, repo_root, run_json, stack_slot, temp_dir, TestDir,
};
use std::path::{Path, PathBuf};
use std::process::Command;

/// A finished run: the test's directory (kept if the test fails), the run directory in it, and
/// the launcher's stderr.
struct Run {
    _dir: TestDir,
    out: PathBuf,
    stderr: String,
}

impl std::ops::Deref for Run {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.out
    }
}

impl Run {
    /// A JSON file of the run (`summary.json`, `physics.stats.json`, ...).
    fn json(&self, name: &str) -> serde_json::Value {
        run_json(&self.out, name, &self.stderr)
    }
}

/// Run the stack from a launch file with `faults` (TOML `[[fault]]` tables). A lockstep run takes
/// its [`stack_slot`] here; a real-time test holds its [`realtime_slot`] itself.
/// (Windows start half a tick early: simulation time is a float sum of 1-ms steps.)
fn run_with(tag: &str, clock: &str, duration: &str, faults: &str) -> Run {
    let _slot = (clock == "lockstep").then(stack_slot);
    let dir = temp_dir(tag);
    let launch = launch_file(&dir, &format!("viewer = \"none\"\n{faults}"), &[]);
    let out = dir.join("run");
    let result = Command::new(bin("quadvtc"))
        .args([
            "run",
            "--launch",
            launch.to_str().unwrap(),
            "--clock",
            clock,
            "--duration",
            duration,
            "--out",
            out.to_str().unwrap(),
        ])
        .current_dir(repo_root())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&result.stderr).into_owned();
    assert!(result.status.success(), "{stderr}");
    Run { _dir: dir, out, stderr }
}

fn stats(run: &Run, service: &str) -> serde_json::Value {
    run.json(&format!("{service}.stats.json"))
}

fn n(v: &serde_json::Value, key: &str) -> u64 {
    v[key].as_u64().unwrap_or_else(|| panic!("no {key} in {v}"))
}

#[test]
fn lost_sensor_and_estimate_samples_are_counted_and_the_lockstep_run_is_unchanged() {
    let faults = "[[fault]]\nkind = \"drop\"\nprocess = \"physics\"\nfrom_s = 0.9995\nuntil_s = 1.9995\nevery = 100\n\n\
                  [[fault]]\nkind = \"drop\"\nprocess = \"estimator\"\nfrom_s = 1.9995\nuntil_s = 2.9995\nevery = 250\n";
    let faulty = run_with("drop", "lockstep", "3.5", faults);
    let clean = run_with("drop-none", "lockstep", "3.5", "");
    let physics = stats(&faulty, "physics");
    assert_eq!(n(&physics, "sensors_lost_by_fault"), 10, "{physics}");
    // Each loss is noticed (no answer within 200 ms) and the tick's Sensors sent again.
    assert_eq!(n(&physics, "sensors_resent"), 14, "10 Sensors + 4 Estimates lost: {physics}");
    assert_eq!(n(&stats(&faulty, "estimator"), "sensors_seq_gaps"), 10);
    assert_eq!(n(&stats(&faulty, "controller"), "sensors_seq_gaps"), 10);
    assert_eq!(n(&stats(&faulty, "estimator"), "faults_applied"), 4);
    assert_eq!(n(&stats(&faulty, "planner"), "estimate_seq_gaps"), 4);
    assert_eq!(faulty.json("summary.json")["seq_gaps"], 24);
    // A lost sample, sent again, leaves the deterministic run exactly as it was.
    assert!(std::fs::read(faulty.join("truth.csv")).unwrap() == std::fs::read(clean.join("truth.csv")).unwrap());
}

#[test]
fn a_nan_torque_is_caught_and_damped_for_exactly_its_window() {
    let dir = run_with(
        "nan",
        "lockstep",
        "3",
        "[[fault]]\nkind = \"nan\"\nprocess = \"controller\"\nfrom_s = 0.9995\nuntil_s = 1.0105\n",
    );
    let controller = stats(&dir, "controller");
    assert_eq!(n(&controller, "faults_applied"), 11, "ticks 1000 ..= 1010: {controller}");
    assert_eq!(n(&controller, "non_finite_ticks"), 11);
    assert_eq!(n(&controller, "safe_ticks"), 11);
    assert_eq!(n(&controller, "mode_changes"), 2, "into safe mode and out again");
    let summary = dir.json("summary.json");
    assert_eq!(summary["fell"], false);
    assert_eq!(summary["safe_mode"]["gait_restarts"], 0, "11 ticks is a blip: the gait goes on");
}

#[test]
fn a_frozen_sensor_is_detected_within_3_ticks_and_the_gait_restarts_from_a_stand() {
    let dir = run_with(
        "freeze",
        "lockstep",
        "4",
        "[[fault]]\nkind = \"freeze\"\nprocess = \"physics\"\nfrom_s = 1.4995\nuntil_s = 1.5995\n",
    );
    assert_eq!(n(&stats(&dir, "physics"), "faults_applied"), 100);
    let controller = stats(&dir, "controller");
    // Ticks 1500 .. 1599 repeat tick 1499's reading; the third repeat (tick 1502) is judged
    // frozen, and so are the rest: 98 ticks of safe damping.
    assert_eq!(n(&controller, "frozen_sensor_ticks"), 98, "{controller}");
    let summary = dir.json("summary.json");
    assert_eq!(summary["safe_mode"]["gait_restarts"], 1, "{summary}");
    assert_eq!(summary["fell"], false, "{summary}");
    assert_eq!(n(&controller, "recovery_blends"), 1, "{controller}");
    assert_recovered(&dir, 1.0);
}

#[test]
fn a_physics_behind_its_schedule_slips_it_without_damping_a_healthy_stack() {
    let _slot = realtime_slot();
    // Physics stopped for 300 ms (a starved simulator), then 300 ticks behind its deadlines.
    let dir = run_with(
        "pause-physics",
        "realtime",
        "4",
        "[[fault]]\nkind = \"pause\"\nprocess = \"physics\"\nfrom_s = 1.5\nuntil_s = 1.8\n",
    );
    let physics = stats(&dir, "physics");
    // The schedule moved by the pause and the stack went on: stepping on through the missed
    // deadlines instead would leave all 300 ticks unanswered and the drives damping.
    assert!(n(&physics, "schedule_slips") >= 1, "{physics}");
    let slipped = physics["slipped_s"].as_f64().unwrap();
    assert!(slipped >= 0.25, "the pause moved the schedule by {slipped} s: {physics}");
    // No outage at the drives: an outage (50 ticks or more of damping in a row) restarts the gait
    // and blends the controller back in. The run's ordinary real-time misses (their rate depends
    // on the machine) are short watchdog blips that do neither.
    let summary = dir.json("summary.json");
    assert_eq!(summary["safe_mode"]["gait_restarts"], 0, "{summary}");
    assert_eq!(n(&stats(&dir, "controller"), "recovery_blends"), 0, "{physics}");
    assert_eq!(summary["fell"], false);
    assert_recovered(&dir, 1.0);
}

#[test]
fn delayed_commands_in_real_time_are_counted_and_physics_damps() {
    let _slot = realtime_slot();
    let dir = run_with(
        "delay",
        "realtime",
        "3",
        "[[fault]]\nkind = \"delay\"\nprocess = \"controller\"\nfrom_s = 1.0\nuntil_s = 1.1\ndelay_us = 5000\n",
    );
    let controller = stats(&dir, "controller");
    assert!(n(&controller, "faults_applied") >= 10, "{controller}");
    let physics = stats(&dir, "physics");
    assert!(n(&physics, "late_ticks") + n(&physics, "missed_ticks") >= 50, "{physics}");
    assert!(n(&physics, "safe_episodes") >= 1 && n(&physics, "safe_reaction_ticks") <= 3, "{physics}");
    assert_eq!(dir.json("summary.json")["fell"], false);
}

#[test]
fn the_real_time_clock_starts_once_the_warm_up_ticks_are_answered() {
    let _slot = realtime_slot();
    // The first four Commands 20 ms late each (a cold start): physics waits for each before its
    // clock runs, so the drives' 3-tick watchdog does not damp a stack that has not begun.
    let dir = run_with(
        "first-ticks",
        "realtime",
        "1",
        "[[fault]]\nkind = \"delay\"\nprocess = \"controller\"\nfrom_s = 0.0\nuntil_s = 0.0035\ndelay_us = 20000\n",
    );
    assert_eq!(n(&stats(&dir, "controller"), "faults_applied"), 4);
    let physics = stats(&dir, "physics");
    assert_eq!(n(&physics, "ticks"), 1000, "{physics}");
    let log = std::fs::read_to_string(dir.join("physics.log")).unwrap();
    let early: Vec<&str> = log
        .lines()
        .filter(|l| {
            l.contains("no command for")
                && l.split("tick ")
                    .nth(1)
                    .and_then(|t| t.split(':').next())
                    .and_then(|t| t.parse::<u64>().ok())
                    .is_some_and(|t| t < 25)
        })
        .collect();
    assert!(early.is_empty(), "the watchdog damped at start-up: {early:?}");
    assert!(physics["wall_s"].as_f64().unwrap() >= 1.075, "the 4 × 20-ms waits come before the 1-s clock: {physics}");
    // And the chain profile puts the 20 ms where they were spent: in the controller.
    let slowest: Vec<&serde_json::Value> = physics["chain_us"]["slowest"].as_array().unwrap().iter().take(4).collect();
    let mut ticks: Vec<u64> = slowest.iter().map(|s| s["tick"].as_u64().unwrap()).collect();
    ticks.sort();
    assert_eq!(ticks, [0, 1, 2, 3], "{slowest:?}");
    assert!(slowest.iter().all(|s| s["stages_us"][5].as_f64().unwrap() >= 20_000.0), "{slowest:?}");
}

#[test]
fn a_paused_planner_puts_the_controller_in_safe_mode_and_the_gait_restarts() {
    let _slot = realtime_slot();
    let dir = run_with(
        "pause",
        "realtime",
        "4",
        "[[fault]]\nkind = \"pause\"\nprocess = \"planner\"\nfrom_s = 1.5\nuntil_s = 1.8\n",
    );
    let stderr = &dir.stderr;
    assert!(stderr.contains("fault: paused planner") && stderr.contains("fault: resumed planner"), "{stderr}");
    let controller = stats(&dir, "controller");
    assert!(
        n(&controller, "safe_reaction_answered_ticks") <= 3
            && n(&controller, "safe_reaction_ticks") <= 3 + n(&controller, "skipped_ticks"),
        "{controller}"
    );
    // About 300 ticks without a fresh set-point, all answered in safe mode: counted on the
    // recorded commands as a stretch of ticks, not as the ticks the controller answered. A
    // controller the machine stalls skips the ticks physics stepped past meanwhile
    // (`skipped_ticks`: this VM stalls a process ~10 ms at a time; 81 skipped in one run, which
    // left 224 answered of the pause's ~300 while the watchdog held throughout).
    let commands: Vec<CommandSample> = quadvtc_shared::data::record::read(&dir.out).unwrap();
    let (mut longest, mut longest_from, mut from) = (0u64, 0u64, None::<u64>);
    for c in &commands {
        match (Mode::from_wire(c.mode) == Mode::Safe, from) {
            (true, None) => from = Some(c.header.tick),
            (true, Some(f)) if c.header.tick - f + 1 > longest => (longest, longest_from) = (c.header.tick - f + 1, f),
            (true, Some(_)) => {}
            (false, _) => from = None,
        }
    }
    assert!((250..=400).contains(&longest), "safe for {longest} ticks in a row, about 300 expected: {controller}");
    // The pause is timed in simulation time: it starts at tick 1500 (1.5 s at 1 kHz), the
    // watchdog's few ticks later, and a stretch that begins elsewhere was timed on another clock
    // (on the wall clock from readiness it began anywhere in 471-1402; docs/reliability.md).
    assert!(
        (1500..=1530).contains(&longest_from),
        "the safe stretch began at tick {longest_from}, expected 1500-1530: {stderr}"
    );
    assert!(n(&controller, "watchdog_safe_ticks") + n(&controller, "skipped_ticks") >= 250, "{controller}");
    let summary = dir.json("summary.json");
    assert!(summary["safe_mode"]["gait_restarts"].as_u64().unwrap() >= 1, "{summary}");
    assert_eq!(summary["fell"], false, "{summary}");
    // 300 ms of damping let the body sag 20–45 mm; the set-point is blended back in from there.
    assert!(n(&controller, "recovery_blends") >= 1, "{controller}");
    assert_recovered(&dir, 1.0);
}

#[test]
fn a_fault_on_the_wrong_process_is_refused_before_anything_starts() {
    let dir = temp_dir("fault-bad");
    let launch =
        launch_file(&dir, "[[fault]]\nkind = \"freeze\"\nprocess = \"planner\"\nfrom_s = 1.0\nuntil_s = 2.0\n", &[]);
    let out = Command::new(bin("quadvtc"))
        .args(["run", "--launch", launch.to_str().unwrap(), "--out", dir.join("run").to_str().unwrap()])
        .current_dir(repo_root())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("launch.toml: fault 1 (Freeze on planner): field `process`"), "{stderr}");
    assert!(!dir.join("run").join("physics.log").exists(), "nothing was started");
}
