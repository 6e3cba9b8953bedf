//! The network bridge on loopback: a second `quadvtc` process reaches a running real-time stack
//! only through zenoh (`quadvtc run --bridge`, `quadvtc remote --connect`), reads its estimate and
//! steers it; the bridge killed, the control loop runs on.

use quadvtc_tests::{pid_of, quadvtc, run_json, temp_dir};
use std::time::{Duration, Instant};

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

#[test]
fn a_second_process_reads_and_steers_the_stack_through_the_bridge_and_the_stack_outlives_it() {
    let _slot = quadvtc_tests::realtime_slot();
    let dir = temp_dir("bridge");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let stack = quadvtc_tests::spawn_realtime_stack(&dir, "14", &["--bridge", &endpoint], Duration::ZERO);
    let start = Instant::now();

    // 200 estimates at the bridge's 50 Hz, one JSON object a line, ticks 20 apart.
    let echo = quadvtc(&["remote", "--connect", &endpoint, "echo", "estimate", "--count", "200"]);
    assert!(echo.status.success(), "{}", String::from_utf8_lossy(&echo.stderr));
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&echo.stdout).lines().map(|l| serde_json::from_str(l).expect("a JSON object a line")).collect();
    assert_eq!(lines.len(), 200);
    let ticks: Vec<u64> = lines.iter().map(|l| l["header"]["tick"].as_u64().unwrap()).collect();
    assert!(ticks.windows(2).all(|w| w[1] > w[0]), "in order");
    let spaced = ticks.windows(2).filter(|w| w[1] - w[0] == 20).count();
    assert!(spaced >= 190, "ticks 20 apart (50 Hz of 1 kHz): {spaced} of 199");
    assert!(lines.iter().all(|l| (l["body_height"].as_f64().unwrap() - 0.2).abs() < 0.03), "a standing or trotting body's height");

    // Steered through the network: turn for 2 s.
    let send = quadvtc(&["remote", "--connect", &endpoint, "send", "--yaw-rate-dps", "20", "--for-s", "2"]);
    assert!(send.status.success(), "{}", String::from_utf8_lossy(&send.stderr));

    // Kill the bridge; the stack runs on to its end.
    let bridge = pid_of("quadvtc-bridge", dir.to_str().unwrap()).expect("the bridge runs as its own process");
    let killed_at = start.elapsed();
    unsafe { kill(bridge, 9) };
    let (succeeded, said) = quadvtc_tests::wait_for_stack(stack);
    assert!(succeeded, "losing the bridge must not fail the run: {said}");
    assert!(killed_at < Duration::from_secs(13), "the bridge was killed before the run's end ({killed_at:?})");

    let s = run_json(&dir, "summary.json", &said);
    assert_eq!(s["sim_ticks"], 14_000, "{s}");
    assert_eq!(s["fell"], false);
    assert!(s["command"]["live"].as_u64().unwrap() >= 15, "about 20 commands crossed: {s}");
    let turned = s["command"]["heading_change_deg"]["achieved"].as_f64().unwrap();
    assert!(turned > 20.0, "the robot turned {turned:.1}°: {s}");
    // Untouched: the drives never took over, the gait never restarted, and every tick the
    // controller answered in safe mode lies within 50 ticks of a tick physics itself woke more
    // than 10 ms late for (this VM stalls a process for 10-60 ms every 10-20 s, bridge or not:
    // docs/benchmarks.md); seen in CI once: one safe tick 4 s after the kill, beside a 15-ms slip.
    assert_eq!(s["safe_mode"]["physics_entries"], 0, "{s}");
    assert_eq!(s["safe_mode"]["gait_restarts"], 0, "{s}");
    let ticks_in = |file: &str, marker: &str| -> Vec<u64> {
        std::fs::read_to_string(dir.join(file))
            .unwrap_or_default()
            .lines()
            .filter(|l| l.contains(marker))
            .filter_map(|l| l.split("tick ").nth(1)?.split(':').next()?.trim().parse().ok())
            .collect()
    };
    let (safe, slips) = (ticks_in("controller.log", "safe damping mode"), ticks_in("physics.log", "behind schedule"));
    for tick in &safe {
        assert!(slips.iter().any(|s| s.abs_diff(*tick) <= 50), "safe mode at tick {tick} with no stall of physics beside it (slips at {slips:?}): {s}");
    }
    let processes = s["processes"].as_array().unwrap();
    let bridge_exit = processes.iter().find(|p| p["name"] == "bridge").expect("the bridge is one of the run's processes");
    assert_ne!(bridge_exit["exit_code"], 0, "killed: {bridge_exit}");
    assert!(processes.iter().filter(|p| p["name"] != "bridge").all(|p| p["exit_code"] == 0), "{processes:?}");
}

#[test]
fn a_bad_endpoint_is_named_before_anything_starts() {
    let out = quadvtc(&["run", "--bridge", "udp/127.0.0.1:7447", "--duration", "1", "--viewer", "none"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("udp/127.0.0.1:7447") && err.contains("tcp/HOST:PORT"), "{err}");
    let out = quadvtc(&["remote", "--connect", &format!("tcp/127.0.0.1:{}", free_port()), "echo", "estimate", "--count", "1"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("nothing from a quadvtc bridge"), "{err}");
    let out = quadvtc(&["remote", "--connect", "tcp/127.0.0.1:1", "echo", "pose"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("topic 'pose' is not one of estimate, setpoint, telemetry, truth"));
}

extern "C" {
    fn kill(pid: i32, sig: i32) -> i32;
}
