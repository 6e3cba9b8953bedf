//! Bringing a robot: `quadvtc run --urdf`, `quadvtc init`, and config files that hold only what
//! they change.

use quadvtc_tests::{bin, repo_file, temp_dir};
use std::path::Path;
use std::process::{Command, Output};

fn quadvtc(args: &[&str]) -> Output {
    Command::new(bin("quadvtc")).args(args).current_dir(quadvtc_tests::repo_root()).output().unwrap()
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// `init` writes the derived config; running it unchanged is the `--urdf` run, byte for byte.
#[test]
fn init_writes_the_config_that_reproduces_the_urdf_run() {
    let dir = temp_dir("robots-init");
    let urdf = repo_file("assets/quadvtc.urdf");
    let config = dir.join("robot.toml");
    let out = quadvtc(&["init", "--urdf", urdf.to_str().unwrap(), "--out", config.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&config).unwrap();
    assert!(text.contains("body_height_mm = 190.5256 # from the URDF"), "{text}");
    let again = quadvtc(&["init", "--urdf", urdf.to_str().unwrap(), "--out", config.to_str().unwrap()]);
    assert!(!again.status.success() && String::from_utf8_lossy(&again.stderr).contains("exists"), "init does not overwrite");

    let by_urdf = dir.join("by-urdf");
    let by_file = dir.join("by-file");
    for (args, out_dir) in [(["--urdf", urdf.to_str().unwrap()], &by_urdf), (["--config", config.to_str().unwrap()], &by_file)] {
        let out = quadvtc(&[&["run", "--in-process", "--viewer", "none", "--duration", "2", "--out", out_dir.to_str().unwrap()][..], &args[..]].concat());
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    }
    assert_eq!(std::fs::read(by_urdf.join("truth.csv")).unwrap(), std::fs::read(by_file.join("truth.csv")).unwrap());
    let sources = &summary(&by_urdf)["config_sources"];
    assert_eq!((sources["stance.body_height_mm"].as_str(), sources["estimator.kp"].as_str()), (Some("urdf"), Some("default")));
    assert_eq!(summary(&by_file)["config_sources"]["stance.body_height_mm"], "file");
    // The run directory keeps the configuration the run used.
    assert!(std::fs::read_to_string(by_urdf.join("config.toml")).unwrap().contains("body_height_mm = 190.5256"));
}

/// A file with two values changes those two; a misspelt field is refused by file and field,
/// before anything runs.
#[test]
fn a_partial_config_changes_only_what_it_holds() {
    let dir = temp_dir("robots-partial");
    let urdf = repo_file("assets/quadvtc.urdf");
    let partial = dir.join("partial.toml");
    std::fs::write(&partial, "[gait]\nstep_length_mm = 20.0\n[control.vtc]\nkp = [25.0, 25.0, 25.0]\n").unwrap();
    let run_dir = dir.join("run");
    let out = quadvtc(&["run", "--in-process", "--viewer", "none", "--duration", "1", "--urdf", urdf.to_str().unwrap(), "--config", partial.to_str().unwrap(), "--out", run_dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let s = summary(&run_dir);
    assert_eq!((s["config_sources"]["gait.step_length_mm"].as_str(), s["config_sources"]["gait.step_height_mm"].as_str()), (Some("file"), Some("urdf")));
    // The ideal travel follows the shorter step: S/(duty·T) = 0.04 m/s over the 0.5 s of walking
    // (to within the last tick's 0.04 mm).
    assert!((s["ideal_travel_m"].as_f64().unwrap() - 0.020).abs() < 1e-4, "{s}");
    std::fs::write(&partial, "[gait]\nstep_lenght_mm = 20.0\n").unwrap();
    let out = quadvtc(&["run", "--in-process", "--viewer", "none", "--urdf", urdf.to_str().unwrap(), "--config", partial.to_str().unwrap(), "--out", dir.join("bad").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("partial.toml") && err.contains("gait.step_lenght_mm") && err.contains("unknown field"), "{err}");
    assert!(!dir.join("bad").join("truth.csv").exists(), "nothing ran");
}
