//! Steering the stack: the scripted turn of `launch/turn.toml` (lockstep, four processes), a live
//! command from `quadvtc send` into a real-time stack and its timeout, and bad scripts.

use quadvtc_shared::data::logs::{read_truth, TruthRecord};
use quadvtc_tests::{quadvtc, repo_file, run_json, temp_dir};
use std::path::Path;
use std::time::Duration;

fn truth(dir: &Path) -> Vec<TruthRecord> {
    read_truth(&dir.join("truth.csv")).unwrap_or_else(|e| panic!("{e}"))
}

/// The largest horizontal distance from the body's position at `from_s` over the rest of the run, m.
fn stray_after(rows: &[TruthRecord], from_s: f64) -> f64 {
    let at = rows.iter().find(|r| r.time_s >= from_s).expect("the run reaches from_s");
    rows.iter()
        .filter(|r| r.time_s >= from_s)
        .map(|r| (r.position_m[0] - at.position_m[0]).hypot(r.position_m[1] - at.position_m[1]))
        .fold(0.0, f64::max)
}

/// `launch/turn.toml` with its config's path made absolute, to be written anywhere.
fn turn_launch_text() -> String {
    std::fs::read_to_string(repo_file("launch/turn.toml")).unwrap().replace(
        "config = \"../assets/quadvtc.toml\"",
        &format!("config = \"{}\"", repo_file("assets/quadvtc.toml").display()),
    )
}

fn position_at(rows: &[TruthRecord], t: f64) -> [f64; 3] {
    rows.iter().find(|r| r.time_s >= t).expect("the run reaches t").position_m
}

/// `launch/turn.toml`: walk 2 s, turn 90° left at 15°/s, walk on, stand at 10.5 s. The turn is
/// what the script asks (the planner's integral of the ramped yaw rate: 90°), and what the body
/// does (ground truth) is within 10 % of it; once standing it stays put.
#[test]
fn the_scripted_turn_turns_the_robot_90_degrees_and_stops_it() {
    let _slot = quadvtc_tests::stack_slot();
    let dir = temp_dir("turn");
    let out = quadvtc(&["run", "--launch", "launch/turn.toml", "--out", dir.to_str().unwrap()]);
    let said = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{said}");
    let s = run_json(&dir, "summary.json", &said);
    assert_eq!(s["fell"], false, "{s}");
    let heading = &s["command"]["heading_change_deg"];
    let commanded = heading["commanded"].as_f64().unwrap();
    let achieved = heading["achieved"].as_f64().unwrap();
    assert!((commanded - 90.0).abs() < 0.5, "the script asks 90°: {heading}");
    assert!((achieved - 90.0).abs() <= 9.0, "the body turned {achieved:.1}° of 90°: {s}");
    assert_eq!(s["command"]["scripted"], 4);
    assert_eq!(s["command"]["clamped"], 0);
    let planner = run_json(&dir, "planner.stats.json", &said);
    assert_eq!(planner["commands"]["timeouts"], 0, "{planner}");
    let rows = truth(&dir);
    // The heading before the turn, and after it: the posture loop held the commanded one.
    let yaw_at = |t: f64| rows.iter().find(|r| r.time_s >= t).unwrap().yaw_deg;
    assert!(
        yaw_at(2.5).abs() < 2.0 && (yaw_at(10.5) - 90.0).abs() <= 9.0,
        "yaw {} at 2.5 s, {} at 10.5 s",
        yaw_at(2.5),
        yaw_at(10.5)
    );
    // The stand: the velocity reaches zero at 11.5 s (1 s ramp), the gait stops at the next
    // moment no foot is up (at most half a period later), the body coasts to rest, then holds
    // within 10 mm over the rest of the run (3 s). Seen: 15 mm of coasting, then under 1 mm.
    let (stopped, rest) = (position_at(&rows, 11.5), position_at(&rows, 12.0));
    let coast = (rest[0] - stopped[0]).hypot(rest[1] - stopped[1]);
    assert!(coast <= 0.025, "the body coasted {:.1} mm after the stand began", coast * 1e3);
    let stray = stray_after(&rows, 12.0);
    assert!(stray <= 0.010, "standing, the body strayed {:.1} mm", stray * 1e3);
    let last = rows.last().unwrap();
    assert!(last.roll_deg.abs() < 1.0 && last.pitch_deg.abs() < 1.0, "{last:?}");
    // The viewer drew the commanded, estimated and true speed and turn, the heading held, and an
    // event per command: standing, the gait's start, four commands, standing again.
    let (entities, _) = quadvtc_tests::rrd::entity_rows(&dir.join("run.rrd")).unwrap_or_else(|e| panic!("{e}"));
    let rows_of = |e: &str| entities.get(e).copied().unwrap_or(0);
    for axis in ["vx", "vy", "yaw_rate"] {
        for source in ["command", "estimate", "truth"] {
            assert!(rows_of(&format!("/velocity/{axis}/{source}")) > 10_000, "/velocity/{axis}/{source}: {entities:?}");
        }
    }
    assert!(rows_of("/attitude/yaw/command") > 10_000);
    assert!(rows_of("/events") >= 7, "{entities:?}");
}

/// A live command from another process (`quadvtc send`, a node of its own joining the run's
/// iceoryx2) turns a real-time stack; when it stops sending, the planner's timeout (0.5 s)
/// stands the robot, which comes to rest and then stays put.
#[test]
fn a_live_command_turns_a_realtime_stack_and_its_timeout_stands_the_robot() {
    let _slot = quadvtc_tests::realtime_slot();
    let dir = temp_dir("live-command");
    // Once the stack runs (and 2 s have passed), turn in place for 2 s.
    let stack = quadvtc_tests::spawn_realtime_stack(&dir, "11", &[], Duration::from_secs(2));
    let sent = quadvtc(&["send", "--yaw-rate-dps", "20", "--for-s", "2"]);
    assert!(sent.status.success(), "{}", String::from_utf8_lossy(&sent.stderr));
    let (succeeded, said) = quadvtc_tests::wait_for_stack(stack);
    assert!(succeeded, "{said}");
    let s = run_json(&dir, "summary.json", &said);
    assert_eq!(s["fell"], false, "{s}");
    assert!(s["command"]["live"].as_u64().unwrap() >= 15, "about 20 commands sent at 10 Hz: {s}");
    assert_eq!(s["command"]["timeouts"], 1, "{s}");
    let turned = s["command"]["heading_change_deg"]["achieved"].as_f64().unwrap();
    let asked = s["command"]["heading_change_deg"]["commanded"].as_f64().unwrap();
    assert!(asked > 30.0 && (turned - asked).abs() <= 0.25 * asked, "asked {asked:.1}°, turned {turned:.1}°");
    // The log says when the timeout came. At most 1.5 s later (a 1-s ramp down, then the next
    // moment no foot is up) the gait stops; the body then comes to rest, and stays within 10 mm
    // from 3.5 s after the timeout. When the stand begins is the wall clock's tick: over 51
    // stand moments 2 ms apart (lockstep, the same ticks) the body was at rest within 1.9 s of
    // the command, and turned at most 3° while standing (docs/control.md, "How soon a stand is at
    // rest"; before a stand damped at the knees' limit, it rocked, and this test once saw 14°).
    let log = std::fs::read_to_string(dir.join("planner.log")).unwrap();
    let timed_out: f64 = log
        .lines()
        .find(|l| l.contains("no live command within the timeout"))
        .and_then(|l| l.split("t = ").nth(1)?.split(' ').next()?.parse().ok())
        .unwrap_or_else(|| panic!("no timeout in the planner's log:\n{log}"));
    let rows = truth(&dir);
    let end = rows.last().unwrap().time_s;
    assert!(timed_out + 4.5 < end, "timeout at {timed_out} s of {end} s");
    let stray = stray_after(&rows, timed_out + 3.5);
    assert!(stray <= 0.010, "standing after the timeout, the body strayed {:.1} mm", stray * 1e3);
}

/// The paper's config damps its knees past their stability limit (0.3 against 0.243 N·m·s/rad),
/// and a stand that began in the wrong part of a hop used to rock on its diagonals, turning and
/// shuffling the body. A stand on command now damps at most at that limit
/// (`control.stand_kd_max`). Four stand moments of the 51 in docs/control.md ("How soon a stand is
/// at rest"), lockstep in one process: before, the body turned 6.7–10.2° while standing and strayed
/// 5.3–35.7 mm from 2 s after the command; now at most 0.5° and 0.3 mm (over all 51: 3.0°, 0.3 mm).
#[test]
fn a_stand_after_a_turn_holds_its_heading_and_its_place_whenever_it_begins() {
    let dir = temp_dir("stand-moments");
    let turn = turn_launch_text();
    let head = &turn[..turn.find("[[command]]").unwrap()];
    for stand_at in [4.506, 4.518, 4.532, 4.588] {
        let launch = dir.join(format!("stand-{stand_at}.toml"));
        let commands =
            format!("[[command]]\nat_s = 2.122\nyaw_rate_dps = 20.0\n\n[[command]]\nat_s = {stand_at}\nstand = true\n");
        std::fs::write(&launch, format!("{}{commands}", head.replace("duration_s = 15.0", "duration_s = 9.0")))
            .unwrap();
        let run = dir.join(format!("run-{stand_at}"));
        let out = quadvtc(&[
            "run",
            "--launch",
            launch.to_str().unwrap(),
            "--in-process",
            "--viewer",
            "none",
            "--out",
            run.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let rows = truth(&run);
        // The velocity is down to zero 1 s after the command (the ramp); the gait stops at the
        // next moment no foot is up.
        let yaw_at = |t: f64| rows.iter().find(|r| r.time_s >= t).unwrap().yaw_deg;
        let turned = rows.last().unwrap().yaw_deg - yaw_at(stand_at + 1.0);
        assert!(turned.abs() <= 2.0, "stand at {stand_at} s: the body turned {turned:.1}° while standing");
        let stray = stray_after(&rows, stand_at + 2.0);
        assert!(stray <= 0.001, "stand at {stand_at} s: the body strayed {:.1} mm", stray * 1e3);
    }
}

#[test]
fn a_bad_script_is_refused_naming_the_file_and_the_command() {
    let dir = temp_dir("bad-script");
    let text = turn_launch_text();
    for (from, to, expected) in [
        ("at_s = 8.5", "at_s = 1.5", "command[2]: at_s = 1.5 comes before the previous command's 2.5 s"),
        (
            "yaw_rate_dps = 15.0",
            "yaw_rate_dps = 1e9",
            "command[1]: yaw_rate_dps = 1000000000 is outside the allowed range [-720, 720]",
        ),
        ("\nstand = true\n", "\nstand = true\nvx_mps = 0.1\n", "command[3]: stand = true with a velocity"),
        ("\nstand = true\n", "\nstnad = true\n", "unknown field `stnad`"),
    ] {
        assert!(text.contains(from), "{from}");
        let launch = dir.join("bad.toml");
        std::fs::write(&launch, text.replacen(from, to, 1)).unwrap();
        let out = quadvtc(&[
            "run",
            "--launch",
            launch.to_str().unwrap(),
            "--in-process",
            "--out",
            dir.join("run").to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains(launch.to_str().unwrap()) && err.contains(expected), "{err}");
    }
}
