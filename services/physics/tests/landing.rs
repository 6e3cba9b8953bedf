//! The planned landing point the Setpoint carries for the viewer (`foot_landings`) is where the
//! swing foot comes down: checked against the simulator's truth at each touch-down.

use nalgebra::{Point3, Vector3};
use quadvtc_physics::in_process::InProcessStack;
use quadvtc_shared::nodes::ControllerKind;
use quadvtc_shared::run::derived::DerivedConfig;
use std::path::Path;

#[test]
fn a_swing_foot_lands_where_the_setpoint_said_at_mid_swing_it_would() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let dir = tempfile::tempdir().unwrap();
    // The shipped robot's derived trot: its feet are placed (`gait.placement.mode = "placed"`).
    let mut config = DerivedConfig::for_urdf(&root.join("assets/quadvtc.urdf"))
        .unwrap()
        .write_and_load(&dir.path().join("c.toml"))
        .unwrap();
    config.duration = 4.0;
    let robot = config.load_robot().unwrap();
    let mut stack = InProcessStack::new(&robot, &config, ControllerKind::VTC).unwrap();
    let ticks = (config.duration * config.control_rate) as u64;
    let half_swing = (config.gait.swing_time() / 2.0 * config.control_rate).round() as u64;
    // Per leg: the swing's first tick, and the landing predicted at its middle (world, m), beside
    // the foot's own target there (what the viewer drew before).
    let mut swing_from: [Option<u64>; 4] = [None; 4];
    let mut predicted: [Option<(Vector3<f64>, Vector3<f64>)>; 4] = [None; 4];
    let (mut errors, mut naive_errors) = (Vec::new(), Vec::new());
    let mut previous_swing = [false; 4];
    for _ in 0..ticks {
        let t = stack.step().unwrap();
        let body = nalgebra::Isometry3::from_parts(t.truth.body_position.into(), t.truth.body_attitude);
        for leg in 0..4 {
            let swing = t.setpoint.swing[leg] == 1;
            if swing && !previous_swing[leg] {
                swing_from[leg] = Some(t.tick);
            }
            if swing && swing_from[leg].is_some_and(|from| t.tick == from + half_swing) {
                let landing = body * Point3::from(Vector3::from(t.setpoint.foot_landings[leg]));
                let target = body * Point3::from(Vector3::from(t.setpoint.foot_targets[leg]));
                predicted[leg] = Some((landing.coords, target.coords));
            }
            // Touch-down: the plan's swing is over; compare on the ground plane.
            if !swing && previous_swing[leg] {
                if let Some((landing, naive)) = predicted[leg].take() {
                    let foot = t.truth.foot_positions[leg];
                    errors.push((landing - foot).xy().norm());
                    naive_errors.push((naive - foot).xy().norm());
                }
            }
            previous_swing[leg] = swing;
        }
    }
    assert!(errors.len() >= 30, "{} touch-downs", errors.len());
    errors.sort_by(f64::total_cmp);
    naive_errors.sort_by(f64::total_cmp);
    let median = errors[errors.len() / 2];
    let naive = naive_errors[naive_errors.len() / 2];
    println!(
        "landing error, median {:.1} mm (the foot target at mid-swing: {:.1} mm), worst {:.1} mm",
        median * 1e3,
        naive * 1e3,
        errors.last().unwrap() * 1e3
    );
    // Within a fifth of the step, and far better than the swing foot's own target at mid-swing.
    assert!(median < 0.2 * config.gait.step_length, "median {median} m, step {} m", config.gait.step_length);
    assert!(median < 0.5 * naive, "median {median} m against the mid-swing target's {naive} m");
}
