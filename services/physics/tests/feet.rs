//! Feet from any URDF: a foot frame whose collision is not a sphere touches the ground through a
//! contact sphere sized from its geometry, or from `robot.foot_radius_mm`; with neither, the
//! error names the file, the leg and the setting.

use quadvtc_physics::single_process::run;
use quadvtc_shared::config::Config;
use quadvtc_shared::nodes::ControllerKind;
use std::path::Path;

/// The shipped URDF with each foot's sphere collision replaced by `collision` (XML, or empty).
fn shipped_with_feet(dir: &Path, collision: &str) -> std::path::PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let text = std::fs::read_to_string(root.join("assets/quadvtc.urdf")).unwrap();
    let sphere =
        r#"<collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.012"/></geometry></collision>"#;
    assert_eq!(text.matches(sphere).count(), 4, "the shipped URDF's four foot spheres");
    let path = dir.join("feet.urdf");
    std::fs::write(&path, text.replace(sphere, collision)).unwrap();
    path
}

fn config_for(urdf: &Path, foot_radius: Option<f64>) -> Config {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut config = Config::load(&root.join("assets/quadvtc.toml")).unwrap();
    (config.urdf, config.foot_radius, config.duration) = (urdf.to_path_buf(), foot_radius, 2.0);
    config
}

#[test]
fn a_box_foot_gets_a_contact_sphere_of_its_half_side_and_stands() {
    let dir = tempfile::tempdir().unwrap();
    let urdf =
        shipped_with_feet(dir.path(), r#"<collision><geometry><box size="0.03 0.024 0.024"/></geometry></collision>"#);
    let config = config_for(&urdf, None);
    let robot = config.load_robot().unwrap();
    assert!(
        robot.legs.iter().all(|l| !l.foot_is_sphere && (l.foot_radius - 0.012).abs() < 1e-12),
        "half the box's smallest side"
    );
    let record = run(&robot, &config, ControllerKind::VTC).unwrap();
    // The same sphere as the shipped feet: the body stands at the shipped height, feet on the ground.
    let last = record.truth.last().unwrap();
    assert!((last.body_position.z - (config.body_height + 0.012)).abs() < 0.01, "body at {} m", last.body_position.z);
    assert!(last.foot_positions.iter().all(|f| (f.z - 0.012).abs() < 0.005), "{:?}", last.foot_positions);
}

#[test]
fn a_foot_without_collision_is_named_and_the_config_can_size_it() {
    let dir = tempfile::tempdir().unwrap();
    let urdf = shipped_with_feet(dir.path(), "");
    let config = config_for(&urdf, None);
    let robot = config.load_robot().unwrap();
    let e = match run(&robot, &config, ControllerKind::VTC) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("a foot without collision geometry must be refused"),
    };
    assert!(
        e.contains("feet.urdf") && e.contains("leg lf") && e.contains("lf_knee") && e.contains("robot.foot_radius_mm"),
        "{e}"
    );
    let config = config_for(&urdf, Some(0.012));
    let robot = config.load_robot().unwrap();
    let record = run(&robot, &config, ControllerKind::VTC).unwrap();
    assert!(record.truth.last().unwrap().foot_positions.iter().all(|f| (f.z - 0.012).abs() < 0.005));
}
