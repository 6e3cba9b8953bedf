//! The same stack on MuJoCo (`--engine mujoco`): the paper's figures, the robots of
//! docs/robots.md at their derived gaits, a deterministic lockstep, and faults as under rapier.
//! Built with `quadvtc-tests/mujoco` (scripts/features), which needs binaries built with
//! `quadvtc/mujoco`.
#![cfg(feature = "mujoco")]

use quadvtc_tests::{
    assert_trots, example_robot, launch_file, quadvtc, realtime_slot, repo_root, run_json, sigkill_when_running,
    stack_slot, start_run, temp_dir, wait_for_stack, ROBOTS,
};
use std::path::Path;

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

fn f(s: &serde_json::Value, key: &str) -> f64 {
    s[key].as_f64().unwrap_or_else(|| panic!("{key} in {s}"))
}

/// The paper's trot, VTC against OLC, in four processes on MuJoCo: Fig. 19–21's bounds (VTC
/// pitch within 3°, roll within 1°, its peak to peak at most 0.7 of OLC's in both), at least 80 %
/// of the ideal travel, and the lockstep deterministic: the same truth.csv in one process, twice.
/// (The travel needs the ground's torsional friction, the default: with point contacts the
/// paper's skidding stance, eq. 24, makes 78 %; docs/engines.md.)
#[test]
fn the_paper_trot_keeps_its_figures_on_mujoco_and_its_lockstep_is_deterministic() {
    let _slot = stack_slot();
    let dir = temp_dir("engines-paper");
    let out = quadvtc(&["run", "--engine", "mujoco", "--compare", "--viewer", "none", "--out", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (vtc, olc) = (summary(&dir.join("vtc")), summary(&dir.join("olc")));
    let report = format!("vtc {vtc}\nolc {olc}");
    assert_eq!(vtc["engine"], "mujoco", "{report}");
    assert_eq!(vtc["processes"].as_array().map(Vec::len), Some(4), "{report}");
    assert_eq!((vtc["fell"].as_bool(), olc["fell"].as_bool()), (Some(false), Some(false)), "{report}");
    assert!(f(&vtc, "pitch_max_abs_deg") <= 3.0, "pitch within 3° (Fig. 19): {report}");
    assert!(f(&vtc, "roll_max_abs_deg") <= 1.0, "roll within 1° (Fig. 20): {report}");
    assert!(f(&vtc, "pitch_p2p_deg") <= 0.7 * f(&olc, "pitch_p2p_deg"), "{report}");
    assert!(f(&vtc, "roll_p2p_deg") <= 0.7 * f(&olc, "roll_p2p_deg"), "{report}");
    assert!(f(&vtc, "estimator_attitude_rmse_deg") <= 0.5, "{report}");
    assert!(f(&vtc, "travel_m") >= 0.8 * f(&vtc, "ideal_travel_m"), "travel ≥ 80 %: {report}");
    assert_eq!(vtc["sim_ticks"], 10000);
    assert_eq!(vtc["seq_gaps"], 0);

    let four = std::fs::read(dir.join("vtc/truth.csv")).unwrap();
    for k in 0..2 {
        let one = dir.join(format!("one-{k}"));
        let out = quadvtc(&[
            "run",
            "--engine",
            "mujoco",
            "--in-process",
            "--viewer",
            "none",
            "--no-record",
            "--out",
            one.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        assert!(std::fs::read(one.join("truth.csv")).unwrap() == four, "run {k} in one process differs from four");
    }
}

/// Go1's sideways push target (0.35·√(g·h)) holds on MuJoCo at all 8 gait phases. It needs the
/// ground's torsional friction, the default: with point contacts Go1 stands on one foot after
/// the push at phases 0 and 4 and yaws until it is not recovered within 1 s (docs/engines.md).
#[test]
fn go1_takes_its_sideways_push_at_every_phase_on_mujoco() {
    let dir = temp_dir("engines-go1-pushes");
    let out = quadvtc(&[
        "robustness",
        "--targets",
        "--all-phases",
        "--axes",
        "push_lateral",
        "--controller",
        "vtc",
        "--engine",
        "mujoco",
        "--urdf",
        example_robot(ROBOTS[0].1).to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let table = std::fs::read_to_string(dir.join("targets.md")).unwrap();
    assert!(table.contains("| push_lateral |") && table.contains("Survived (8 phases)"), "{table}");
}

/// Go1, A1, Go2 and Solo-12 at their derived gaits on MuJoCo: docs/robots.md's bounds, as on rapier.
#[test]
fn go1_a1_go2_and_solo12_trot_on_mujoco_within_the_robots_bounds() {
    let dir = temp_dir("engines-robots");
    for (name, path) in ROBOTS {
        let out_dir = dir.join(name);
        let out = quadvtc(&[
            "run",
            "--engine",
            "mujoco",
            "--in-process",
            "--viewer",
            "none",
            "--no-record",
            "--duration",
            "10",
            "--urdf",
            example_robot(path).to_str().unwrap(),
            "--out",
            out_dir.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{name}: {}", String::from_utf8_lossy(&out.stderr));
        let s = summary(&out_dir);
        assert_eq!(s["engine"], "mujoco");
        assert_trots(name, &s);
        quadvtc_tests::assert_feet_hold(name, &s);
    }
}

/// A controller killed with SIGKILL in the middle of a MuJoCo run: the run fails naming the
/// death, the truth reaches the last command sent, the summary is written.
#[test]
fn a_killed_controller_on_mujoco_is_named_and_the_run_still_summarised() {
    let _slot = realtime_slot();
    let dir = temp_dir("engines-kill");
    // Long enough that the kill, 0.3 s of wall time in, lands mid-run at MuJoCo's 8–10× real time.
    let child = start_run(&dir, &["--engine", "mujoco", "--clock", "lockstep", "--duration", "10"]);
    let pid = sigkill_when_running("quadvtc-controller", &dir, std::time::Duration::from_millis(300));
    let (succeeded, said) = wait_for_stack(child);
    assert!(!succeeded, "a dead control process fails the run: {said}");
    let summary = run_json(&dir, "summary.json", &said);
    assert_eq!(summary["engine"], "mujoco");
    let death = summary["deaths"]
        .as_array()
        .and_then(|d| d.iter().find(|d| d["name"] == "controller").cloned())
        .unwrap_or_else(|| panic!("the summary names the dead controller: {summary}"));
    assert_eq!((death["signal"].as_u64(), death["pid"].as_i64()), (Some(9), Some(i64::from(pid))), "{death}");
    assert!(summary.get("figures_error").is_none(), "the logs give the figures: {summary}");
    // In lockstep physics steps a tick only with its command and logs its truth after the step:
    // the truth reaches the last command the controller sent.
    let commands: Vec<quadvtc_shared::data::messages::Command> =
        quadvtc_shared::data::record::read(&dir).unwrap_or_else(|e| panic!("{e}"));
    let sent = commands.last().map(|c| c.header.tick).expect("recorded commands");
    let truth = quadvtc_shared::data::logs::read_truth(&dir.join("truth.csv")).unwrap();
    let last = truth.last().unwrap().tick;
    assert!(last.abs_diff(sent) <= 2, "truth ends at tick {last}, the last command was for tick {sent}");
    assert!(last > 300 && last < 9900, "killed in the middle: truth ends at tick {last}");
}

/// Commands delayed 5 ms for 0.1 s in real time on MuJoCo: counted late, and physics damps
/// within 3 ticks, as under rapier (tests/tests/faults.rs).
#[test]
fn delayed_commands_in_real_time_on_mujoco_are_counted_and_physics_damps() {
    let _slot = realtime_slot();
    let dir = temp_dir("engines-delay");
    let launch = launch_file(
        &dir,
        "viewer = \"none\"\n[[fault]]\nkind = \"delay\"\nprocess = \"controller\"\nfrom_s = 1.0\nuntil_s = 1.1\ndelay_us = 5000\n",
        &[],
    );
    let out = dir.join("run");
    let result = std::process::Command::new(quadvtc_tests::bin("quadvtc"))
        .args(["run", "--engine", "mujoco", "--launch", launch.to_str().unwrap(), "--clock", "realtime"])
        .args(["--duration", "3", "--out", out.to_str().unwrap()])
        .current_dir(repo_root())
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&result.stderr).into_owned();
    assert!(result.status.success(), "{said}");
    let controller = run_json(&out, "controller.stats.json", &said);
    assert!(controller["faults_applied"].as_u64().unwrap_or(0) >= 10, "{controller}");
    let physics = run_json(&out, "physics.stats.json", &said);
    let late = physics["late_ticks"].as_u64().unwrap_or(0) + physics["missed_ticks"].as_u64().unwrap_or(0);
    assert!(late >= 50, "{physics}");
    assert!(
        physics["safe_episodes"].as_u64().unwrap_or(0) >= 1
            && physics["safe_reaction_ticks"].as_u64().unwrap_or(99) <= 3,
        "{physics}"
    );
    let s = run_json(&out, "summary.json", &said);
    assert_eq!((s["engine"].as_str(), s["fell"].as_bool()), (Some("mujoco"), Some(false)), "{s}");
}
