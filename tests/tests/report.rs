//! `quadvtc report` and `quadvtc bench` as a user runs them.

use quadvtc_tests::{quadvtc, temp_dir};
use std::path::Path;

fn csv(path: &Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect()
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn report_writes_every_figure_and_its_data_agrees_with_the_runs() {
    let dir = temp_dir("report");
    let out = quadvtc(&["report", "--out", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for fig in [
        "fig11_workspace",
        "fig12_foot_trajectory",
        "fig13_displacement",
        "fig14_velocity",
        "fig15_acceleration",
        "fig18_trot",
        "fig19_pitch",
        "fig20_roll",
        "fig21_yaw",
    ] {
        let png = std::fs::read(dir.join(format!("{fig}.png"))).unwrap_or_else(|e| panic!("{fig}.png: {e}"));
        assert_eq!(&png[1..4], b"PNG", "{fig}");
        assert!(!csv(&dir.join(format!("{fig}.csv"))).is_empty(), "{fig}.csv");
    }
    let vtc = json(&dir.join("summary_vtc.json"));
    let olc = json(&dir.join("summary_olc.json"));
    let f = |s: &serde_json::Value, k: &str| s[k].as_f64().unwrap();
    // The plotted attitude is the summary's: the same extremes over the walking phase.
    let startup = 0.5;
    for (fig, column, summary, key) in [
        ("fig19_pitch", 1, &vtc, "pitch_max_abs_deg"),
        ("fig19_pitch", 3, &olc, "pitch_max_abs_deg"),
        ("fig20_roll", 1, &vtc, "roll_max_abs_deg"),
        ("fig20_roll", 3, &olc, "roll_max_abs_deg"),
    ] {
        let rows = csv(&dir.join(format!("{fig}.csv")));
        let max_abs = rows.iter().filter(|r| r[0] >= startup).map(|r| r[column].abs()).fold(0.0, f64::max);
        assert!(
            (max_abs - f(summary, key)).abs() < 1e-5,
            "{fig} column {column}: {max_abs} vs {key} {}",
            f(summary, key)
        );
    }
    let yaw = csv(&dir.join("fig21_yaw.csv"));
    let walking: Vec<&Vec<f64>> = yaw.iter().filter(|r| r[0] >= startup).collect();
    let drift = walking.last().unwrap()[1] - walking.first().unwrap()[1];
    assert!((drift - f(&vtc, "yaw_drift_deg")).abs() < 1e-5, "{drift} vs {}", f(&vtc, "yaw_drift_deg"));
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(report.contains("(190.5256, 43.9000, 0.0000) mm"), "{report}");
    assert!(report.contains(&format!("{:.2}°", f(&vtc, "roll_max_abs_deg"))), "{report}");
    // The lift row is the summary's, and its verdict follows the ±30 % band.
    let mut inside = true;
    for leg in ["lf", "rf", "lh", "rh"] {
        let share = &vtc["swing_lift"]["share_of_step_height"][leg];
        let (min, max) = (f(share, "min"), f(share, "max"));
        assert!(report.contains(&format!("{leg} {min:.2}–{max:.2}")), "{leg}: {report}");
        inside &= (0.7..=1.3).contains(&min) && (0.7..=1.3).contains(&max);
    }
    assert_eq!(report.contains("every swing within the band"), inside, "{report}");
}

/// Every benchmark, briefly (no timing asserted): its rows, named with where they ran, and the
/// machine in bench.json.
#[test]
fn every_benchmark_prints_its_rows_and_writes_bench_json() {
    let _slot = quadvtc_tests::realtime_slot();
    let dir = temp_dir("bench");
    // The engines case lists MuJoCo's rows only in a build that has it (scripts/features).
    let mujoco_rows: &[&str] = if cfg!(feature = "mujoco") {
        &[
            "mujoco: physics step alone, mean",
            "mujoco, point contacts (torsional friction 0): physics step alone, mean",
            "mujoco: torsional friction (0.005 m per μ) / point contacts physics step, medians",
            "mujoco: lockstep 0.5 s trot",
            "mujoco / rapier physics step",
        ]
    } else {
        &["mujoco: not in this build"]
    };
    let engines_rows = [
        &["rapier: physics step alone, mean", "rapier: lockstep 0.5 s trot, real-time factor, four processes"][..],
        mujoco_rows,
    ]
    .concat();
    let cases: [(&str, &[&str], &[&str]); 7] = [
        ("engines", &["--duration", "0.5"], &engines_rows),
        ("ipc", &["--hop-rounds", "200"], &["hop    64 B, iceoryx2", "same core (CPU", "iceoryx2 / socket p50"]),
        (
            "single",
            &["--duration", "0.5"],
            &[
                "four processes: loop wall time",
                "the same nodes in one process",
                "whole tick, Sensors sent -> Command received",
                "where it goes: p50 of each part",
                "to_estimator",
                "physics step alone",
            ],
        ),
        ("viewer", &["--duration", "0.5"], &["viewer overhead"]),
        (
            "record",
            &["--duration", "0.5"],
            &[
                "control path recorded",
                "recording overhead",
                "host speed taken out",
                "recording overhead in one thread",
            ],
        ),
        (
            "realtime",
            &["--realtime-duration", "0.5"],
            &[
                "machine floor, no stack",
                "real time 0.5 s, viewer none",
                "real time 0.5 s, viewer save",
                "physics woke late for its tick",
            ],
        ),
        (
            "bridge",
            &["--realtime-duration", "0.5"],
            &[
                "viewer none, the QUIC bridge (mutual TLS, access control) at 50 Hz",
                "QUIC bridge / no bridge, p99 medians",
                "back through the bridge over QUIC",
                "back through the bridge over plain TCP",
            ],
        ),
    ];
    for (only, extra, expected) in cases {
        let out_dir = dir.join(only);
        let out = quadvtc(
            &[&["bench", "--only", only, "--repeats", "2", "--out", out_dir.to_str().unwrap()][..], extra].concat(),
        );
        assert!(out.status.success(), "{only}: {}", String::from_utf8_lossy(&out.stderr));
        let text = String::from_utf8_lossy(&out.stdout);
        for e in expected {
            assert!(text.contains(e), "{only}: no `{e}` in {text}");
        }
        assert!(text.contains(" / "), "{only}: min / median / max: {text}");
        let bench = json(&out_dir.join("bench.json"));
        assert!(
            bench["machine"]["nproc"].as_u64().unwrap() >= 1
                && !bench["machine"]["kernel"].as_str().unwrap().is_empty(),
            "{only}: {bench}"
        );
        let rows = bench["rows"].as_array().unwrap();
        assert!(
            !rows.is_empty() && rows.iter().all(|r| !r["layout"].as_str().unwrap().is_empty()),
            "{only}: every row names its placement"
        );
    }
    // MuJoCo's point-contact runs are the config's with the torsional friction at 0, and only that.
    if cfg!(feature = "mujoco") {
        let config = |run: &str| std::fs::read_to_string(dir.join("engines").join(run).join("config.toml")).unwrap();
        let (torsional, point) = (config("engine-mujoco-single-0"), config("engine-mujoco-point-0"));
        assert!(torsional.contains("torsional_friction_per_mu_m = 0.005"), "{torsional}");
        assert_eq!(
            point,
            torsional.replace("torsional_friction_per_mu_m = 0.005", "torsional_friction_per_mu_m = 0.0")
        );
    }
    let bad = quadvtc(&["bench", "--only", "nonsense", "--out", dir.join("bad").to_str().unwrap()]);
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("unknown benchmark 'nonsense'"));

    // A second run against the first: every figure beside its median there, the change computed
    // here again from the two files.
    let first = dir.join("single").join("bench.json");
    let second_dir = dir.join("single-again");
    let out = quadvtc(&[
        "bench",
        "--only",
        "single",
        "--repeats",
        "2",
        "--duration",
        "0.5",
        "--out",
        second_dir.to_str().unwrap(),
        "--against",
        first.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains(&format!("against {}", first.display())) && text.contains("figures hold within ±15 %"),
        "{text}"
    );
    let (then, now) = (json(&first), json(&second_dir.join("bench.json")));
    let figures = now["against"]["figures"].as_array().unwrap();
    assert!(figures.len() >= 10, "{figures:?}");
    let median = |report: &serde_json::Value, index: &serde_json::Value, c: &serde_json::Value| {
        let row = &report["rows"][index.as_u64().unwrap() as usize];
        assert!(
            c["case"].as_str().unwrap().ends_with(row["case"].as_str().unwrap().trim()) && row["layout"] == c["layout"],
            "{c} is not row {row}"
        );
        let v = &row["figures"][c["figure"].as_str().unwrap()];
        v.get("median").unwrap_or(v).as_f64().unwrap()
    };
    for c in figures {
        let (a, b) = (median(&then, &c["then_row"], c), median(&now, &c["now_row"], c));
        if a == 0.0 {
            continue;
        }
        let pct = 100.0 * (b - a) / a.abs();
        // Within ±15 %, or, for a time in µs, within the latency histograms' 1-µs bin.
        let holds = pct.abs() <= 15.0 || (c["figure"].as_str().unwrap().ends_with("_us") && (b - a).abs() <= 1.0);
        assert!(
            (c["change_pct"].as_f64().unwrap() - pct).abs() < 1e-9 && c["holds"].as_bool().unwrap() == holds,
            "{c}: {a} -> {b}"
        );
    }
    let missing = dir.join("no-such-bench.json");
    let bad = quadvtc(&[
        "bench",
        "--only",
        "single",
        "--out",
        dir.join("bad2").to_str().unwrap(),
        "--against",
        missing.to_str().unwrap(),
    ]);
    assert!(
        !bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("no-such-bench.json: cannot read it"),
        "{}",
        String::from_utf8_lossy(&bad.stderr)
    );
    assert!(!dir.join("bad2").join("bench.json").exists(), "refused before anything ran");
}
