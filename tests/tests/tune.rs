//! `quadvtc tune`: the search over the derivation's settings (docs/robots.md, "quadvtc tune").
//! Deterministic with any `--jobs`; `init --tune` writes the same file; the file it writes runs,
//! and runs the trot the search measured and the robustness verdicts it counted.

use quadvtc_tests::{quadvtc, temp_dir};

fn ok(args: &[&str]) -> String {
    let out = quadvtc(args);
    assert!(out.status.success(), "quadvtc {}: {}", args.join(" "), String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).to_string()
}

#[test]
fn tune_is_deterministic_and_its_config_runs_the_trot_it_measured() {
    let dir = temp_dir("tune");
    let path = |name: &str| dir.join(name).to_str().unwrap().to_string();
    // One seed: what `run --config` runs is that seed's trot (more seeds score their worst).
    let search = ["--duration", "3", "--passes", "1", "--seeds", "1", "--axes", "push_lateral,payload_centre,step_up"];
    for (jobs, out) in [("1", "one"), ("2", "two")] {
        ok(&[&["tune", "--jobs", jobs, "--out", &path(out)][..], &search].concat());
    }
    let read = |p: &str| std::fs::read_to_string(dir.join(p)).unwrap();
    assert_eq!(read("one/tune.json"), read("two/tune.json"), "tune.json depends on --jobs");
    assert_eq!(read("one/tune.toml"), read("two/tune.toml"), "tune.toml depends on --jobs");
    ok(&[
        &["init", "--urdf", "assets/quadvtc.urdf", "--tune", "--jobs", "2", "--out", &path("init.toml")][..],
        &search,
    ]
    .concat());
    assert_eq!(read("init.toml"), read("one/tune.toml"), "init --tune wrote another file than tune");

    let tuned: serde_json::Value = serde_json::from_str(&read("one/tune.json")).unwrap();
    let tried = tuned["tried"].as_array().unwrap();
    // The start, then every other value of every setting once (pass 1).
    assert_eq!(tried.len(), 1 + 3 + 2 + 2 + 2 + 2 + 2);
    assert!(tuned["best_margin"].as_f64().unwrap() >= tuned["start_margin"].as_f64().unwrap());
    assert_eq!(read("one/tune.md").lines().filter(|l| l.starts_with("| 0 ") || l.starts_with("| 1 ")).count(), 14);
    let best = tried.iter().find(|t| t["rules"] == tuned["best"]).expect("the best is among the tried");

    // What the file runs is what the search measured.
    let config = path("one/tune.toml");
    ok(&["run", "--in-process", "--viewer", "none", "--duration", "3", "--config", &config, "--out", &path("run")]);
    let summary: serde_json::Value = serde_json::from_str(&read("run/summary.json")).unwrap();
    let f = |k: &str| summary[k].as_f64().unwrap();
    let figures = &best["figures"];
    for (ours, theirs) in [
        (f("travel_m") / f("ideal_travel_m"), "travel_share"),
        (f("pitch_max_abs_deg"), "pitch_max_abs_deg"),
        (f("roll_max_abs_deg"), "roll_max_abs_deg"),
        (f("estimator_attitude_rmse_deg"), "estimator_rmse_deg"),
    ] {
        let measured = figures[theirs].as_f64().unwrap();
        assert!((ours - measured).abs() <= 1e-6 * measured.abs().max(1.0), "{theirs}: run {ours}, tune {measured}");
    }

    // Every candidate that walked ran the three targets; `quadvtc robustness --targets` on the
    // file gives the best's verdicts.
    assert_eq!(tuned["targets_run"], 3);
    for t in tried.iter().filter(|t| t["margin"].as_f64().unwrap() > -1.0) {
        assert_eq!(t["figures"]["targets"].as_array().unwrap().len(), 3, "{t}");
    }
    let axes = "push_lateral,payload_centre,step_up";
    ok(&[
        "robustness",
        "--targets",
        "--controller",
        "vtc",
        "--axes",
        axes,
        "--duration",
        "3",
        "--config",
        &config,
        "--out",
        &path("targets"),
    ]);
    let targets: serde_json::Value = serde_json::from_str(&read("targets/targets.json")).unwrap();
    let verdicts = |v: &serde_json::Value, key: &str| -> Vec<(String, String)> {
        v[key].as_array().unwrap().iter().map(|t| (t["axis"].to_string(), t["verdict"].to_string())).collect()
    };
    assert_eq!(verdicts(&targets, "trials"), verdicts(&best["figures"], "targets"));
    let met = best["figures"]["targets"].as_array().unwrap().iter().filter(|t| t["verdict"] == "survived").count();
    assert_eq!(tuned["best_targets_met"], met);
    assert!(read("one/tune.toml").contains(&format!("{met} of 3 met")), "{}", read("one/tune.toml"));
}

/// More seeds run more flat trots, and a candidate is its worst: the start's margin over seeds
/// 1 and 2 is at most its margin on seed 1.
#[test]
fn tune_scores_a_candidate_by_its_worst_seed() {
    let dir = temp_dir("tune-seeds");
    let path = |name: &str| dir.join(name).to_str().unwrap().to_string();
    let search = ["--duration", "3", "--passes", "1", "--flat"];
    ok(&[&["tune", "--seeds", "1", "--out", &path("one")][..], &search].concat());
    ok(&[&["tune", "--seeds", "2", "--out", &path("two")][..], &search].concat());
    let start = |d: &str| -> serde_json::Value {
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join(d).join("tune.json")).unwrap()).unwrap();
        v["tried"][0].clone()
    };
    let (one, two) = (start("one"), start("two"));
    assert!(two["margin"].as_f64().unwrap() <= one["margin"].as_f64().unwrap(), "{one}\n{two}");
    let f = |v: &serde_json::Value, k: &str| v["figures"][k].as_f64().unwrap();
    assert!(f(&two, "pitch_max_abs_deg") >= f(&one, "pitch_max_abs_deg"));
    assert!(f(&two, "travel_share") <= f(&one, "travel_share"));
    // The second seed is another trot: its figures are not the first's.
    assert_ne!(one["figures"], two["figures"]);
    assert_eq!(two["figures"]["targets"].as_array().unwrap().len(), 0, "--flat runs no target");
}

#[test]
fn tune_refuses_what_it_cannot_run_by_name() {
    let dir = temp_dir("tune-refused");
    let out = quadvtc(&["tune", "--duration", "0", "--out", dir.join("zero").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("--duration 0"), "{err}");
    let out = quadvtc(&["tune", "--urdf", "no/such.urdf", "--out", dir.join("none").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("no/such.urdf"), "{err}");
    let out = quadvtc(&["tune", "--axes", "push_sideways", "--out", dir.join("axis").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("push_sideways") && err.contains("push_lateral"), "{err}");
    let out = quadvtc(&["tune", "--seeds", "0", "--out", dir.join("seeds").to_str().unwrap()]);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("--seeds"));
    for d in ["zero", "none", "axis", "seeds"] {
        assert!(!dir.join(d).exists(), "{d}: nothing written");
    }
}
