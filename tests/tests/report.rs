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
    for fig in ["fig11_workspace", "fig12_foot_trajectory", "fig13_displacement", "fig14_velocity", "fig15_acceleration", "fig18_trot", "fig19_pitch", "fig20_roll", "fig21_yaw"] {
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
        assert!((max_abs - f(summary, key)).abs() < 1e-5, "{fig} column {column}: {max_abs} vs {key} {}", f(summary, key));
    }
    let yaw = csv(&dir.join("fig21_yaw.csv"));
    let walking: Vec<&Vec<f64>> = yaw.iter().filter(|r| r[0] >= startup).collect();
    let drift = walking.last().unwrap()[1] - walking.first().unwrap()[1];
    assert!((drift - f(&vtc, "yaw_drift_deg")).abs() < 1e-5, "{drift} vs {}", f(&vtc, "yaw_drift_deg"));
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(report.contains("(190.5256, 43.9000, 0.0000) mm"), "{report}");
    assert!(report.contains(&format!("{:.2}°", f(&vtc, "roll_max_abs_deg"))), "{report}");
}

#[test]
fn bench_prints_a_table_and_writes_bench_json() {
    let dir = temp_dir("bench");
    let out = quadvtc(&["bench", "--only", "viewer", "--repeats", "1", "--duration", "1", "--out", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("viewer overhead"), "{text}");
    let bench = json(&dir.join("bench.json"));
    assert!(bench["viewer"]["ratio"].as_f64().unwrap() > 0.0);
}
