//! A robot pushed over: the planner sees the fall from its estimates, after the run's own
//! (truth's) fall criterion, stops the gait, folds the legs into the crouch and has them damped
//! to the end, in four processes over iceoryx2.

use quadvtc_tests::{quadvtc, repo_file, run_json, stack_slot, temp_dir};

#[test]
fn a_robot_pushed_over_stops_trotting_crouches_and_is_damped_to_the_end() {
    let _slot = stack_slot();
    let dir = temp_dir("fall");
    // The shipped robot's derived trot, shoved sideways at 2 m/s (four times the target).
    let config = dir.path().join("shove.toml");
    std::fs::write(
        &config,
        format!(
            "[robot]\nurdf = \"{}\"\n\n[[push]]\nat_s = 1.5\ndv_mps = [0.0, 2.0, 0.0]\n",
            repo_file("assets/quadvtc.urdf").display()
        ),
    )
    .unwrap();
    let out = dir.path().join("run");
    let said = quadvtc(&[
        "run",
        "--config",
        config.to_str().unwrap(),
        "--duration",
        "4",
        "--viewer",
        "none",
        "--out",
        out.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&said.stderr).into_owned();
    assert!(said.status.success(), "{stderr}");
    let summary = run_json(&out, "summary.json", &stderr);
    assert_eq!(summary["fell"], true, "{summary}");
    let detected = &summary["fall"]["detected"];
    assert_eq!(detected["why"], "tilted", "{summary}");
    let (tick, time) = (detected["tick"].as_u64().unwrap(), detected["time_s"].as_f64().unwrap());
    // Seen after the push and no sooner than truth's fall (30°): the detector asks for 40° held.
    let truth_fell = summary["world"]["ground"]["fell_at_s"].as_f64().unwrap();
    assert!(time > 1.5 && time >= truth_fell, "detected at {time} s, truth fell at {truth_fell} s");
    assert!(detected["roll_deg"].as_f64().unwrap().abs() > 40.0, "{detected}");
    // Damped from the crouch's end (one gait period of the derived trot) to the run's last tick.
    let config_used: toml::Value = toml::from_str(&std::fs::read_to_string(out.join("config.toml")).unwrap()).unwrap();
    let period = config_used["gait"]["period_s"].as_float().unwrap();
    let sim_ticks = summary["sim_ticks"].as_u64().unwrap();
    let damp_from = tick + (period * 1e3).round() as u64;
    assert_eq!(summary["fall"]["damped_ticks"].as_u64().unwrap(), sim_ticks - damp_from, "{summary}");
    assert_eq!(summary["safe_mode"]["controller_ticks"], 0, "{summary}");
    let log = std::fs::read_to_string(out.join("planner.log")).unwrap();
    assert!(log.contains(&format!("tick {tick}: fallen (tilted")), "the planner's log names the fall:\n{log}");
}
