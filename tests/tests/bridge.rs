//! The network bridge on loopback: a second `quadvtc` process reaches a running real-time stack
//! only through zenoh (`quadvtc run --bridge`, `quadvtc remote --connect`), reads its estimate and
//! steers it; the bridge killed, the control loop runs on. Secured (TLS, `quadvtc bridge keys`):
//! only a certified peer with the right reads, only a steer peer steers, and bad commands are
//! refused at the edge and counted.

use quadvtc_tests::{pid_of, quadvtc, run_json, temp_dir};
use std::path::Path;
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
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&echo.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("a JSON object a line"))
        .collect();
    assert_eq!(lines.len(), 200);
    let ticks: Vec<u64> = lines.iter().map(|l| l["header"]["tick"].as_u64().unwrap()).collect();
    assert!(ticks.windows(2).all(|w| w[1] > w[0]), "in order");
    let spaced = ticks.windows(2).filter(|w| w[1] - w[0] == 20).count();
    assert!(spaced >= 190, "ticks 20 apart (50 Hz of 1 kHz): {spaced} of 199");
    assert!(
        lines.iter().all(|l| (l["body_height"].as_f64().unwrap() - 0.2).abs() < 0.03),
        "a standing or trotting body's height"
    );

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
        assert!(
            slips.iter().any(|s| s.abs_diff(*tick) <= 50),
            "safe mode at tick {tick} with no stall of physics beside it (slips at {slips:?}): {s}"
        );
    }
    let processes = s["processes"].as_array().unwrap();
    let bridge_exit =
        processes.iter().find(|p| p["name"] == "bridge").expect("the bridge is one of the run's processes");
    assert_ne!(bridge_exit["exit_code"], 0, "killed: {bridge_exit}");
    assert!(processes.iter().filter(|p| p["name"] != "bridge").all(|p| p["exit_code"] == 0), "{processes:?}");
}

/// The yaw of one estimate through the bridge, degrees.
fn yaw_deg(endpoint: &str, identity: &Path) -> f64 {
    let out = quadvtc(&[
        "remote",
        "--connect",
        endpoint,
        "--identity",
        identity.to_str().unwrap(),
        "echo",
        "estimate",
        "--count",
        "1",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let e: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    e["roll_pitch_yaw"][2].as_f64().unwrap().to_degrees()
}

#[test]
fn over_tls_only_certified_peers_read_only_steer_peers_steer_and_bad_commands_are_refused_and_counted() {
    use quadvtc_bridge::security::{peer_config, Identity};
    use std::os::unix::fs::PermissionsExt;
    use zenoh::Wait;

    let dir = temp_dir("bridge-tls");
    let keys = dir.join("keys");
    let made = quadvtc(&["bridge", "keys", "--out", keys.to_str().unwrap(), "--peer", "laptop", "--peer", "dash:read"]);
    assert!(made.status.success(), "{}", String::from_utf8_lossy(&made.stderr));
    for file in ["ca.key", "bridge/key.pem", "bridge/bridge.toml", "laptop/key.pem", "dash/identity.toml"] {
        let mode = std::fs::metadata(keys.join(file)).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600, "{file}");
    }
    let (laptop, dash) = (keys.join("laptop"), keys.join("dash"));

    let _slot = quadvtc_tests::realtime_slot();
    let endpoint = format!("quic/127.0.0.1:{}", free_port());
    let config = keys.join("bridge").join("bridge.toml");
    let run_dir = dir.join("run");
    let stack = quadvtc_tests::spawn_realtime_stack(
        &run_dir,
        "16",
        &["--bridge", &endpoint, "--bridge-config", config.to_str().unwrap()],
        Duration::ZERO,
    );

    // The steer peer reads 200 estimates at the bridge's 50 Hz.
    let echo = quadvtc(&[
        "remote",
        "--connect",
        &endpoint,
        "--identity",
        laptop.to_str().unwrap(),
        "echo",
        "estimate",
        "--count",
        "200",
    ]);
    assert!(echo.status.success(), "{}", String::from_utf8_lossy(&echo.stderr));
    assert_eq!(String::from_utf8_lossy(&echo.stdout).lines().count(), 200);

    // No identity: named at once. (Plain TCP to the TLS port, no client certificate, another
    // CA's and wrong passwords get no sample: services/bridge/tests/access.rs.)
    let out = quadvtc(&["remote", "--connect", &endpoint, "echo", "estimate", "--count", "1"]);
    assert!(
        !out.status.success() && String::from_utf8_lossy(&out.stderr).contains("QUIC needs the CA"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    // The read peer reads, and its turn never reaches the planner: the robot keeps its heading.
    let before = yaw_deg(&endpoint, &dash);
    let send = quadvtc(&[
        "remote",
        "--connect",
        &endpoint,
        "--identity",
        dash.to_str().unwrap(),
        "send",
        "--yaw-rate-dps",
        "20",
        "--for-s",
        "2",
    ]);
    assert!(send.status.success(), "{}", String::from_utf8_lossy(&send.stderr));
    let after = yaw_deg(&endpoint, &dash);
    assert!((after - before).abs() < 3.0, "the read peer turned the robot from {before:.1}° to {after:.1}°");

    // The steer peer, sending what `quadvtc remote` never would: NaN as text, 2 kB, and a flood
    // of 1000 Hz for 0.5 s (of the turn it then asks for properly).
    let id = Identity::load(&laptop).unwrap();
    let session = zenoh::open(peer_config(&endpoint, &id).unwrap()).wait().unwrap();
    let probe = session.declare_subscriber("quadvtc/*/estimate").wait().unwrap();
    let run = probe
        .recv_timeout(Duration::from_secs(10))
        .unwrap()
        .unwrap()
        .key_expr()
        .as_str()
        .split('/')
        .nth(1)
        .unwrap()
        .to_string();
    let key = quadvtc_bridge::command_key(&run, "laptop");
    let header = r#""header":{"seq":0,"tick":0,"sim_time":0.0,"send_time_ns":0}"#;
    session.put(&key, format!(r#"{{{header},"vx":NaN,"vy":0,"yaw_rate":0,"stand":0}}"#)).wait().unwrap();
    session.put(&key, vec![b' '; 2048]).wait().unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let turn = format!(r#"{{{header},"vx":0.0,"vy":0.0,"yaw_rate":{},"stand":0}}"#, 20f64.to_radians());
    for _ in 0..500 {
        session.put(&key, turn.clone()).wait().unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
    std::thread::sleep(Duration::from_millis(300));
    let _ = session.close().wait();
    let send = quadvtc(&[
        "remote",
        "--connect",
        &endpoint,
        "--identity",
        laptop.to_str().unwrap(),
        "send",
        "--yaw-rate-dps",
        "20",
        "--for-s",
        "2",
    ]);
    assert!(send.status.success(), "{}", String::from_utf8_lossy(&send.stderr));

    let (succeeded, said) = quadvtc_tests::wait_for_stack(stack);
    assert!(succeeded, "{said}");
    let s = run_json(&run_dir, "summary.json", &said);
    let b = &s["bridge"];
    assert_eq!(b["security"], "mutual TLS", "{b}");
    assert_eq!(b["insecure"], false);
    let laptop_counts = &b["commands_by_peer"]["laptop"];
    assert!(laptop_counts["malformed"].as_u64().unwrap() >= 1, "the NaN: {b}");
    assert!(laptop_counts["oversized"].as_u64().unwrap() >= 1, "the 2 kB: {b}");
    let too_fast = laptop_counts["too_fast"].as_u64().unwrap();
    assert!(too_fast >= 250, "a flood of ~500 in ~0.5 s against 100 a second: {too_fast} refused: {b}");
    assert!(b["commands_by_peer"].get("dash").is_none(), "nothing of the read peer got past zenoh: {b}");
    assert!(
        b["acl_denied_puts"].as_u64().unwrap() >= 20,
        "the read peer's ~40 puts, dropped by zenoh and counted: {b}"
    );
    let relayed = laptop_counts["relayed"].as_u64().unwrap();
    assert_eq!(b["commands_relayed"].as_u64().unwrap(), relayed, "{b}");
    // The planner followed exactly what the gate let through.
    assert_eq!(s["command"]["live"].as_u64().unwrap(), relayed, "{s}");
    let turned = s["command"]["heading_change_deg"]["achieved"].as_f64().unwrap();
    assert!(turned > 20.0, "the steer peer turned the robot {turned:.1}°: {s}");
    let log = std::fs::read_to_string(run_dir.join("bridge.log")).unwrap();
    assert_eq!(log.matches("zenoh's access control dropped a put").count(), 1, "logged once per peer: {log}");
    assert!(log.contains("dash"), "the log names the peer: {log}");
    assert_eq!(log.matches("refused (too_fast)").count(), 1, "{log}");
}

#[test]
fn a_bad_endpoint_is_named_before_anything_starts() {
    let out = quadvtc(&["run", "--bridge", "udp/127.0.0.1:7447", "--duration", "1", "--viewer", "none"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("udp/127.0.0.1:7447") && err.contains("tcp/HOST:PORT"), "{err}");
    let out = quadvtc(&[
        "remote",
        "--connect",
        &format!("tcp/127.0.0.1:{}", free_port()),
        "echo",
        "estimate",
        "--count",
        "1",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("nothing from a quadvtc bridge"), "{err}");
    let out = quadvtc(&["remote", "--connect", "tcp/127.0.0.1:1", "echo", "pose"]);
    assert!(String::from_utf8_lossy(&out.stderr)
        .contains("topic 'pose' is not one of estimate, setpoint, telemetry, truth"));
}

/// A process that dies before the stack is ready is named with the last thing it said: a
/// bridge whose port is taken says so, not only "exited with code 1".
#[test]
fn a_bridge_whose_port_is_taken_says_so_in_the_launchers_error() {
    let _slot = quadvtc_tests::stack_slot();
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let endpoint = format!("tcp/127.0.0.1:{}", taken.local_addr().unwrap().port());
    let dir = temp_dir("bridge-port-taken");
    let out = quadvtc(&[
        "run",
        "--bridge",
        &endpoint,
        "--duration",
        "1",
        "--viewer",
        "none",
        "--no-record",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("bridge (pid") && err.contains("before the stack was ready: cannot open a zenoh session"),
        "{err}"
    );
    assert!(err.contains("Address already in use") && err.contains("bridge.log"), "{err}");
}

#[test]
fn a_bridge_other_hosts_can_reach_needs_tls_or_says_insecure() {
    let out = quadvtc(&["run", "--bridge", "tcp/0.0.0.0:7447", "--duration", "1", "--viewer", "none"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success()
            && err.contains("quic/0.0.0.0:7447")
            && err.contains("quadvtc bridge keys")
            && err.contains("--insecure"),
        "{err}"
    );
    let out = quadvtc(&["run", "--bridge", "tls/0.0.0.0:7447", "--duration", "1", "--viewer", "none"]);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("--bridge-config"));
    let out = quadvtc(&["run", "--bridge", "tls/0.0.0.0:7447", "--bridge-config", "no/such.toml", "--duration", "1"]);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("no/such.toml"));

    // --insecure: it runs, warns, and the summary says so.
    let _slot = quadvtc_tests::stack_slot();
    let dir = temp_dir("bridge-insecure");
    let endpoint = format!("tcp/0.0.0.0:{}", free_port());
    let out = quadvtc(&[
        "run",
        "--bridge",
        &endpoint,
        "--insecure",
        "--duration",
        "1",
        "--viewer",
        "none",
        "--no-record",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let said = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{said}");
    assert!(said.contains("--insecure: anyone who reaches"), "{said}");
    let s = run_json(&dir, "summary.json", &said);
    assert_eq!(s["bridge"]["insecure"], true, "{s}");
    assert_eq!(s["bridge"]["security"], "none (--insecure)", "{s}");
}

extern "C" {
    fn kill(pid: i32, sig: i32) -> i32;
}
