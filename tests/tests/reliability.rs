//! Reliability (first part): two stacks side by side, and the watchdogs when a process dies.

use quadvtc_tests::{bin, repo_root, temp_dir};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))).unwrap()
}

#[test]
fn two_stacks_at_once_do_not_see_each_other() {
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
    for dir in [&a, &b] {
        let s = json(&dir.join("summary.json"));
        assert_eq!(s["sim_ticks"], 2000);
        assert_eq!(s["seq_gaps"], 0, "a sample of the other stack would show as a gap: {s}");
        let physics = json(&dir.join("physics.stats.json"));
        assert_eq!(physics["commands_received"].as_u64().unwrap(), 2000 + physics["sensors_resent"].as_u64().unwrap());
    }
    // Same config, same seed: were any sample to cross between the stacks, the runs would differ.
    assert!(std::fs::read(a.join("truth.csv")).unwrap() == std::fs::read(b.join("truth.csv")).unwrap());
}

fn pid_of(binary: &str, marker: &str) -> Option<i32> {
    std::fs::read_dir("/proc").ok()?.flatten().find_map(|entry| {
        let pid = entry.file_name().to_string_lossy().parse::<i32>().ok()?;
        let cmdline = String::from_utf8_lossy(&std::fs::read(entry.path().join("cmdline")).ok()?).replace('\0', " ");
        (cmdline.contains(binary) && cmdline.contains(marker)).then_some(pid)
    })
}

/// Start a real-time run, kill -9 `victim` after a second; returns the launcher's stderr.
fn kill_mid_run(victim: &str, dir: &Path) -> String {
    let mut child = Command::new(bin("quadvtc"))
        .args(["run", "--clock", "realtime", "--duration", "5", "--viewer", "none", "--out", dir.to_str().unwrap()])
        .current_dir(repo_root())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    let pid = loop {
        if let Some(pid) = pid_of(victim, dir.to_str().unwrap()) {
            break pid;
        }
        assert!(start.elapsed() < Duration::from_secs(10), "no {victim} process");
        std::thread::sleep(Duration::from_millis(10));
    };
    std::thread::sleep(Duration::from_millis(1000));
    let ret = unsafe { libc::kill(pid, libc::SIGKILL) };
    assert_eq!(ret, 0);
    let status = child.wait().unwrap();
    let mut stderr = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut stderr).unwrap();
    assert!(!status.success(), "a dead control process fails the run: {stderr}");
    let name = victim.trim_start_matches("quadvtc-");
    assert!(stderr.contains(&format!("{name} (pid {pid}) was killed by signal 9")), "the launcher says which and how: {stderr}");
    stderr
}

#[test]
fn planner_killed_controller_reaches_safe_mode_within_3_ticks() {
    let dir = temp_dir("kill-planner");
    kill_mid_run("quadvtc-planner", &dir);
    let controller = json(&dir.join("controller.stats.json"));
    let reaction = controller["safe_reaction_ticks"].as_u64().unwrap_or_else(|| panic!("no safe mode: {controller}"));
    assert!(reaction <= 3, "{controller}");
    assert!(controller["watchdog_ticks"].as_u64().unwrap() > 0);
}

#[test]
fn controller_killed_physics_reaches_safe_mode_within_3_ticks() {
    let dir = temp_dir("kill-controller");
    kill_mid_run("quadvtc-controller", &dir);
    let physics = json(&dir.join("physics.stats.json"));
    let reaction = physics["safe_reaction_ticks"].as_u64().unwrap_or_else(|| panic!("no safe mode: {physics}"));
    assert!(reaction <= 3, "{physics}");
    assert!(physics["safe_ticks"].as_u64().unwrap() > 0);
}
