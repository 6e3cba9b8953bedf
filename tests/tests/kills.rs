//! Nothing published is lost, a summary always: each control process killed with SIGKILL in the
//! middle of a run, in real time and in lockstep. The dead process's recorded stream and its CSV
//! reach the last tick it published (within 2 ticks), as the processes downstream of it and
//! physics's truth say; `summary.json` is written and names the death and its tick; the run
//! replays bit for bit up to the end of its chain.

use quadvtc_shared::data::logs;
use quadvtc_shared::data::messages::{Command, Estimate, Mode, Sensors, Setpoint};
use quadvtc_shared::data::record;
use quadvtc_tests::{quadvtc, realtime_slot, run_json, sigkill_when_running, start_run, temp_dir, wait_for_stack};
use std::path::Path;
use std::time::Duration;

/// The physics watchdog of the shipped config (`control.watchdog_ticks`): ticks without a command
/// before the drives damp on their own.
const WATCHDOG_TICKS: u64 = 3;

struct Killed {
    said: String,
    summary: serde_json::Value,
}

/// Run the paper's trot on `clock`, kill `victim` (`quadvtc-<role>`) with SIGKILL `after` the
/// stack runs, and wait for the launcher.
fn run_and_kill(dir: &Path, clock: &str, duration: &str, victim: &str, after: Duration) -> Killed {
    let _slot = realtime_slot();
    let child = start_run(dir, &["--clock", clock, "--duration", duration]);
    let pid = sigkill_when_running(victim, dir, after);
    let (succeeded, said) = wait_for_stack(child);
    assert!(!succeeded, "a dead control process fails the run: {said}");
    let summary = run_json(dir, "summary.json", &said);
    let role = victim.trim_start_matches("quadvtc-");
    let deaths = summary["deaths"].as_array().unwrap_or_else(|| panic!("no deaths in the summary: {summary}"));
    let death = deaths
        .iter()
        .find(|d| d["name"] == role)
        .unwrap_or_else(|| panic!("the summary does not name the dead {role}: {}", summary["deaths"]));
    assert_eq!(death["signal"], 9, "{death}");
    assert_eq!(death["pid"], pid, "{death}");
    assert!(death["how"].as_str().unwrap().contains("SIGKILL"), "{death}");
    assert!(summary.get("figures_error").is_none(), "the logs give the figures: {summary}");
    Killed { said, summary }
}

fn last_tick<T: record::Recorded>(dir: &Path) -> u64 {
    let samples: Vec<T> = record::read(dir).unwrap_or_else(|e| panic!("{e}"));
    samples.last().map(|s| s.header().tick).unwrap_or_else(|| panic!("{} is empty", T::STREAM))
}

fn truth_last(dir: &Path) -> u64 {
    logs::read_truth(&dir.join("truth.csv")).unwrap().last().unwrap().tick
}

fn estimate_csv_last(dir: &Path) -> u64 {
    logs::read_estimates(&dir.join("estimate.csv")).unwrap().last().unwrap().tick
}

/// The tick of the newest sample of the dead process that a process downstream of it used, or
/// (for the controller, whose Commands only physics takes) that physics's drives show.
fn last_published_seen(dir: &Path, role: &str, clock: &str) -> u64 {
    match role {
        // The estimator answers every Sensors sample with an Estimate of the same tick.
        "physics" => last_tick::<Estimate>(dir),
        // Each Set-point carries the send time of the Estimate it was planned from.
        "estimator" => {
            let estimates: Vec<Estimate> = record::read(dir).unwrap();
            let setpoints: Vec<Setpoint> = record::read(dir).unwrap();
            let used = setpoints
                .iter()
                .rev()
                .find_map(|p| estimates.iter().rev().find(|e| e.header.send_time_ns == p.chain.sent_ns[0]));
            used.expect("a set-point planned from a recorded estimate").header.tick
        }
        // Each Command carries the send time of the Set-point it tracked.
        "planner" => {
            let setpoints: Vec<Setpoint> = record::read(dir).unwrap();
            let commands: Vec<Command> = record::read(dir).unwrap();
            let used = commands
                .iter()
                .rev()
                .filter(|c| Mode::from_wire(c.mode) != Mode::Safe)
                .find_map(|c| setpoints.iter().rev().find(|p| p.header.send_time_ns == c.chain.sent_ns[1]));
            used.expect("a command that tracked a recorded set-point").header.tick
        }
        "controller" => match clock {
            // Physics steps a tick only with its command, and logs its truth after the step.
            "lockstep" => truth_last(dir),
            // Without commands the drives damp after the watchdog's ticks; the Sensors of the next
            // tick report the first damped step.
            _ => {
                let sensors: Vec<Sensors> = record::read(dir).unwrap();
                let onset = sensors
                    .iter()
                    .rev()
                    .find(|s| s.drives_damping_ticks == 1)
                    .expect("the drives damped after the controller died");
                onset.header.tick - 1 - WATCHDOG_TICKS
            }
        },
        _ => unreachable!(),
    }
}

/// The dead process's stream (and CSV) reach within 2 ticks of what was seen of it.
fn assert_nothing_lost(dir: &Path, role: &str, clock: &str, said: &str) {
    let seen = last_published_seen(dir, role, clock);
    let mut reached = vec![];
    match role {
        "physics" => {
            reached.push(("record/sensors.qrec", last_tick::<Sensors>(dir)));
            reached.push(("truth.csv", truth_last(dir)));
        }
        "estimator" => {
            reached.push(("record/estimate.qrec", last_tick::<Estimate>(dir)));
            reached.push(("estimate.csv", estimate_csv_last(dir)));
        }
        "planner" => reached.push(("record/setpoint.qrec", last_tick::<Setpoint>(dir))),
        "controller" => reached.push(("record/command.qrec", last_tick::<Command>(dir))),
        _ => unreachable!(),
    }
    for (file, last) in &reached {
        assert!(
            last.abs_diff(seen) <= 2,
            "{role} ({clock}): {file} ends at tick {last}, but tick {seen} was seen published; the run said:\n{said}"
        );
    }
}

/// `quadvtc replay` of the run: bit for bit up to the chain's end (in real time, the commands up
/// to the first one the controller answered with an older tick's set-point: a lockstep replay
/// answers every tick with its own).
fn assert_replays(dir: &Path, clock: &str) {
    let out = dir.join("replayed");
    let said = quadvtc(&["replay", dir.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&said.stderr);
    assert!(said.status.success(), "{err}");
    assert!(err.contains("replayed and compared up to tick"), "it says where each stream ends: {err}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("replay.json")).unwrap()).unwrap();
    let end = r["replayed_up_to_tick"].as_u64().expect("a chain end");
    assert!(end > 500, "{r}");
    if clock == "lockstep" {
        assert_eq!(r["identical"], true, "{r}");
        return;
    }
    for stream in ["estimate", "setpoint"] {
        assert_eq!(r["streams"][stream]["identical"], true, "{stream}: {}", r["streams"][stream]);
    }
    let setpoints: Vec<Setpoint> = record::read(dir).unwrap();
    let commands: Vec<Command> = record::read(dir).unwrap();
    let first_stale = commands
        .iter()
        .filter(|c| c.header.tick <= end)
        .find(|c| {
            setpoints
                .iter()
                .find(|p| p.header.tick == c.header.tick)
                .is_none_or(|p| p.header.send_time_ns != c.chain.sent_ns[1])
        })
        .map(|c| c.header.tick)
        .unwrap_or(end + 1);
    let replayed: Vec<Command> = record::read(&out).unwrap();
    let mut compared = 0;
    for c in commands.iter().filter(|c| c.header.tick < first_stale) {
        let again = replayed
            .iter()
            .find(|x| x.header.tick == c.header.tick)
            .unwrap_or_else(|| panic!("tick {} not replayed", c.header.tick));
        assert!(
            c.torques.iter().zip(&again.torques).all(|(a, b)| a.to_bits() == b.to_bits()) && c.mode == again.mode,
            "tick {}: recorded {:?}, replayed {:?}",
            c.header.tick,
            c.torques,
            again.torques
        );
        compared += 1;
    }
    assert!(compared > 0, "no command before the first stale set-point (tick {first_stale})");
}

fn killed(role: &str, clock: &str) {
    let dir = temp_dir(&format!("kill9-{role}-{clock}"));
    let (duration, after) = match clock {
        "lockstep" => ("10", Duration::from_millis(700)),
        _ => ("4", Duration::from_millis(1500)),
    };
    let k = run_and_kill(&dir, clock, duration, &format!("quadvtc-{role}"), after);
    let death_tick = k.summary["deaths"].as_array().unwrap().iter().find(|d| d["name"] == role).unwrap()
        ["last_tick_published"]
        .as_u64();
    assert!(death_tick.is_some_and(|t| t > 300), "the summary gives the tick it died at: {}", k.summary["deaths"]);
    assert_nothing_lost(&dir, role, clock, &k.said);
    assert_replays(&dir, clock);
}

#[test]
fn physics_killed_in_real_time_loses_nothing_it_published() {
    killed("physics", "realtime");
}

#[test]
fn estimator_killed_in_real_time_loses_nothing_it_published() {
    killed("estimator", "realtime");
}

#[test]
fn planner_killed_in_real_time_loses_nothing_it_published() {
    killed("planner", "realtime");
}

#[test]
fn controller_killed_in_real_time_loses_nothing_it_published() {
    killed("controller", "realtime");
}

#[test]
fn physics_killed_in_lockstep_loses_nothing_it_published() {
    killed("physics", "lockstep");
}

#[test]
fn estimator_killed_in_lockstep_loses_nothing_it_published() {
    killed("estimator", "lockstep");
}

#[test]
fn planner_killed_in_lockstep_loses_nothing_it_published() {
    killed("planner", "lockstep");
}

#[test]
fn controller_killed_in_lockstep_loses_nothing_it_published() {
    killed("controller", "lockstep");
}
