//! One node graph, grouped into processes as the launch file says: four processes (the design
//! card's), three, two (physics | control) and one give the same run; a killed process of the
//! two-process grouping is restarted with all its nodes.

use quadvtc_tests::{
    assert_recovered, bin, repo_file, repo_root, run_json, stack_slot, temp_dir, wait_for_pid, wait_until_running,
};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

/// A launch file in `dir` for the repository's config: `top` at the top, then one process per
/// `(name, binary, nodes, extra lines)`, the control chain on CPU 0 (no viewer).
fn grouped_launch(dir: &Path, top: &str, processes: &[(&str, &str, &str, &str)]) -> PathBuf {
    let mut text = format!(
        "config = \"{}\"\ncontroller = \"vtc\"\npeer_timeout_s = 10.0\nready_timeout_s = 20.0\nviewer = \"none\"\n{top}\n",
        repo_file("assets/quadvtc.toml").display()
    );
    for (name, binary, nodes, extra) in processes {
        text += &format!("\n[[process]]\nname = \"{name}\"\nbinary = \"{binary}\"\nfifo_priority = 50\ncpus = [0]\n");
        if !nodes.is_empty() {
            text += &format!("nodes = [{nodes}]\n");
        }
        text += extra;
        text += "\n";
    }
    let path = dir.join(format!("launch-{}.toml", processes.len()));
    std::fs::write(&path, text).unwrap();
    path
}

fn run_launch(launch: &Path, out: &Path) -> String {
    let said = Command::new(bin("quadvtc"))
        .args(["run", "--launch", launch.to_str().unwrap(), "--duration", "3", "--viewer", "none"])
        .args(["--out", out.to_str().unwrap()])
        .current_dir(repo_root())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&said.stderr).into_owned();
    assert!(said.status.success(), "{}: {stderr}", launch.display());
    stderr
}

#[test]
fn four_three_two_and_one_process_write_the_same_truth_byte_for_byte() {
    let _slot = stack_slot();
    let dir = temp_dir("groupings");
    let three = grouped_launch(
        &dir,
        "clock = \"lockstep\"",
        &[
            ("physics", "quadvtc-physics", "", ""),
            ("front", "quadvtc-control", "\"estimator\", \"planner\"", ""),
            ("controller", "quadvtc-controller", "", ""),
        ],
    );
    let runs = [
        ("4", repo_file("launch/trot.toml"), 4),
        ("3", three, 3),
        ("2", repo_file("launch/trot-2proc.toml"), 2),
        ("1", repo_file("launch/trot-1proc.toml"), 1),
    ];
    let reference = dir.join("run-4");
    for (tag, launch, processes) in &runs {
        let out = dir.join(format!("run-{tag}"));
        let said = run_launch(launch, &out);
        let summary = run_json(&out, "summary.json", &said);
        assert_eq!(summary["processes"].as_array().unwrap().len(), *processes, "{summary}");
        assert_eq!(summary["sim_ticks"], 3000, "{summary}");
        assert_eq!(summary["seq_gaps"], 0, "{summary}");
        for file in ["truth.csv", "estimate.csv"] {
            let (a, b) = (std::fs::read(reference.join(file)).unwrap(), std::fs::read(out.join(file)).unwrap());
            assert!(a == b, "{file} of the {tag}-process grouping differs from the four processes' one");
        }
        // Each node still writes its own stats file, wherever it runs, and answered every tick.
        let controller = run_json(&out, "controller.stats.json", &said);
        assert_eq!(controller["commands_sent"], 3000, "{tag}: {controller}");
        let planner = run_json(&out, "planner.stats.json", &said);
        assert_eq!(planner["estimates_received"].as_u64().unwrap() % 3000, 0, "{tag}: {planner}");
    }
}

#[test]
fn a_bad_grouping_is_refused_with_the_file_and_the_reason() {
    let dir = temp_dir("grouping-bad");
    let gap = grouped_launch(
        &dir,
        "clock = \"lockstep\"",
        &[
            ("physics", "quadvtc-physics", "", ""),
            ("ends", "quadvtc-control", "\"estimator\", \"controller\"", ""),
            ("planner", "quadvtc-planner", "", ""),
        ],
    );
    let out = Command::new(bin("quadvtc")).args(["run", "--launch", gap.to_str().unwrap()]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("launch-3.toml") && err.contains("[estimator, controller]") && err.contains("without a gap"),
        "{err}"
    );
    let viewer_in = grouped_launch(
        &dir,
        "clock = \"lockstep\"",
        &[
            ("physics", "quadvtc-physics", "", ""),
            ("control", "quadvtc-control", "\"estimator\", \"planner\", \"controller\", \"viewer\"", ""),
        ],
    );
    let out = Command::new(bin("quadvtc")).args(["run", "--launch", viewer_in.to_str().unwrap()]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("process 'control', field `nodes`: 'viewer' is not a node of the control loop"), "{err}");
}

#[test]
fn a_killed_control_process_restarts_with_its_three_nodes_and_the_gait_resumes() {
    let _slot = quadvtc_tests::realtime_slot();
    let dir = temp_dir("restart-control");
    let launch = grouped_launch(
        &dir,
        "clock = \"realtime\"\nduration_s = 6.0",
        &[
            ("physics", "quadvtc-physics", "", ""),
            ("control", "quadvtc-control", "\"estimator\", \"planner\", \"controller\"", "restart = \"on-failure\""),
        ],
    );
    let out = dir.join("run");
    let child = Command::new(bin("quadvtc"))
        .args(["run", "--launch", launch.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .current_dir(repo_root())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = wait_for_pid("quadvtc-control", out.to_str().unwrap(), Duration::from_secs(10));
    wait_until_running(&out);
    std::thread::sleep(Duration::from_millis(2000));
    // SAFETY: a signal to a process of the test's own run.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0);
    let (succeeded, stderr) = quadvtc_tests::wait_for_stack(child);
    assert!(succeeded, "a restarted process does not fail the run: {stderr}");
    assert!(
        stderr
            .contains(&format!("control (pid {pid}) was killed by signal 9 (SIGKILL); restarting it (1 of at most 3)")),
        "{stderr}"
    );
    let summary = run_json(&out, "summary.json", &stderr);
    let incarnations: Vec<&serde_json::Value> =
        summary["processes"].as_array().unwrap().iter().filter(|p| p["name"] == "control").collect();
    assert_eq!(incarnations.len(), 2, "both incarnations are listed: {summary}");
    assert_eq!(incarnations[0]["nodes"], serde_json::json!(["estimator", "planner", "controller"]), "{summary}");
    assert!(incarnations[0]["exit_code"].is_null() && incarnations[1]["exit_code"] == 0, "{summary}");
    assert_eq!(summary["fell"], false, "{summary}");
    // Physics's drives damp within 3 ticks of the last Command; the new planner starts its gait
    // from a stand, and the robot recovers and walks again.
    let physics = run_json(&out, "physics.stats.json", &stderr);
    assert!(physics["safe_reaction_ticks"].as_u64().unwrap() <= 3, "{physics}");
    let log = std::fs::read_to_string(out.join("control.log")).unwrap();
    assert!(log.contains("joined the run at tick"), "the new planner starts its gait from a stand: {log}");
    assert_recovered(&out, 1.0);
    let rows = quadvtc_shared::data::logs::read_truth(&out.join("truth.csv")).unwrap();
    let end = rows.last().unwrap();
    let from = rows.iter().find(|r| r.time_s >= end.time_s - 1.5).unwrap();
    let speed = (end.position_m[0] - from.position_m[0]) / (end.time_s - from.time_s);
    assert!(speed > 0.03, "walking again at {speed:.3} m/s");
}
