//! The multiprocess stack end to end: `quadvtc run` starting the four real service binaries.

use quadvtc_tests::{bin, repo_file, temp_dir};
use std::path::Path;
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn run(args: &[&str]) -> Output {
    Command::new(bin("quadvtc"))
        .arg("run")
        .args(args)
        .current_dir(quadvtc_tests::repo_root())
        .output()
        .expect("quadvtc starts")
}

fn summary(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json written");
    serde_json::from_str(&text).expect("summary.json is JSON")
}

/// The run id the launcher printed, to look for its iceoryx2 files.
fn run_id(stderr: &str) -> String {
    let at = stderr.find("run id ").expect("the launcher names the run id") + "run id ".len();
    stderr[at..].split(|c: char| !c.is_ascii_alphanumeric()).next().unwrap().to_string()
}

fn iceoryx_files_of(run_id: &str) -> Vec<String> {
    let mut left = Vec::new();
    if Path::new(&format!("/tmp/quadvtc-iox2/{run_id}")).exists() {
        left.push(format!("/tmp/quadvtc-iox2/{run_id}"));
    }
    for entry in std::fs::read_dir("/dev/shm").unwrap().flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.starts_with(&format!("qv{run_id}_")) {
            left.push(name);
        }
    }
    left
}

fn process_alive(pid: u64) -> bool {
    Path::new(&format!("/proc/{pid}")).exists()
        && std::fs::read_to_string(format!("/proc/{pid}/stat")).map(|s| !s.contains(") Z ")).unwrap_or(false)
}

/// The keys every summary.json has.
const KEYS: [&str; 32] = [
    "world",
    "controller",
    "engine",
    "physics_health",
    "clock",
    "duration_s",
    "sim_ticks",
    "fell",
    "fall",
    "pitch_p2p_deg",
    "roll_p2p_deg",
    "yaw_drift_deg",
    "pitch_max_abs_deg",
    "roll_max_abs_deg",
    "travel_m",
    "ideal_travel_m",
    "swing_lift",
    "effort_saturation",
    "estimator_attitude_rmse_deg",
    "estimator_velocity_rmse_mps",
    "latency_us",
    "missed_ticks",
    "seq_gaps",
    "wall_s",
    "realtime_factor",
    "processes",
    "safe_mode",
    "config_sources",
    "command",
    "deaths",
    "files",
    "recovered_from_rings",
];

#[test]
fn four_processes_lockstep_deterministic_and_clean() {
    let _slot = quadvtc_tests::stack_slot();
    let (a, b) = (temp_dir("stack-a"), temp_dir("stack-b"));
    let out_a = run(&["--duration", "2", "--out", a.to_str().unwrap()]);
    let err_a = String::from_utf8_lossy(&out_a.stderr).into_owned();
    assert!(out_a.status.success(), "{err_a}");
    // The second hands each tick on through WaitSets instead of doorbells: the same run.
    let out_b = run(&["--duration", "2", "--handoff", "waitset", "--out", b.to_str().unwrap()]);
    assert!(out_b.status.success(), "{}", String::from_utf8_lossy(&out_b.stderr));
    let log = |d: &Path| std::fs::read_to_string(d.join("physics.log")).unwrap();
    assert!(log(&a).contains("lockstep clock (doorbell hand-offs)"), "{}", log(&a));
    assert!(log(&b).contains("lockstep clock (WaitSet hand-offs)"), "{}", log(&b));

    let s = summary(&a);
    let object = s.as_object().unwrap();
    for key in KEYS {
        assert!(object.contains_key(key), "summary.json lacks `{key}`: {s}");
    }
    assert_eq!(object.len(), KEYS.len(), "summary.json has exactly the documented keys: {s}");
    assert_eq!(s["sim_ticks"], 2000);
    // The world stayed physical: its momentum balanced within a few weights × dt.
    assert!(s["physics_health"]["diverged_at_s"].is_null(), "{s}");
    let unexplained = s["physics_health"]["max_unexplained_momentum"].as_f64().unwrap();
    assert!(unexplained > 0.0 && unexplained < 2.0, "{s}");
    assert_eq!(s["seq_gaps"], 0);
    assert_eq!(s["missed_ticks"], 0);
    assert_eq!(s["safe_mode"]["controller_ticks"], 0, "lockstep never goes stale: {s}");
    assert_eq!(s["safe_mode"]["physics_entries"], 0);
    assert_eq!(s["safe_mode"]["gait_restarts"], 0);
    // Four distinct OS processes of four binaries for the control loop (and the viewer's), all
    // exited cleanly.
    let processes = s["processes"].as_array().unwrap();
    let names: Vec<&str> = processes.iter().map(|p| p["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["physics", "estimator", "planner", "controller", "viewer"]);
    let mut pids: Vec<u64> = processes.iter().map(|p| p["pid"].as_u64().unwrap()).collect();
    pids.sort_unstable();
    pids.dedup();
    assert_eq!(pids.len(), 5, "{processes:?}");
    assert!(processes.iter().all(|p| p["exit_code"] == 0), "{processes:?}");
    assert_eq!(s["deaths"], serde_json::json!([]), "{s}");
    assert_eq!(
        s["files"]["truth.csv"],
        serde_json::json!({ "rows": 2000, "dropped_bytes": 0, "last_tick": 1999 }),
        "{s}"
    );
    assert_eq!(s["files"]["record/command.qrec"]["records"], 2000, "{s}");
    // Every sample crossed iceoryx2: the controller answered every tick's Sensors.
    let controller: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("controller.stats.json")).unwrap()).unwrap();
    assert_eq!(controller["commands_sent"], 2000);
    assert!(controller["setpoints_received"].as_u64().unwrap() >= 2000);

    // Determinism: byte-identical ground truth.
    let truth_a = std::fs::read(a.join("truth.csv")).unwrap();
    assert_eq!(truth_a.iter().filter(|&&c| c == b'\n').count(), 2001);
    assert!(truth_a == std::fs::read(b.join("truth.csv")).unwrap(), "two lockstep runs differ (doorbells, WaitSets)");
    // Nothing of either run is left in iceoryx2's directories.
    assert_eq!(iceoryx_files_of(&run_id(&err_a)), Vec::<String>::new());
    assert_eq!(iceoryx_files_of(&run_id(&String::from_utf8_lossy(&out_b.stderr))), Vec::<String>::new());
}

#[test]
fn ctrl_c_stops_every_process_and_cleans_up() {
    let _slot = quadvtc_tests::stack_slot();
    let dir = temp_dir("stack-sigint");
    let mut child = Command::new(bin("quadvtc"))
        .args(["run", "--duration", "60", "--out", dir.to_str().unwrap()])
        .current_dir(quadvtc_tests::repo_root())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Let it run a little, then Ctrl-C the launcher.
    quadvtc_tests::wait_until_running(dir.path());
    std::thread::sleep(Duration::from_millis(1500));
    unsafe { libc_kill(child.id() as i32, 2) };
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        assert!(start.elapsed() < Duration::from_secs(10), "the launcher did not stop within 10 s of SIGINT");
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut stderr = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut stderr).unwrap();
    assert!(!status.success(), "a stopped run is not a success: {stderr}");
    assert!(stderr.contains("stopped by a signal"), "{stderr}");
    let s = summary(&dir);
    for p in s["processes"].as_array().unwrap() {
        assert!(!process_alive(p["pid"].as_u64().unwrap()), "{p} still runs");
    }
    assert!(s["sim_ticks"].as_u64().unwrap() > 0);
    assert_eq!(iceoryx_files_of(&run_id(&stderr)), Vec::<String>::new());
}

extern "C" {
    #[link_name = "kill"]
    fn libc_kill(pid: i32, sig: i32) -> i32;
}

#[test]
fn bad_config_or_missing_urdf_fails_before_any_process_starts() {
    let dir = temp_dir("stack-bad");
    let launch_text = std::fs::read_to_string(repo_file("launch/trot.toml")).unwrap();
    // A config with a bad value.
    let config_text = std::fs::read_to_string(repo_file("assets/quadvtc.toml")).unwrap();
    let bad_config = dir.join("bad.toml");
    std::fs::write(
        &bad_config,
        config_text
            .replace("duty = 0.5", "duty = 2.0")
            .replace("urdf = \"quadvtc.urdf\"", &format!("urdf = \"{}\"", repo_file("assets/quadvtc.urdf").display())),
    )
    .unwrap();
    let launch = dir.join("launch.toml");
    std::fs::write(
        &launch,
        launch_text.replace("config = \"../assets/quadvtc.toml\"", &format!("config = \"{}\"", bad_config.display())),
    )
    .unwrap();
    let out = run(&["--launch", launch.to_str().unwrap(), "--out", dir.join("run").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("bad.toml") && err.contains("gait.duty") && err.contains("2"), "{err}");
    assert!(!err.contains("processes started"), "no process may start: {err}");
    // A config whose URDF is missing.
    let missing = dir.join("missing.toml");
    std::fs::write(&missing, config_text.replace("urdf = \"quadvtc.urdf\"", "urdf = \"/nonexistent/robot.urdf\""))
        .unwrap();
    std::fs::write(
        &launch,
        launch_text.replace("config = \"../assets/quadvtc.toml\"", &format!("config = \"{}\"", missing.display())),
    )
    .unwrap();
    let out = run(&["--launch", launch.to_str().unwrap(), "--out", dir.join("run").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("/nonexistent/robot.urdf") && err.contains("cannot read the URDF"), "{err}");
    assert!(!err.contains("processes started"), "{err}");
    // A launch file with a misspelt process, and one missing a process.
    let shipped_config = launch_text.replace(
        "config = \"../assets/quadvtc.toml\"",
        &format!("config = \"{}\"", repo_file("assets/quadvtc.toml").display()),
    );
    std::fs::write(&launch, shipped_config.replace("name = \"planner\"", "name = \"planer\"")).unwrap();
    let out = run(&["--launch", launch.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("launch.toml")
            && err.contains("'planer' is not one of physics, estimator, planner, controller, viewer"),
        "{err}"
    );
    let without_planner: Vec<&str> =
        shipped_config.split("[[process]]").filter(|table| !table.contains("name = \"planner\"")).collect();
    std::fs::write(&launch, without_planner.join("[[process]]")).unwrap();
    let out = run(&["--launch", launch.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("no process hosts node 'planner'"), "{err}");
}

#[test]
fn realtime_clock_runs_and_reports_latency() {
    let _slot = quadvtc_tests::realtime_slot();
    let dir = temp_dir("stack-rt");
    let out = run(&["--clock", "realtime", "--duration", "1", "--out", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let s = summary(&dir);
    assert_eq!(s["clock"], "realtime");
    assert_eq!(s["sim_ticks"], 1000);
    // Real time: the run takes about its duration in wall time.
    let wall = s["wall_s"].as_f64().unwrap();
    assert!(wall >= 1.0, "wall {wall} s");
    assert!(s["latency_us"]["p50"].as_f64().unwrap() > 0.0);
    assert!(s["missed_ticks"].as_u64().unwrap() < 1000);
    // Where the time went: every answered tick cut into its seven parts by the stamps the
    // chain carries; the slowest tick's parts add up to its whole, which is the run's worst.
    let physics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("physics.stats.json")).unwrap()).unwrap();
    let chain = &physics["chain_us"];
    let stages: Vec<&str> = chain["stages"].as_array().unwrap().iter().map(|st| st[0].as_str().unwrap()).collect();
    assert_eq!(stages, quadvtc_shared::run::chain_profile::STAGES);
    let (profiled, answered) = (chain["ticks"].as_u64().unwrap(), 1000 - s["missed_ticks"].as_u64().unwrap());
    assert!(profiled + chain["unstamped"].as_u64().unwrap() >= answered && profiled >= answered * 9 / 10, "{chain}");
    let slowest = &chain["slowest"][0];
    let parts: f64 = slowest["stages_us"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).sum();
    let total = slowest["total_us"].as_f64().unwrap();
    assert!(
        (parts - total).abs() < 1e-6 && total <= physics["latency_us"]["max"].as_f64().unwrap() + 1e-6,
        "{slowest}"
    );
    assert!(
        physics["wake_late_us"]["p50"].as_f64().unwrap() > 0.0,
        "physics sleeps to each tick and measures how late it woke"
    );
}

/// The paper's claim (Fig. 19–21) on the four-process stack: the 10-s lockstep trot under VTC
/// against the open-loop baseline on the same robot, gait and physics.
#[test]
fn paper_trot_vtc_against_olc() {
    let _slot = quadvtc_tests::stack_slot();
    let dir = temp_dir("stack-compare");
    let out = run(&["--compare", "--out", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let comparison: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("comparison.json")).unwrap()).unwrap();
    let (vtc, olc) = (&comparison["vtc"], &comparison["olc"]);
    let f = |s: &serde_json::Value, k: &str| s[k].as_f64().unwrap_or_else(|| panic!("{k} in {s}"));
    let report = format!("vtc {vtc}\nolc {olc}");
    assert_eq!(vtc, &summary(&dir.join("vtc")), "comparison.json holds the vtc run's summary");
    assert_eq!(vtc["fell"], false, "{report}");
    assert_eq!(olc["fell"], false, "{report}");
    assert!(f(vtc, "pitch_max_abs_deg") <= 3.0, "pitch within 3° (Fig. 19): {report}");
    assert!(f(vtc, "roll_max_abs_deg") <= 1.0, "roll within 1° (Fig. 20): {report}");
    assert!(f(vtc, "yaw_drift_deg").abs() <= 2.0, "{report}");
    assert!(f(vtc, "travel_m") >= 0.8 * f(vtc, "ideal_travel_m"), "{report}");
    assert!(f(vtc, "estimator_attitude_rmse_deg") <= 0.5, "{report}");
    // The body velocity, against the truth's (its position differenced over 20 ms): within
    // 0.02 m/s RMS per axis, a sixth of the walking speed (the odometry alone: 0.04-0.05).
    for axis in ["vx", "vy"] {
        let rmse = vtc["estimator_velocity_rmse_mps"][axis].as_f64().unwrap_or_else(|| panic!("{axis}: {report}"));
        assert!(rmse <= 0.02, "velocity {axis} RMS error {rmse} m/s: {report}");
    }
    assert!(f(vtc, "pitch_p2p_deg") <= 0.7 * f(olc, "pitch_p2p_deg"), "{report}");
    assert!(f(vtc, "roll_p2p_deg") <= 0.7 * f(olc, "roll_p2p_deg"), "{report}");
    assert_eq!(vtc["sim_ticks"], 10000);
    assert_eq!(vtc["seq_gaps"], 0);
    // Both runs in one recording, VTC beside OLC.
    let merged = dir.join("compare.rrd");
    quadvtc_tests::rrd::verify(&merged).unwrap_or_else(|e| panic!("{e}"));
    let (rows, _) = quadvtc_tests::rrd::entity_rows(&merged).unwrap();
    for entity in [
        "/vtc/attitude/roll/truth",
        "/olc/attitude/roll/truth",
        "/vtc/world/robot/base_link",
        "/olc/world/robot/base_link",
    ] {
        assert!(rows.get(entity).copied().unwrap_or(0) > 0, "{entity} missing from compare.rrd");
    }
}

/// The shipped config at another control rate, as a file of its own in `dir`.
fn shipped_config_at(dir: &Path, rate_hz: u32) -> std::path::PathBuf {
    let text = std::fs::read_to_string(repo_file("assets/quadvtc.toml")).unwrap();
    assert!(
        text.contains("rate_hz = 1000.0") && text.contains("urdf = \"quadvtc.urdf\""),
        "the shipped config changed"
    );
    let urdf = repo_file("assets/quadvtc.urdf");
    let text = text
        .replace("rate_hz = 1000.0", &format!("rate_hz = {rate_hz}.0"))
        .replace("urdf = \"quadvtc.urdf\"", &format!("urdf = {:?}", urdf.display().to_string()));
    let path = dir.join(format!("rate-{rate_hz}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

/// Everything timed in ticks or periods scales with the control rate. At 4 kHz the four processes walk
/// the trot upright in lockstep. At 250 Hz, in real time, the schedule, the set-point waits and
/// the watchdogs hold: no safe mode, no gait restart, few misses. The shipped gains do not walk
/// at 250 Hz (a joint damping of 0.3 N·m·s/rad held for 4 ms over the light legs' inertia is
/// past the explicit step's stability; docs/control.md, "Other control rates"), so that run
/// asserts the timing only.
#[test]
fn at_4_khz_the_stack_walks_upright_in_lockstep() {
    let _slot = quadvtc_tests::stack_slot();
    let (s, _) = run_at(4000, "lockstep");
    assert_eq!(s["fell"], false, "{s}");
    let f = |k: &str| s[k].as_f64().unwrap_or_else(|| panic!("{k} in {s}"));
    assert!(f("pitch_max_abs_deg") <= 3.0 && f("roll_max_abs_deg") <= 1.0, "{s}");
}

#[test]
fn at_250_hz_in_real_time_the_schedule_and_watchdogs_hold() {
    let _slot = quadvtc_tests::realtime_slot();
    let (s, physics) = run_at(250, "realtime");
    let missed = physics["missed_ticks"].as_u64().unwrap();
    assert!(missed * 100 <= 6 * 250, "{missed} ticks missed: {physics}");
    assert_eq!(physics["safe_episodes"], 0, "{physics}");
    assert_eq!(s["safe_mode"]["gait_restarts"], 0, "{s}");
}

/// Six seconds of the shipped trot at `rate_hz` on `clock`: the summary and physics's stats, the
/// tick count checked.
fn run_at(rate_hz: u32, clock: &str) -> (serde_json::Value, serde_json::Value) {
    let dir = temp_dir(&format!("stack-rate-{rate_hz}-{clock}"));
    let config = shipped_config_at(dir.path(), rate_hz);
    let run_dir = dir.join("run");
    let args = [
        "--config",
        config.to_str().unwrap(),
        "--clock",
        clock,
        "--duration",
        "6",
        "--viewer",
        "none",
        "--no-record",
        "--out",
        run_dir.to_str().unwrap(),
    ];
    let out = run(&args);
    let said = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{rate_hz} Hz {clock}: {said}");
    let s = summary(&run_dir);
    assert_eq!(s["sim_ticks"], 6 * u64::from(rate_hz), "{s}");
    (s, quadvtc_tests::run_json(&run_dir, "physics.stats.json", &said))
}

#[test]
fn the_same_nodes_in_one_process_write_the_same_truth_byte_for_byte() {
    let _slot = quadvtc_tests::stack_slot();
    let (four, one) = (temp_dir("stack-four"), temp_dir("stack-one"));
    // Either way the run names the paper config's knee damping, past the shipped knee's I/dt
    // (docs/robots.md, "The damping cap"), once.
    let warned = |out: &std::process::Output| {
        let said = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(out.status.success(), "{said}");
        let warning = "control.vtc.kd[2] = 0.3 N·m·s/rad (knee) is above 0.243";
        assert_eq!(said.matches(warning).count(), 1, "{said}");
    };
    warned(&run(&["--duration", "10", "--viewer", "none", "--out", four.to_str().unwrap()]));
    warned(&run(&["--in-process", "--duration", "10", "--viewer", "none", "--out", one.to_str().unwrap()]));
    for log in ["truth.csv", "estimate.csv"] {
        let (a, b) = (std::fs::read(four.join(log)).unwrap(), std::fs::read(one.join(log)).unwrap());
        assert_eq!(a.len(), b.len(), "{log}: {} bytes in four processes, {} in one", a.len(), b.len());
        assert!(a == b, "{log} differs from byte {}", a.iter().zip(&b).position(|(x, y)| x != y).unwrap_or(0));
    }
    let (s4, s1) = (summary(&four), summary(&one));
    assert_eq!(s1["in_process"], true);
    for key in ["pitch_max_abs_deg", "roll_max_abs_deg", "travel_m", "sim_ticks"] {
        assert_eq!(s4[key], s1[key], "{key}");
    }
}

#[test]
fn in_process_refuses_what_needs_processes() {
    let out = run(&["--in-process", "--clock", "realtime", "--duration", "1"]);
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("runs the lockstep clock only (got realtime"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
