//! The viewer process: a headless run's recording read back with rerun's own decoder, and the
//! viewer's independence from the control loop.

use quadvtc_tests::rrd::{entity_rows, verify};
use quadvtc_tests::{bin, launch_file, repo_root, temp_dir};
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))).unwrap()
}

#[test]
fn headless_run_writes_a_recording_with_every_entity() {
    let dir = temp_dir("viewer-save");
    let out = Command::new(bin("quadvtc"))
        .args(["run", "--duration", "2", "--out", dir.to_str().unwrap()])
        .current_dir(repo_root())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let summary = json(&dir.join("summary.json"));
    let processes = summary["processes"].as_array().unwrap();
    assert!(
        processes.iter().any(|p| p["name"] == "viewer" && p["exit_code"] == 0),
        "the viewer is its own process: {processes:?}"
    );
    let stats = json(&dir.join("viewer.stats.json"));
    let truth_drops = stats["dropped"]["Truth"].as_u64().unwrap() as usize;
    let estimate_drops = stats["dropped"]["Estimate"].as_u64().unwrap() as usize;
    let queue_drops = stats["dropped"]["log_queue"].as_u64().unwrap() as usize;
    verify(&dir.join("run.rrd")).unwrap_or_else(|e| panic!("{e}"));
    let (rows, messages) = entity_rows(&dir.join("run.rrd")).unwrap_or_else(|e| panic!("{e}"));
    assert!(messages > 10);
    let get = |e: &str| {
        rows.get(e).copied().unwrap_or_else(|| panic!("no entity {e} in {:?}", rows.keys().collect::<Vec<_>>()))
    };
    // Curves every tick (less what the viewer was too slow to take), 3D every 10th tick.
    let ticks = 2000;
    // Every tick is logged or counted as lost (at the subscription, or at the logging queue).
    let curve_rows = get("/attitude/roll/truth");
    assert!(
        curve_rows + truth_drops <= ticks && curve_rows + truth_drops + queue_drops >= ticks,
        "rows {curve_rows}, drops {truth_drops} + {queue_drops}: {rows:?}"
    );
    assert_eq!(get("/attitude/pitch/truth"), get("/attitude/roll/truth"));
    // The same for the estimate, on its own subscription (the CI machine, running this file's
    // tests side by side, once lost 10 % of them there: drops, counted, are allowed).
    let estimate_rows = get("/attitude/pitch/estimate");
    assert!(
        estimate_rows + estimate_drops <= ticks && estimate_rows + estimate_drops + queue_drops >= ticks,
        "estimate rows {estimate_rows}, drops {estimate_drops} + {queue_drops}"
    );
    assert_eq!(get("/attitude/roll/estimate"), estimate_rows);
    let frames = get("/world/robot/base_link");
    // A lost Truth costs at most one frame (several short gaps can each hit a 10th tick).
    let lost = truth_drops + queue_drops;
    assert!(
        frames <= ticks / 10 && frames + lost >= ticks / 10 && frames > 0,
        "frames {frames}, drops {truth_drops} + {queue_drops}"
    );
    for leg in ["lf", "rf", "lh", "rh"] {
        assert_eq!(get(&format!("/world/robot/{leg}_shank")), frames);
        assert_eq!(get(&format!("/joints/{leg}/knee/q")), frames);
        assert_eq!(get(&format!("/torques/{leg}/hip")), frames);
        assert!(get(&format!("/joints/{leg}/knee/q_d")) > 0);
    }
    assert_eq!(get("/world/feet/actual"), frames);
    assert!(get("/world/feet/target") > 0);
    assert!(get("/world/feet/landing") > 0, "the swing feet's planned landing points");
    assert!(get("/world/body_trail") > 0);
    assert!(get("/timing/physics/compute_us") >= 1);
    assert!(get("/timing/latency_us") > 0);
    assert!(get("/events") >= 2, "standing, then the trot");
    // The robot's visual geometry from the URDF, and the ground, logged once.
    assert_eq!(get("/world/robot/base_link/visual/0"), 1);
    assert_eq!(get("/world/robot/lf_foot/visual/0"), 1);
    assert_eq!(get("/world/ground"), 1);
}

/// Pids of running `quadvtc-viewer` processes whose command line names `marker`.
fn viewer_pids(marker: &str) -> Vec<i32> {
    let mut pids = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<i32>() else { continue };
        if let Ok(cmdline) = std::fs::read(entry.path().join("cmdline")) {
            let text = String::from_utf8_lossy(&cmdline).replace('\0', " ");
            if text.contains("quadvtc-viewer") && text.contains(marker) {
                pids.push(pid);
            }
        }
    }
    pids
}

#[test]
fn killing_the_viewer_leaves_the_control_loop_running() {
    let dir = temp_dir("viewer-kill");
    let mut child = Command::new(bin("quadvtc"))
        .args(["run", "--duration", "4", "--out", dir.to_str().unwrap()])
        .current_dir(repo_root())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    let pid = loop {
        if let Some(&pid) = viewer_pids(dir.to_str().unwrap()).first() {
            break pid;
        }
        assert!(start.elapsed() < Duration::from_secs(10), "no viewer process appeared");
        std::thread::sleep(Duration::from_millis(20));
    };
    std::thread::sleep(Duration::from_millis(500));
    unsafe { libc::kill(pid, libc::SIGKILL) };
    let status = child.wait().unwrap();
    let mut stderr = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut stderr).unwrap();
    assert!(status.success(), "losing the viewer does not fail the run: {stderr}");
    assert!(stderr.contains("viewer") && stderr.contains("not critical"), "{stderr}");
    let summary = json(&dir.join("summary.json"));
    assert_eq!(summary["sim_ticks"], 4000, "the loop ran to the end: {summary}");
    assert_eq!(summary["fell"], false);
    assert_eq!(summary["seq_gaps"], 0);
    let viewer = summary["processes"].as_array().unwrap().iter().find(|p| p["name"] == "viewer").cloned().unwrap();
    assert_eq!(viewer["pid"], pid);
    assert!(viewer["exit_code"].is_null(), "killed by a signal: {viewer}");
}

#[test]
fn ctrl_c_leaves_a_complete_recording() {
    let dir = temp_dir("viewer-sigint");
    let mut child = Command::new(bin("quadvtc"))
        .args(["run", "--duration", "60", "--out", dir.to_str().unwrap()])
        .current_dir(repo_root())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    quadvtc_tests::wait_until_running(dir.path());
    std::thread::sleep(Duration::from_millis(2000));
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let start = Instant::now();
    child.wait().unwrap();
    assert!(start.elapsed() < Duration::from_secs(8));
    verify(&dir.join("run.rrd")).unwrap_or_else(|e| panic!("after Ctrl-C: {e}"));
    let (rows, _) = entity_rows(&dir.join("run.rrd")).unwrap_or_else(|e| panic!("after Ctrl-C: {e}"));
    assert!(rows.get("/attitude/roll/truth").copied().unwrap_or(0) > 100, "{rows:?}");
}

/// The read-back check can fail: a recording cut short (as a viewer killed mid-write leaves it)
/// has no footer, and `rerun rrd verify` refuses it.
#[test]
fn a_truncated_recording_is_refused() {
    let dir = temp_dir("viewer-truncated");
    let out = Command::new(bin("quadvtc"))
        .args(["run", "--duration", "1", "--out", dir.to_str().unwrap()])
        .current_dir(repo_root())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let bytes = std::fs::read(dir.join("run.rrd")).unwrap();
    verify(&dir.join("run.rrd")).unwrap_or_else(|e| panic!("{e}"));
    let cut = dir.join("cut.rrd");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let refused = verify(&cut).expect_err("a truncated recording must not pass");
    assert!(refused.contains("footer"), "{refused}");
}

/// Streaming to a viewer that is not there (nothing listens on the port) neither stalls the run
/// nor keeps the viewer process alive: it gives up on the sink and exits.
#[test]
fn a_missing_remote_viewer_does_not_hang_anything() {
    let dir = temp_dir("viewer-connect");
    let start = Instant::now();
    let out = Command::new(bin("quadvtc"))
        .args([
            "run",
            "--duration",
            "2",
            "--viewer",
            "connect=rerun+http://127.0.0.1:1/proxy",
            "--out",
            dir.to_str().unwrap(),
        ])
        .current_dir(repo_root())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let summary = json(&dir.join("summary.json"));
    assert_eq!(summary["sim_ticks"], 2000);
    let viewer = summary["processes"].as_array().unwrap().iter().find(|p| p["name"] == "viewer").cloned().unwrap();
    assert_eq!(viewer["exit_code"], 0, "the viewer ends by itself: {viewer}");
    // Run plus the viewer's 1.5 s limit on closing its sink, well inside the launcher's grace.
    assert!(start.elapsed() < Duration::from_secs(8), "took {:?}", start.elapsed());
}

/// A long recording is written in segments (rerun's file sink keeps every chunk's metadata in
/// memory until its file closes): a 3-s run with 1-s segments leaves run.rrd, run-2.rrd and
/// run-3.rrd, each a complete recording with the static scene, and together every tick.
#[test]
fn a_long_recording_is_written_in_segments_that_hold_every_tick() {
    let dir = temp_dir("viewer-segments");
    let launch =
        launch_file(&dir, "duration_s = 3.0\nviewer = \"save\"", &[("viewer", "args = [\"--segment-s\", \"1\"]")]);
    let out = dir.join("run");
    let result = Command::new(bin("quadvtc"))
        .args(["run", "--launch", launch.to_str().unwrap(), "--clock", "lockstep", "--out", out.to_str().unwrap()])
        .current_dir(repo_root())
        .output()
        .unwrap();
    assert!(result.status.success(), "{}", String::from_utf8_lossy(&result.stderr));
    let stats = json(&out.join("viewer.stats.json"));
    assert_eq!(stats["recording_files"], 3, "{stats}");
    let lost = stats["dropped"]["Truth"].as_u64().unwrap() + stats["dropped"]["log_queue"].as_u64().unwrap();
    let mut rows_in_all = 0;
    for name in ["run.rrd", "run-2.rrd", "run-3.rrd"] {
        let file = out.join(name);
        verify(&file).unwrap_or_else(|e| panic!("{name}: {e}"));
        let (rows, _) = entity_rows(&file).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(rows.get("/world/ground").copied(), Some(1), "{name} has the static scene");
        assert_eq!(rows.get("/world/robot/base_link/visual/0").copied(), Some(1), "{name}");
        let curve = rows.get("/attitude/roll/truth").copied().unwrap_or(0);
        assert!(curve > 500, "{name}: {curve} rows of about 1000");
        rows_in_all += curve;
    }
    assert!(!out.join("run-4.rrd").exists());
    assert!(rows_in_all as u64 + lost >= 3000 && rows_in_all <= 3000, "{rows_in_all} rows + {lost} lost of 3000 ticks");
}
