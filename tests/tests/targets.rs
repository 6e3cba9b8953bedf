//! The foot placement issue's targets on every robot, once each: `quadvtc robustness --targets`
//! runs each axis at its target magnitude (pushes at the first gait phase) under VTC, for the
//! shipped robot at its derived trot and the four example robots. Which axes meet their target
//! is held in `tests/fixtures/targets.toml`: a target that is lost fails, and so does one that is
//! newly met until the file says so (the file is the record docs/robustness.md quotes).

use quadvtc_tests::{quadvtc, repo_file, temp_dir};
use std::collections::BTreeMap;

/// The robots, as `scripts/install-robots.sh` puts them, by the names the fixture uses.
const ROBOTS: [(&str, &str); 5] = [
    ("quadvtc", "assets/quadvtc.urdf"),
    ("go1", ".robots/example-robot-data-6.0.0/example-robot-data/robots/go1_description/urdf/go1.urdf"),
    ("a1", ".robots/example-robot-data-6.0.0/example-robot-data/robots/a1_description/urdf/a1.urdf"),
    ("go2", ".robots/example-robot-data-6.0.0/example-robot-data/robots/go2_description/urdf/go2.urdf"),
    ("solo12", ".robots/example-robot-data-6.0.0/example-robot-data/robots/solo_description/robots/solo12.urdf"),
];

#[derive(serde::Deserialize)]
struct Expected {
    met: Vec<String>,
    missed: Vec<String>,
}

#[test]
fn each_robot_meets_the_targets_the_fixture_records_and_no_fewer() {
    let expected: BTreeMap<String, Expected> =
        toml::from_str(&std::fs::read_to_string(repo_file("tests/fixtures/targets.toml")).unwrap()).unwrap();
    let dir = temp_dir("targets");
    let mut report = String::new();
    let mut wrong = Vec::new();
    for (name, urdf) in ROBOTS {
        let urdf = repo_file(urdf);
        assert!(urdf.exists(), "{} is missing: run scripts/install-robots.sh (scripts/test.sh does)", urdf.display());
        let out = dir.path().join(name);
        let said = quadvtc(&[
            "robustness",
            "--targets",
            "--controller",
            "vtc",
            "--urdf",
            urdf.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(said.status.success(), "{name}: {}", String::from_utf8_lossy(&said.stderr));
        let run: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("targets.json")).unwrap()).unwrap();
        let trials = run["trials"].as_array().unwrap();
        // Thirteen axes have a target; the undisturbed walk itself must hold.
        assert_eq!(trials.len(), 13, "{name}: {run}");
        assert_eq!(run["baselines"]["vtc"]["verdict"], "survived", "{name}: the undisturbed walk: {run}");
        // A slope is judged by its attitude too: the figure must be there, and within 3°.
        for t in trials.iter().filter(|t| t["axis"].as_str().unwrap().contains("slope")) {
            let off = t["outcome"]["off_reference_max_deg"].as_f64();
            assert!(off.is_some(), "{name}: a slope trial without its attitude: {t}");
            assert!(t["verdict"] != "survived" || off < Some(3.0), "{name}: survived 3° off the reference: {t}");
        }
        let met: Vec<String> = trials
            .iter()
            .filter(|t| t["verdict"] == "survived")
            .map(|t| t["axis"].as_str().unwrap().to_string())
            .collect();
        let missed: Vec<String> = trials
            .iter()
            .filter(|t| t["verdict"] != "survived")
            .map(|t| format!("{} ({})", t["axis"].as_str().unwrap(), t["verdict"].as_str().unwrap()))
            .collect();
        report += &format!("{name}: met {met:?}; missed {missed:?}\n");
        let want = expected.get(name).unwrap_or_else(|| panic!("tests/fixtures/targets.toml has no [{name}]"));
        let missed_axes: Vec<String> = missed.iter().map(|m| m.split(' ').next().unwrap().to_string()).collect();
        if met != want.met || missed_axes != want.missed {
            wrong.push(name);
        }
    }
    assert!(
        wrong.is_empty(),
        "{wrong:?} differ from tests/fixtures/targets.toml (a lost target is a regression; a new one belongs in the file and in docs/robustness.md):\n{report}"
    );
    println!("{report}");
}
