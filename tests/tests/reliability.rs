//! Reliability: two stacks side by side, the watchdogs when a process dies, restarts, and a
//! launcher killed outright.

use quadvtc_tests::{
    assert_recovered, bin, launch_file, pid_of, realtime_slot, repo_root, run_json, stack_slot, temp_dir, wait_for_pid,
    wait_until_running, TestDir,
};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[test]
fn two_stacks_at_once_do_not_see_each_other() {
    let _slot = stack_slot();
    let (a, b) = (temp_dir("iso-a"), temp_dir("iso-b"));
    let start = |dir: &Path| {
        Command::new(bin("quadvtc"))
            .args(["run", "--duration", "2", "--viewer", "none", "--out", dir.to_str().unwrap()])
            .current_dir(repo_root())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (ca, cb) = (start(&a), start(&b));
    let (oa, ob) = (ca.wait_with_output().unwrap(), cb.wait_with_output().unwrap());
    assert!(oa.status.success(), "{}", String::from_utf8_lossy(&oa.stderr));
    assert!(ob.status.success(), "{}", String::from_utf8_lossy(&ob.stderr));
    for (dir, out) in [(&a, &oa), (&b, &ob)] {
        let said = String::from_utf8_lossy(&out.stderr);
        let s = run_json(dir, "summary.json", &said);
        assert_eq!(s["sim_ticks"], 2000);
        assert_eq!(s["seq_gaps"], 0, "a sample of the other stack would show as a gap: {s}");
        let physics = run_json(dir, "physics.stats.json", &said);
        assert_eq!(physics["commands_received"].as_u64().unwrap(), 2000 + physics["sensors_resent"].as_u64().unwrap());
    }
    // Same config, same seed: were any sample to cross between the stacks, the runs would differ.
    assert!(std::fs::read(a.join("truth.csv")).unwrap() == std::fs::read(b.join("truth.csv")).unwrap());
}

/// Start a real-time run, kill -9 `victim` after a second; returns the launcher's stderr.
fn kill_mid_run(victim: &str, dir: &Path) -> String {
    let _slot = realtime_slot();
    let child = quadvtc_tests::start_run(dir, &["--clock", "realtime", "--duration", "5"]);
    let pid = quadvtc_tests::sigkill_when_running(victim, dir, Duration::from_millis(1000));
    let (succeeded, stderr) = quadvtc_tests::wait_for_stack(child);
    assert!(!succeeded, "a dead control process fails the run: {stderr}");
    let name = victim.trim_start_matches("quadvtc-");
    assert!(
        stderr.contains(&format!("{name} (pid {pid}) was killed by signal 9")),
        "the launcher says which and how: {stderr}"
    );
    stderr
}

#[test]
fn planner_killed_controller_reaches_safe_mode_within_3_ticks() {
    let dir = temp_dir("kill-planner");
    let said = kill_mid_run("quadvtc-planner", &dir);
    let controller = run_json(&dir, "controller.stats.json", &said);
    assert_controller_damped_within_3_ticks(&controller);
    assert!(controller["watchdog_safe_ticks"].as_u64().unwrap() > 0);
}

#[test]
fn controller_killed_physics_reaches_safe_mode_within_3_ticks() {
    let dir = temp_dir("kill-controller");
    let said = kill_mid_run("quadvtc-controller", &dir);
    let physics = run_json(&dir, "physics.stats.json", &said);
    let reaction = physics["safe_reaction_ticks"].as_u64().unwrap_or_else(|| panic!("no safe mode: {physics}"));
    assert!(reaction <= 3, "{physics}");
    assert!(physics["safe_ticks"].as_u64().unwrap() > 0);
}

#[test]
fn estimator_killed_controller_reaches_safe_mode_within_3_ticks() {
    let dir = temp_dir("kill-estimator");
    let said = kill_mid_run("quadvtc-estimator", &dir);
    let controller = run_json(&dir, "controller.stats.json", &said);
    assert_controller_damped_within_3_ticks(&controller);
}

/// The controller's watchdog answered at most 3 ticks past its newest set-point, the safe one
/// included: counted in the ticks it answered, so that a stall of the machine, during which
/// physics steps past ticks this process never saw, does not count against it. Those skipped
/// ticks are all the tick difference may add.
fn assert_controller_damped_within_3_ticks(controller: &serde_json::Value) {
    let answered =
        controller["safe_reaction_answered_ticks"].as_u64().unwrap_or_else(|| panic!("no safe mode: {controller}"));
    assert!(answered <= 3, "{controller}");
    let (ticks, skipped) =
        (controller["safe_reaction_ticks"].as_u64().unwrap(), controller["skipped_ticks"].as_u64().unwrap());
    assert!(ticks <= 3 + skipped, "{controller}");
}

fn read_stderr(child: &mut std::process::Child) -> String {
    let mut stderr = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut stderr).unwrap();
    stderr
}

/// Truth rows (time, x) of a run.
fn truth_x(dir: &Path) -> Vec<(f64, f64)> {
    let rows = quadvtc_shared::data::logs::read_truth(&dir.join("truth.csv")).unwrap_or_else(|e| panic!("{e}"));
    rows.iter().map(|r| (r.time_s, r.position_m[0])).collect()
}

/// A 6-s real-time run with `restart = "on-failure"` on `victim`, killed with SIGKILL after 2 s:
/// the run succeeds, the launcher says what it did, both incarnations are listed, the robot
/// stands and walks again over the last 1.5 s. Returns the test's directory, the run directory
/// in it and the launcher's stderr.
fn killed_and_restarted(victim: &str) -> (TestDir, PathBuf, String) {
    let _slot = realtime_slot();
    let dir = temp_dir(&format!("restart-{victim}"));
    let launch = launch_file(&dir, "duration_s = 6.0\nviewer = \"none\"", &[(victim, "restart = \"on-failure\"")]);
    let out = dir.join("run");
    let mut child = Command::new(bin("quadvtc"))
        .args(["run", "--launch", launch.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .current_dir(repo_root())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = wait_for_pid(&format!("quadvtc-{victim}"), out.to_str().unwrap(), Duration::from_secs(10));
    wait_until_running(&out);
    std::thread::sleep(Duration::from_millis(2000));
    assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0);
    let killed_at = Instant::now();
    let status = child.wait().unwrap();
    let stderr = read_stderr(&mut child);
    assert!(status.success(), "a restarted process does not fail the run: {stderr}");
    assert!(
        stderr.contains(&format!(
            "{victim} (pid {pid}) was killed by signal 9 (SIGKILL); restarting it (1 of at most 3)"
        )),
        "{stderr}"
    );
    assert!(killed_at.elapsed() > Duration::from_secs(2), "the run went on after the kill");

    let summary = run_json(&out, "summary.json", &stderr);
    let incarnations: Vec<&serde_json::Value> =
        summary["processes"].as_array().unwrap().iter().filter(|p| p["name"] == victim).collect();
    assert_eq!(incarnations.len(), 2, "both incarnations are listed: {summary}");
    assert_eq!(incarnations[0]["pid"], pid);
    assert!(incarnations[0]["exit_code"].is_null() && incarnations[1]["exit_code"] == 0, "{summary}");
    assert_eq!(summary["fell"], false, "{summary}");
    assert_recovered(&out, 1.0);

    // The gait resumed: over the last 1.5 s (well after the restart and the 0.5-s stand) the body
    // walks forward at a good part of the planned speed (S / T = 0.06 m/s).
    let rows = truth_x(&out);
    let end = rows.last().unwrap();
    let from = rows.iter().find(|r| r.0 >= end.0 - 1.5).unwrap();
    let speed = (end.1 - from.1) / (end.0 - from.0);
    assert!(speed > 0.03, "walking again at {speed:.3} m/s");
    (dir, out, stderr)
}

#[test]
fn a_killed_controller_restarts_and_the_gait_resumes_from_a_stand() {
    let (_dir, out, said) = killed_and_restarted("controller");
    let physics = run_json(&out, "physics.stats.json", &said);
    assert!(physics["safe_reaction_ticks"].as_u64().unwrap() <= 3, "physics damps within 3 ticks: {physics}");
    let planner = run_json(&out, "planner.stats.json", &said);
    assert!(planner["gait_restarts"].as_u64().unwrap() >= 1, "the gait began again: {planner}");
}

#[test]
fn a_killed_estimator_restarts_and_the_gait_resumes_from_a_stand() {
    let (_dir, out, said) = killed_and_restarted("estimator");
    let controller = run_json(&out, "controller.stats.json", &said);
    assert_controller_damped_within_3_ticks(&controller);
    let planner = run_json(&out, "planner.stats.json", &said);
    assert!(planner["gait_restarts"].as_u64().unwrap() >= 1, "the gait began again: {planner}");
}

#[test]
fn a_killed_planner_restarts_and_the_gait_resumes_from_a_stand() {
    let (_dir, out, said) = killed_and_restarted("planner");
    let controller = run_json(&out, "controller.stats.json", &said);
    assert_controller_damped_within_3_ticks(&controller);
    let log = std::fs::read_to_string(out.join("planner.log")).unwrap();
    assert!(log.contains("joined the run at tick"), "the new planner starts its gait from a stand: {log}");
}

#[test]
fn restart_is_refused_for_physics() {
    let dir = temp_dir("restart-physics");
    let launch = launch_file(&dir, "", &[("physics", "restart = \"on-failure\"")]);
    let out = Command::new(bin("quadvtc"))
        .args(["run", "--launch", launch.to_str().unwrap()])
        .current_dir(repo_root())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("process 'physics', field `restart`") && stderr.contains("launch.toml"), "{stderr}");
}

#[test]
fn killing_the_launcher_leaves_no_service_running_and_the_next_run_starts_clean() {
    let _slot = realtime_slot();
    let dir = temp_dir("kill-launcher");
    let out = dir.join("run");
    let mut child = Command::new(bin("quadvtc"))
        .args(["run", "--clock", "realtime", "--duration", "30", "--out", out.to_str().unwrap()])
        .current_dir(repo_root())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let marker = out.to_str().unwrap();
    wait_for_pid("quadvtc-physics", marker, Duration::from_secs(10));
    wait_until_running(&out);
    std::thread::sleep(Duration::from_millis(1000));
    assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGKILL) }, 0);
    let killed = Instant::now();
    child.wait().unwrap();
    let stderr = read_stderr(&mut child);
    let run_id = stderr
        .split("run id ")
        .nth(1)
        .and_then(|t| t.split([',', ' ']).next())
        .unwrap_or_else(|| panic!("{stderr}"))
        .to_string();
    while ["physics", "estimator", "planner", "controller", "viewer"]
        .iter()
        .any(|s| pid_of(&format!("quadvtc-{s}"), marker).is_some())
    {
        assert!(killed.elapsed() < Duration::from_secs(1), "a service outlived the launcher by a second");
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(
        Path::new(&format!("/tmp/quadvtc-iox2/{run_id}.owner")).exists(),
        "the dead launcher's claim is still there"
    );

    let next = Command::new(bin("quadvtc"))
        .args(["run", "--duration", "1", "--viewer", "none", "--out", dir.join("next").to_str().unwrap()])
        .current_dir(repo_root())
        .output()
        .unwrap();
    let next_err = String::from_utf8_lossy(&next.stderr);
    assert!(next.status.success(), "{next_err}");
    assert!(next_err.contains(&format!("removed the resources of run {run_id}, whose launcher is gone")), "{next_err}");
    assert!(!Path::new(&format!("/tmp/quadvtc-iox2/{run_id}")).exists());
    assert!(std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .all(|e| !e.file_name().to_string_lossy().starts_with(&format!("qv{run_id}_"))));
}

/// Mode bits of a path (permissions only).
fn mode_of(path: &Path) -> u32 {
    use std::os::unix::fs::PermissionsExt;
    std::fs::metadata(path).unwrap().permissions().mode() & 0o7777
}

#[test]
fn iceoryx2_resources_are_owner_only() {
    let _slot = realtime_slot();
    let dir = temp_dir("owner-only");
    let mut child = Command::new(bin("quadvtc"))
        .args(["run", "--clock", "realtime", "--duration", "3", "--viewer", "none", "--out", dir.to_str().unwrap()])
        .current_dir(repo_root())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = std::io::BufRead::lines(std::io::BufReader::new(child.stderr.take().unwrap()));
    let mut run_id = None;
    for line in lines.by_ref() {
        let line = line.unwrap();
        if let Some(rest) = line.split("run id ").nth(1) {
            run_id = rest.split(',').next().map(str::to_string);
        }
        if line.contains("all services ready") {
            break;
        }
    }
    let run_id = run_id.expect("the launcher names the run id");
    let root = std::path::PathBuf::from(format!("/tmp/quadvtc-iox2/{run_id}"));
    assert_eq!(mode_of(&root), 0o700, "the run's root is owner-only");
    // "All services ready" means every node is up; their topics may still be opening (a loaded
    // CI run saw 7 segments at that moment): wait for them.
    let list_segments = || -> Vec<std::path::PathBuf> {
        std::fs::read_dir("/dev/shm")
            .unwrap()
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.file_name().unwrap().to_string_lossy().starts_with(&format!("qv{run_id}_")))
            .collect()
    };
    let waiting = Instant::now();
    let mut segments = list_segments();
    while segments.len() < 10 && waiting.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(20));
        segments = list_segments();
    }
    assert!(segments.len() >= 10, "the run's shared-memory segments: {segments:?}");
    let mut files = Vec::new();
    let mut stack = vec![root.clone()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            if e.path().is_dir() {
                stack.push(e.path())
            } else {
                files.push(e.path())
            }
        }
    }
    let mut checked = 0;
    for f in files.iter().chain(&segments) {
        // A file may go between the listing and the look (iceoryx2's short-lived creation files).
        let Ok(meta) = std::fs::metadata(f) else { continue };
        let mode = std::os::unix::fs::PermissionsExt::mode(&meta.permissions()) & 0o7777;
        assert_eq!(mode & 0o077, 0, "{} is {mode:o}: readable or writable by others", f.display());
        checked += 1;
    }
    assert!(checked >= 10, "{checked} files checked");
    for line in lines {
        line.unwrap();
    }
    assert!(child.wait().unwrap().success());
}
