//! The world beyond the robot through the command line: rough ground and random pushes give
//! the same run in four processes, one process and in-process; the robustness campaign gives
//! the same map with any `--jobs` and from merged shards; bad world input is refused by name.

use quadvtc_tests::{quadvtc, repo_file, run_json, stack_slot, temp_dir};
use std::path::Path;

/// A config over the shipped one: its robot, rough ground, random pushes and one scripted push.
fn world_config(dir: &Path) -> std::path::PathBuf {
    let text = format!(
        "[robot]\nurdf = \"{}\"\n\n[terrain]\nkind = \"rough\"\n[terrain.rough]\namplitude_mm = 6.0\ncorrelation_mm = 80.0\nseed = 3\nx_range_m = [-1.0, 2.0]\ny_range_m = [-1.0, 1.0]\n\n[pushes]\npush_interval_s = 0.8\nmax_dv_mps = 0.15\nseed = 11\n\n[[push]]\nat_s = 2.1\ndv_mps = [0.0, 0.2, 0.0]\n",
        repo_file("assets/quadvtc.urdf").display()
    );
    let path = dir.join("world.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn run(args: &[&str], out: &Path) -> (serde_json::Value, String) {
    let mut all = vec!["run", "--duration", "3", "--viewer", "none", "--out", out.to_str().unwrap()];
    all.extend_from_slice(args);
    let said = quadvtc(&all);
    let stderr = String::from_utf8_lossy(&said.stderr).into_owned();
    assert!(said.status.success(), "{args:?}: {stderr}");
    (run_json(out, "summary.json", &stderr), stderr)
}

#[test]
fn rough_ground_and_random_pushes_are_the_same_run_in_four_processes_one_and_in_process() {
    let _slot = stack_slot();
    let dir = temp_dir("world-runs");
    let config = world_config(dir.path());
    let config = config.to_str().unwrap();
    let four = dir.path().join("four");
    let (summary, _) = run(&["--config", config], &four);
    // Random pushes at 1.3, 2.1 and 2.9 s (start-up 0.5 s, then every 0.8 s), the scripted one at
    // 2.1 s: three ticks with a push.
    assert_eq!(summary["world"]["pushes_applied"], 3, "{summary}");
    assert_eq!(summary["world"]["terrain"], "rough", "{summary}");
    let pushes = std::fs::read_to_string(four.join("pushes.csv")).unwrap();
    assert_eq!(pushes.lines().count(), 4, "{pushes}");
    assert!(pushes.lines().nth(2).unwrap().starts_with("2100,"), "{pushes}");
    let one = dir.path().join("one");
    run(&["--config", config, "--launch", repo_file("launch/trot-1proc.toml").to_str().unwrap()], &one);
    let inside = dir.path().join("in-process");
    run(&["--config", config, "--in-process"], &inside);
    let reference = std::fs::read(four.join("truth.csv")).unwrap();
    for other in [&one, &inside] {
        assert!(std::fs::read(other.join("truth.csv")).unwrap() == reference, "{} differs", other.display());
        assert_eq!(std::fs::read(other.join("pushes.csv")).unwrap(), pushes.as_bytes());
    }
}

#[test]
fn a_short_campaign_is_the_same_with_any_jobs_and_from_merged_shards() {
    let dir = temp_dir("robustness");
    let campaign = |out: &str, extra: &[&str]| {
        let out = dir.path().join(out);
        let mut args = vec!["robustness", "--axes", "payload_centre", "--steps", "3", "--duration", "3"];
        args.extend_from_slice(&["--out", out.to_str().unwrap()]);
        args.extend_from_slice(extra);
        let said = quadvtc(&args);
        assert!(said.status.success(), "{extra:?}: {}", String::from_utf8_lossy(&said.stderr));
        out
    };
    let two = campaign("jobs2", &["--jobs", "2"]);
    let json = std::fs::read_to_string(two.join("robustness.json")).unwrap();
    let parsed: serde_json::Value = serde_json::from_str(&json).unwrap();
    let bisections = parsed["bisections"].as_array().unwrap();
    assert_eq!(bisections.len(), 2, "one bisection per law");
    for b in bisections {
        // The top of the range, then three halvings at most.
        let trials = b["trials"].as_array().unwrap().len();
        assert!((1..=4).contains(&trials), "{b}");
    }
    for file in ["robustness.md", "survived.png"] {
        assert!(two.join(file).is_file(), "{file}");
    }
    let md = std::fs::read_to_string(two.join("robustness.md")).unwrap();
    assert!(md.contains("| 0 | payload_centre | kg (× robot mass) |"), "{md}");
    let one = campaign("jobs1", &["--jobs", "1"]);
    assert_eq!(std::fs::read_to_string(one.join("robustness.json")).unwrap(), json, "--jobs 1 against --jobs 2");
    let a = campaign("shard0", &["--shard", "0/2"]);
    let b = campaign("shard1", &["--shard", "1/2"]);
    let merged = dir.path().join("merged");
    let said =
        quadvtc(&["robustness", "merge", a.to_str().unwrap(), b.to_str().unwrap(), "--out", merged.to_str().unwrap()]);
    assert!(said.status.success(), "{}", String::from_utf8_lossy(&said.stderr));
    assert_eq!(std::fs::read_to_string(merged.join("robustness.json")).unwrap(), json, "merged shards");
    // A shard left out is named.
    let said = quadvtc(&["robustness", "merge", a.to_str().unwrap(), "--out", merged.to_str().unwrap()]);
    assert!(!said.status.success() && String::from_utf8_lossy(&said.stderr).contains("shard 1/2 is missing"));

    // At two sensor seeds, over a file that sets a third: each seed's campaign is the one a
    // file with that seed gives, and seeds.md sets the cells side by side.
    let seed_file = |seed: u64| {
        let path = dir.path().join(format!("seed{seed}.toml"));
        std::fs::write(&path, format!("[sensors]\nseed = {seed}\n")).unwrap();
        path
    };
    let seeds = campaign("seeds", &["--seeds", "1,7", "--config", seed_file(3).to_str().unwrap()]);
    let bisections = |dir: &std::path::Path| {
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("robustness.json")).unwrap()).unwrap();
        json["bisections"].clone()
    };
    for seed in [1, 7] {
        let by_file = campaign(&format!("seed{seed}-file"), &["--config", seed_file(seed).to_str().unwrap()]);
        assert_eq!(bisections(&seeds.join(format!("seed-{seed}"))), bisections(&by_file), "seed {seed}");
    }
    let md = std::fs::read_to_string(seeds.join("seeds.md")).unwrap();
    assert!(md.contains("at seeds 1, 7") && md.contains("| payload_centre | vtc | "), "{md}");
    assert!(md.lines().any(|l| l.starts_with("| payload_centre | vtc |") && l.ends_with(" of 2 |")), "{md}");
}

#[test]
fn bad_world_input_is_refused_before_anything_starts() {
    let dir = temp_dir("world-bad");
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[terrain]\nkind = \"slope\"\n[terrain.slope]\nangle_deg = 90.0\n").unwrap();
    let said = quadvtc(&["run", "--config", bad.to_str().unwrap(), "--out", dir.path().join("run").to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&said.stderr);
    assert!(!said.status.success(), "{stderr}");
    assert!(stderr.contains("terrain.slope.angle_deg") && stderr.contains("[-45, 45] deg"), "{stderr}");
    assert!(!dir.path().join("run").join("truth.csv").exists(), "nothing ran");
    let said = quadvtc(&["robustness", "--axes", "push_sideways", "--out", dir.path().join("r").to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&said.stderr).contains("the axes are push_lateral"));
    for (seeds, says) in [
        ("1,x", "invalid digit"),
        ("18446744073709551615", "is not in 0..=9223372036854775807"),
        ("1,2,1", "seed 1 is given twice"),
    ] {
        let said = quadvtc(&["robustness", "--seeds", seeds, "--out", dir.path().join("r").to_str().unwrap()]);
        let stderr = String::from_utf8_lossy(&said.stderr);
        assert!(!said.status.success() && stderr.contains("--seeds") && stderr.contains(says), "{seeds}: {stderr}");
    }
    let truncated = dir.path().join("truncated.json");
    std::fs::write(&truncated, "{\"robot\": ").unwrap();
    let said = quadvtc(&[
        "robustness",
        "--against",
        truncated.to_str().unwrap(),
        "--out",
        dir.path().join("r").to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&said.stderr);
    assert!(!said.status.success() && stderr.contains("truncated.json: not a robustness.json"), "{stderr}");
    let said = quadvtc(&["robustness", "--jobs", "0", "--out", dir.path().join("r").to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&said.stderr);
    assert!(!said.status.success() && stderr.contains("'0' for '--jobs"), "{stderr}");
    assert!(!dir.path().join("r").exists(), "nothing ran");
}

#[test]
fn the_viewer_draws_the_terrain_the_patches_the_payload_and_the_pushes() {
    let _slot = stack_slot();
    let dir = temp_dir("world-viewer");
    let config = dir.path().join("slope.toml");
    std::fs::write(
        &config,
        "[terrain]\nkind = \"slope\"\n[terrain.slope]\nangle_deg = 5.0\n[[terrain.patch]]\nx_m = [0.3, 0.6]\ny_m = [-0.5, 0.5]\nfriction = 0.3\n[[push]]\nat_s = 1.5\ndv_mps = [0.0, 0.3, 0.0]\n[payload]\nmass_kg = 0.3\noffset_mm = [30.0, 0.0, 30.0]\n",
    )
    .unwrap();
    let out = dir.path().join("run");
    let said =
        quadvtc(&["run", "--config", config.to_str().unwrap(), "--duration", "2", "--out", out.to_str().unwrap()]);
    assert!(said.status.success(), "{}", String::from_utf8_lossy(&said.stderr));
    let (rows, _) = quadvtc_tests::rrd::entity_rows(&out.join("run.rrd")).unwrap_or_else(|e| panic!("{e}"));
    for entity in ["/world/terrain", "/world/friction_patches", "/world/payload", "/world/push", "/world_description"] {
        assert!(rows.contains_key(entity), "no {entity} in {:?}", rows.keys().collect::<Vec<_>>());
    }
}

#[test]
fn quadvtc_push_pushes_a_running_stack_once() {
    let _slot = quadvtc_tests::realtime_slot();
    let dir = temp_dir("live-push");
    let stack = quadvtc_tests::spawn_realtime_stack(dir.path(), "5", &[], std::time::Duration::from_secs(2));
    let said = quadvtc(&["push", "--vy-mps", "0.3"]);
    assert!(said.status.success(), "{}", String::from_utf8_lossy(&said.stderr));
    assert!(String::from_utf8_lossy(&said.stdout).contains("Δv (0, 0.3, 0) m/s in the heading frame"));
    let (succeeded, stderr) = quadvtc_tests::wait_for_stack(stack);
    assert!(succeeded, "{stderr}");
    let summary = run_json(dir.path(), "summary.json", &stderr);
    assert_eq!(summary["world"]["pushes_applied"], 1, "{summary}");
    let pushes = std::fs::read_to_string(dir.path().join("pushes.csv")).unwrap();
    let line: Vec<f64> = pushes.lines().nth(1).unwrap().split(',').map(|v| v.parse().unwrap()).collect();
    // Sideways in the heading frame: nearly all of it along {W}'s y (the robot has not turned).
    assert!((line[3].hypot(line[2]) - 0.3).abs() < 1e-6 && line[3] > 0.29, "{pushes}");
    // Nothing to push: named.
    let said = quadvtc(&["push", "--vy-mps", "0.3", "--run", "no-such-run"]);
    assert!(!said.status.success() && String::from_utf8_lossy(&said.stderr).contains("run no-such-run is not running"));
}
