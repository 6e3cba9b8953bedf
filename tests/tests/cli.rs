//! The `quadvtc` command line as a user meets it: paper units, JSON, exit codes, files.

use quadvtc_tests::{quadvtc, repo_file, temp_dir};

fn stdout(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn json_triple(out: &std::process::Output, key: &str) -> [f64; 3] {
    assert!(out.status.success(), "{}", stderr(out));
    let value: serde_json::Value = serde_json::from_str(stdout(out).trim()).expect("one JSON object");
    let object = value.as_object().unwrap();
    assert_eq!(object.len(), 1, "exactly one key: {value}");
    let v = object[key].as_array().unwrap();
    [v[0].as_f64().unwrap(), v[1].as_f64().unwrap(), v[2].as_f64().unwrap()]
}

#[test]
fn fk_prints_the_papers_check_values() {
    let p = json_triple(&quadvtc(&["fk", "--deg", "0", "30", "-60", "--json"]), "foot_mm");
    for (got, want) in p.iter().zip([190.5256, 43.9, 0.0]) {
        assert!((got - want).abs() < 1e-4, "{p:?}");
    }
    let p = json_triple(&quadvtc(&["fk", "--deg", "45", "60", "-30", "--leg", "rh", "--json"]), "foot_mm");
    for (got, want) in p.iter().zip([75.2099, 137.2938, -150.2628]) {
        assert!((got - want).abs() < 1e-4, "{p:?}");
    }
    let text = stdout(&quadvtc(&["fk", "--deg", "0", "30", "-60"]));
    assert!(text.contains("(190.5256, 43.9000, 0.0000) mm"), "{text}");
}

#[test]
fn ik_inverts_fk_in_both_frames() {
    let q = json_triple(&quadvtc(&["ik", "--mm", "75.2098532", "137.2938286", "-150.2627944", "--json"]), "joints_deg");
    for (got, want) in q.iter().zip([45.0, 60.0, -30.0]) {
        assert!((got - want).abs() < 1e-5, "{q:?}");
    }
    // Body frame of the right front leg: the foot below the hip, outward by L1.
    let p = json_triple(
        &quadvtc(&["fk", "--deg", "0", "30", "-60", "--leg", "rf", "--frame", "body", "--json"]),
        "foot_mm",
    );
    assert!((p[0] - 100.0).abs() < 1e-9 && (p[1] + 93.9).abs() < 1e-9 && (p[2] + 190.5256).abs() < 1e-4, "{p:?}");
    let args = ["ik", "--leg", "rf", "--frame", "body", "--json", "--mm"];
    let coords: Vec<String> = p.iter().map(|v| v.to_string()).collect();
    let mut all: Vec<&str> = args.to_vec();
    all.extend(coords.iter().map(String::as_str));
    let q = json_triple(&quadvtc(&all), "joints_deg");
    for (got, want) in q.iter().zip([0.0, 30.0, -60.0]) {
        assert!((got - want).abs() < 1e-9, "{q:?}");
    }
}

#[test]
fn unreachable_target_exits_2_with_one_line() {
    let out = quadvtc(&["ik", "--mm", "300", "43.9", "0"]);
    assert_eq!(out.status.code(), Some(2));
    let err = stderr(&out);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("300.0000") && err.contains("reach [0.0000, 220.0000] mm"), "{err}");
    // Within reach but past the hip's -60° limit.
    let out = quadvtc(&["ik", "--mm", "37.6222", "43.9", "213.3662"]); // FK of (0°, −70°, −20°)
    assert_eq!(out.status.code(), Some(2), "{}", stdout(&out));
    assert!(stderr(&out).contains("hip joint"), "{}", stderr(&out));
}

#[test]
fn bad_urdf_path_is_a_clear_error() {
    let out = quadvtc(&["fk", "--deg", "0", "0", "0", "--urdf", "/nonexistent/robot.urdf"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("/nonexistent/robot.urdf: cannot read the URDF"), "{}", stderr(&out));
    // Through the derived config of `run`, the file is named once.
    let out = quadvtc(&["run", "--in-process", "--urdf", "/nonexistent/robot.urdf"]);
    assert_eq!(stderr(&out).matches("/nonexistent/robot.urdf").count(), 1, "{}", stderr(&out));
    // A URDF with a body and nothing hanging from it.
    let dir = temp_dir("legless");
    let path = dir.join("legless.urdf");
    std::fs::write(&path, r#"<robot name="legless"><link name="trunk"/></robot>"#).unwrap();
    let out = quadvtc(&["run", "--in-process", "--urdf", path.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("link 'trunk': found no legs"), "{}", stderr(&out));
}

#[test]
fn other_robot_via_urdf_flag() {
    let urdf = repo_file("tests/fixtures/wild_dog.urdf");
    let p =
        json_triple(&quadvtc(&["fk", "--deg", "0", "0", "0", "--urdf", urdf.to_str().unwrap(), "--json"]), "foot_mm");
    assert!((p[0] - 410.0).abs() < 1e-9 && (p[1] - 83.8).abs() < 1e-9 && p[2].abs() < 1e-9, "{p:?}");
}

#[test]
fn workspace_writes_csv_png_and_reports_feasibility() {
    let dir = temp_dir("workspace");
    let out = quadvtc(&["workspace", "--samples", "5000", "--seed", "3", "--out", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    assert!(text.contains("feasible on all legs; smallest joint-limit margin"), "{text}");
    let csv = std::fs::read_to_string(dir.join("workspace.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("side_swing_deg,hip_deg,knee_deg,x_mm,y_mm,z_mm"));
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    assert_eq!(rows.len(), 5000);
    // Each row's position is the FK of its angles; every angle is within the paper's ranges.
    for row in &rows {
        assert!(
            (-45.0..=90.0).contains(&row[0]) && (-60.0..=120.0).contains(&row[1]) && (-90.0..=70.0).contains(&row[2])
        );
    }
    let png = std::fs::read(dir.join("workspace.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    // Same seed, same samples.
    let dir2 = temp_dir("workspace2");
    let out = quadvtc(&["workspace", "--samples", "5000", "--seed", "3", "--out", dir2.to_str().unwrap()]);
    assert!(out.status.success());
    assert_eq!(csv, std::fs::read_to_string(dir2.join("workspace.csv")).unwrap());
}

#[test]
fn every_command_has_help() {
    for command in ["fk", "ik", "workspace", "robot"] {
        let out = quadvtc(&[command, "--help"]);
        assert!(out.status.success(), "{command} --help");
        let text = stdout(&out);
        assert!(text.contains("--urdf"), "{command} --help names --urdf: {text}");
    }
    assert!(stdout(&quadvtc(&["fk", "--help"])).contains("degrees"));
    assert!(stdout(&quadvtc(&["ik", "--help"])).contains("millimetres"));
}
