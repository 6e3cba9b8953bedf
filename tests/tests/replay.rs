//! Replay and live parameters: a run's recorded control path replayed bit for bit, a changed
//! gain shown as a diff and a rerun recording, a broken recording refused, scripted parameter
//! changes deterministic, `quadvtc param` on a running real-time stack.

use quadvtc_shared::data::logs::read_estimates;
use quadvtc_shared::data::messages::Estimate;
use quadvtc_shared::data::record::{self, stream_path};
use quadvtc_tests::rrd::{entity_rows, verify};
use quadvtc_tests::{quadvtc, repo_file, run_json, temp_dir};
use std::path::Path;
use std::time::Duration;

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))).unwrap()
}

fn ok(out: &std::process::Output) -> String {
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// A lockstep run of the four processes (viewer none) into `dir`, with `extra` options.
fn lockstep_run(dir: &Path, extra: &[&str]) {
    ok(&quadvtc(&[&["run", "--viewer", "none", "--out", dir.to_str().unwrap()][..], extra].concat()));
}

#[test]
fn a_lockstep_run_replays_bit_for_bit_and_a_changed_estimator_gain_shows_as_a_diff() {
    // Never beside the real-time test: its stack would miss deadlines.
    let _slot = quadvtc_tests::stack_slot();
    let dir = temp_dir("replay");
    let run = dir.join("run");
    lockstep_run(&run, &[]);

    // The recording is what was published: its estimates are those the estimator logged
    // separately in estimate.csv (written with 6 decimals of a degree).
    let recorded: Vec<Estimate> = record::read(&run).unwrap();
    let logged = read_estimates(&run.join("estimate.csv")).unwrap();
    assert_eq!(recorded.len(), 10_000);
    assert_eq!(logged.len(), recorded.len());
    for (r, l) in recorded.iter().zip(&logged) {
        assert_eq!(r.header.tick, l.tick);
        assert!(
            (r.roll_pitch_yaw[1].to_degrees() - l.pitch_deg).abs() < 1e-5,
            "tick {}: {} against {}",
            l.tick,
            r.roll_pitch_yaw[1].to_degrees(),
            l.pitch_deg
        );
    }

    // Its own config, from each node: every stream bit for bit.
    for from in ["estimator", "planner", "controller"] {
        let out = dir.join(format!("same-{from}"));
        let said = ok(&quadvtc(&["replay", run.to_str().unwrap(), "--out", out.to_str().unwrap(), "--from", from]));
        assert!(said.contains("identical"), "{said}");
        let r = json(&out.join("replay.json"));
        assert_eq!(r["identical"], true, "{from}: {r}");
        for stream in ["estimate", "setpoint", "command"] {
            let s = &r["streams"][stream];
            assert_eq!(
                (s["recorded"].as_u64(), s["replayed"].as_u64()),
                (Some(10_000), Some(10_000)),
                "{from} {stream}: {s}"
            );
            assert!(s["fields_compared"].as_u64().unwrap() >= 17 && s["fields_differing"] == 0, "{from} {stream}: {s}");
        }
    }

    // A changed estimator gain: the estimate differs from the first tick, and so, downstream, the
    // set-points and torques; the rerun recording holds both curves.
    let kp = dir.join("kp.toml");
    std::fs::write(&kp, "[estimator]\nkp = 2.0\n").unwrap();
    let out = dir.join("kp2");
    let said = ok(&quadvtc(&[
        "replay",
        run.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--config",
        kp.to_str().unwrap(),
    ]));
    assert!(said.starts_with("differs: "), "{said}");
    let r = json(&out.join("replay.json"));
    assert_eq!(r["identical"], false, "{r}");
    let estimate = &r["streams"]["estimate"];
    assert_eq!(estimate["identical"], false);
    let pitch = &estimate["fields"]["roll_pitch_yaw[1]"];
    let (rms, max) = (pitch["rms"].as_f64().unwrap(), pitch["max"].as_f64().unwrap());
    // A filter 4 times as stiff on the accelerometer: the pitch moves by tenths of a degree, not
    // by nothing and not by degrees.
    assert!(rms > 1e-4 && rms <= max && max < 0.05, "pitch rms {rms}, max {max} rad");
    assert!(estimate["fields"].get("header.tick").is_none(), "the ticks match: {estimate}");
    assert_eq!(r["streams"]["command"]["identical"], false);
    verify(&out.join("replay.rrd")).unwrap_or_else(|e| panic!("{e}"));
    let (rows, _) = entity_rows(&out.join("replay.rrd")).unwrap_or_else(|e| panic!("{e}"));
    for side in ["recorded", "replayed"] {
        assert_eq!(rows.get(&format!("/replay/estimate/pitch_deg/{side}")).copied(), Some(10_000), "{rows:?}");
        assert_eq!(rows.get(&format!("/replay/command/lf_knee_nm/{side}")).copied(), Some(10_000), "{rows:?}");
    }
    assert!(std::fs::read_to_string(out.join("config.toml")).unwrap().contains("kp = 2.0"));
}

#[test]
fn a_recording_cut_short_replays_to_its_cut_and_a_corrupt_or_newer_one_is_refused_naming_file_and_offset() {
    // Never beside the real-time test: its stack would miss deadlines.
    let _slot = quadvtc_tests::stack_slot();
    let dir = temp_dir("replay-broken");
    let run = dir.join("run");
    lockstep_run(&run, &["--duration", "1"]);
    let setpoints = stream_path(&run, "setpoint");
    let good = std::fs::read(&setpoints).unwrap();
    // Cut short at its end (a planner killed mid-write, its ring lost too): replayed up to the
    // last whole record, and said where each stream ends.
    std::fs::write(&setpoints, &good[..good.len() - 100]).unwrap();
    let out = dir.join("cut");
    let said = quadvtc(&["replay", run.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&said.stderr);
    let r = json(&out.join("replay.json"));
    let ends = &r["stream_ends"];
    let setpoint_end = ends["setpoint"]["last_tick"].as_u64().unwrap();
    assert!(
        said.status.success()
            && err.contains(&format!("setpoint ends at tick {setpoint_end} (+"))
            && err.contains("bytes of a record cut short"),
        "{err}"
    );
    assert_eq!(ends["sensors"]["last_tick"].as_u64().unwrap(), setpoint_end + 1, "{ends}");
    assert_eq!(r["replayed_up_to_tick"].as_u64(), Some(setpoint_end), "{r}");
    assert_eq!(r["identical"], true, "up to the cut, the replay is the run: {r}");
    let cases: [(&str, Vec<u8>, &str); 2] = [
        (
            "corrupt",
            {
                let mut b = good.clone();
                let at = b.len() - 1000;
                b[at] ^= 0x10;
                b
            },
            "is corrupt (its checksum does not match)",
        ),
        (
            "newer",
            {
                let mut b = good.clone();
                b[8] = 9;
                b
            },
            "format version 9; this quadvtc reads version 1",
        ),
    ];
    for (name, bytes, expected) in cases {
        std::fs::write(&setpoints, bytes).unwrap();
        let out = dir.join(name);
        let said = quadvtc(&["replay", run.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&said.stderr);
        assert!(
            !said.status.success() && err.contains(setpoints.to_str().unwrap()) && err.contains(expected),
            "{name}: {err}"
        );
        assert!(!out.exists(), "{name}: nothing is written");
    }
    // A missing run and the run's own directory as the output are refused too.
    let said = quadvtc(&["replay", dir.join("nowhere").to_str().unwrap(), "--out", dir.join("x").to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&said.stderr).contains("no such run directory"));
    std::fs::write(&setpoints, &good).unwrap();
    let said = quadvtc(&["replay", run.to_str().unwrap(), "--out", run.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&said.stderr).contains("the recorded run's own directory"));
}

/// The shipped launch file with `extra` appended (its config path made absolute).
fn launch_with(dir: &Path, extra: &str) -> std::path::PathBuf {
    let text = std::fs::read_to_string(repo_file("launch/trot.toml")).unwrap().replace(
        "config = \"../assets/quadvtc.toml\"",
        &format!("config = \"{}\"", repo_file("assets/quadvtc.toml").display()),
    );
    let path = dir.join("launch.toml");
    std::fs::write(&path, text + extra).unwrap();
    path
}

const PARAMS: &str = "\n[[param]]\nat_s = 3.0\nkey = \"control.posture.kp\"\nvalue = 7.5\n\n[[param]]\nat_s = 4.0\nkey = \"estimator.kp\"\nvalue = 1.0\n\n[[param]]\nat_s = 5.0\nkey = \"control.vtc.kd\"\nvalue = [0.3, 0.35, 0.35]\n";

#[test]
fn scripted_parameter_changes_are_deterministic_logged_and_replayed() {
    // Never beside the real-time test: its stack would miss deadlines.
    let _slot = quadvtc_tests::stack_slot();
    let dir = temp_dir("param-script");
    let launch = launch_with(&dir, PARAMS);
    let (a, b, plain, single) = (dir.join("a"), dir.join("b"), dir.join("plain"), dir.join("single"));
    lockstep_run(&a, &["--launch", launch.to_str().unwrap()]);
    lockstep_run(&b, &["--launch", launch.to_str().unwrap()]);
    lockstep_run(&plain, &["--duration", "10"]);
    ok(&quadvtc(&["run", "--launch", launch.to_str().unwrap(), "--in-process", "--out", single.to_str().unwrap()]));
    let truth = |d: &Path| std::fs::read(d.join("truth.csv")).unwrap();
    assert!(truth(&a) == truth(&b), "two runs of the script: the same truth.csv");
    assert!(truth(&a) == truth(&single), "and the same nodes in one process");
    assert!(truth(&a) != truth(&plain), "the changes changed the run");

    // Each change at the first tick at or after its time, by the node that owns it.
    let log = quadvtc_shared::run::params::read_log(&a.join("params.log")).unwrap();
    let got: Vec<(u64, &str, &str, &str)> =
        log.iter().map(|c| (c.tick, c.owner.name(), c.key.as_str(), c.new.as_str())).collect();
    assert_eq!(
        got,
        [
            (3000, "planner", "control.posture.kp", "7.5"),
            (4000, "estimator", "estimator.kp", "1.0"),
            (5000, "controller", "control.vtc.kd", "[0.3, 0.35, 0.35]")
        ]
    );
    let end = std::fs::read_to_string(a.join("config.end.toml")).unwrap();
    assert!(end.contains("kp = 7.5") && end.contains("kd = [0.3, 0.35, 0.35]"), "{end}");
    assert!(std::fs::read_to_string(a.join("config.toml")).unwrap().contains("kp = 6.0"), "the start config is kept");

    // The replay applies the logged changes at their ticks: bit for bit again.
    let out = dir.join("replay");
    ok(&quadvtc(&["replay", a.to_str().unwrap(), "--out", out.to_str().unwrap()]));
    let r = json(&out.join("replay.json"));
    assert!(r["identical"] == true && r["param_changes_applied"] == 3, "{r}");

    // Each change is an event in the viewer's recording.
    let viewed = dir.join("viewed");
    ok(&quadvtc(&[
        "run",
        "--launch",
        launch.to_str().unwrap(),
        "--viewer",
        "save",
        "--duration",
        "3.5",
        "--out",
        viewed.to_str().unwrap(),
    ]));
    let printed = std::process::Command::new("rerun")
        .args(["rrd", "print", "-vvv"])
        .arg(viewed.join("run.rrd"))
        .output()
        .expect("the rerun CLI (scripts/install-rerun-cli.sh)");
    let printed = String::from_utf8_lossy(&printed.stdout);
    assert!(
        printed.contains("scripted parameter change (planner): control.posture.kp 6.0 → 7.5"),
        "no event in the recording"
    );

    // A bad entry is refused before anything starts, naming the file and the entry.
    for (entry, expected) in [
        (
            "\n[[param]]\nat_s = 1.0\nkey = \"control.posture.kp\"\nvalue = 500\n",
            "param[0]: control.posture.kp = 500: value 500 is outside the allowed range [0, 100]",
        ),
        (
            "\n[[param]]\nat_s = 1.0\nkey = \"control.rate_hz\"\nvalue = 500\n",
            "param[0]: control.rate_hz: read at start-up only",
        ),
    ] {
        let bad = launch_with(&dir, entry);
        let said = quadvtc(&[
            "run",
            "--launch",
            bad.to_str().unwrap(),
            "--in-process",
            "--out",
            dir.join("bad").to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&said.stderr);
        assert!(!said.status.success() && err.contains(bad.to_str().unwrap()) && err.contains(expected), "{err}");
    }
}

#[test]
fn param_set_changes_a_running_stacks_gain_and_refuses_a_value_out_of_range() {
    let _slot = quadvtc_tests::realtime_slot();
    let dir = temp_dir("param-live");
    let stack = quadvtc_tests::spawn_realtime_stack(&dir, "8", &[], Duration::from_secs(2));
    let listed = ok(&quadvtc(&["param", "list"]));
    assert!(
        listed.contains("control.posture.kp = 6.0    # planner")
            && listed.contains("control.vtc.kp = [20.0, 20.0, 20.0]    # controller")
            && listed.contains("estimator.kp = 0.5    # estimator"),
        "{listed}"
    );
    assert_eq!(ok(&quadvtc(&["param", "get", "control.posture.kp"])).trim(), "6.0");
    // Ticks physics has stepped by now, at least (truth.csv is written through a buffer).
    let stepped = std::fs::read_to_string(dir.join("truth.csv")).unwrap().lines().count().saturating_sub(2) as u64;
    let set = ok(&quadvtc(&["param", "set", "control.posture.kp", "7.5"]));
    assert!(set.contains("control.posture.kp: 6.0 → 7.5"), "{set}");
    assert_eq!(ok(&quadvtc(&["param", "get", "control.posture.kp"])).trim(), "7.5");
    let refused = quadvtc(&["param", "set", "control.posture.kp", "200"]);
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(
        !refused.status.success()
            && err.contains("value 200 is outside the allowed range [0, 100] rad/rad; nothing changed"),
        "{err}"
    );
    let refused = quadvtc(&["param", "set", "control.rate_hz", "500"]);
    assert!(!refused.status.success() && String::from_utf8_lossy(&refused.stderr).contains("read at start-up only"));
    assert_eq!(ok(&quadvtc(&["param", "get", "control.posture.kp"])).trim(), "7.5", "a refused value changes nothing");
    let (succeeded, said) = quadvtc_tests::wait_for_stack(stack);
    assert!(succeeded, "{said}");
    let s = run_json(&dir, "summary.json", &said);
    assert_eq!(s["fell"], false, "{s}");
    // One change, logged by the planner at the tick it took effect; the end config has it.
    let log = quadvtc_shared::run::params::read_log(&dir.join("params.log")).unwrap();
    assert_eq!(log.len(), 1, "{log:?}");
    // Taken at a tick after the request, within the client's 3-s wait.
    assert!(log[0].key == "control.posture.kp" && log[0].old == "6.0" && log[0].new == "7.5", "{log:?}");
    assert!(log[0].tick > stepped && log[0].tick < stepped + 3000, "set after tick {stepped}, taken at {:?}", log[0]);
    assert!(std::fs::read_to_string(dir.join("config.end.toml")).unwrap().contains("kp = 7.5"));
    // With no stack running, a clear error.
    let none = quadvtc(&["param", "get", "control.posture.kp"]);
    assert!(!none.status.success(), "{}", String::from_utf8_lossy(&none.stdout));
}

#[test]
fn a_restarted_planner_keeps_the_gain_set_before_its_predecessor_died() {
    let _slot = quadvtc_tests::realtime_slot();
    let dir = temp_dir("param-restart");
    let launch = quadvtc_tests::launch_file(
        &dir,
        "duration_s = 7.0\nviewer = \"none\"",
        &[("planner", "restart = \"on-failure\"")],
    );
    let out = dir.join("run");
    let stack = std::process::Command::new(quadvtc_tests::bin("quadvtc"))
        .args(["run", "--launch", launch.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .current_dir(quadvtc_tests::repo_root())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let first = quadvtc_tests::wait_for_pid("quadvtc-planner", out.to_str().unwrap(), Duration::from_secs(10));
    quadvtc_tests::wait_until_running(&out);
    std::thread::sleep(Duration::from_millis(1500));
    ok(&quadvtc(&["param", "set", "control.posture.kp", "7.5"]));
    std::thread::sleep(Duration::from_millis(200));
    assert_eq!(unsafe { libc::kill(first, libc::SIGKILL) }, 0);
    // The new planner, once it answers, has the gain its predecessor had taken.
    let start = std::time::Instant::now();
    let got = loop {
        let second = quadvtc_tests::pid_of("quadvtc-planner", out.to_str().unwrap());
        if second.is_some_and(|p| p != first) {
            let answer = quadvtc(&["param", "get", "control.posture.kp"]);
            if answer.status.success() {
                break String::from_utf8_lossy(&answer.stdout).trim().to_string();
            }
        }
        assert!(start.elapsed() < Duration::from_secs(5), "no restarted planner answering");
        std::thread::sleep(Duration::from_millis(100));
    };
    assert_eq!(got, "7.5");
    let (succeeded, said) = quadvtc_tests::wait_for_stack(stack);
    assert!(succeeded, "{said}");
    // One change in the log: the restarted planner took it over without logging it again.
    let log = quadvtc_shared::run::params::read_log(&out.join("params.log")).unwrap();
    assert_eq!(
        log.iter().map(|c| (c.key.as_str(), c.new.as_str())).collect::<Vec<_>>(),
        [("control.posture.kp", "7.5")]
    );
    assert!(std::fs::read_to_string(out.join("config.end.toml")).unwrap().contains("kp = 7.5"));
}
