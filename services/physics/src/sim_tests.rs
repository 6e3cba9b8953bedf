//! The rapier world's own checks: built where asked, links apart, a PD stand that carries its weight.

use super::*;
use quadvtc_shared::paper::vtc::{virtual_torque, VtcGains};
use std::path::Path;

fn robot() -> RobotModel {
    RobotModel::from_urdf_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/quadvtc.urdf")).unwrap()
}

fn nominal() -> [f64; JOINT_COUNT] {
    std::array::from_fn(|i| [0.0, 30f64.to_radians(), -60f64.to_radians()][i % 3])
}

#[test]
fn built_at_the_requested_pose_with_the_urdf_mass() {
    let robot = robot();
    let sim = Simulation::new(&robot, WorldSettings::default(), 0.1905256, &nominal()).unwrap();
    let truth = sim.truth();
    for k in 0..JOINT_COUNT {
        assert!((truth.joint_angles[k] - nominal()[k]).abs() < 1e-5, "joint {k}: {}", truth.joint_angles[k]);
    }
    // Feet where the leg model puts them: body height below the body, on the ground.
    for id in LegId::ALL {
        let expected =
            robot.leg(id).foot_position_in_body(&nalgebra::Vector3::new(0.0, 30f64.to_radians(), -60f64.to_radians()));
        let got = truth.foot_positions[id as usize] - truth.body_position;
        assert!((got - expected).norm() < 1e-5, "{id}: {got:?} vs {expected:?}");
        assert!((truth.foot_positions[id as usize].z - robot.leg(id).foot_radius).abs() < 1e-5);
    }
}

/// The robot's own colliders do not touch one another: with its body's collision box grown to
/// swallow the thighs and shanks (links two joints away from it), a leg held in the air moves
/// exactly as with the shipped box (collision shapes carry no mass here).
#[test]
fn links_do_not_collide_with_one_another() {
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/quadvtc.urdf")).unwrap();
    let shipped_box = r#"<collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.26 0.10 0.05"/>"#;
    assert!(text.contains(shipped_box));
    let big_box = shipped_box.replace("0.26 0.10 0.05", "0.5 0.4 0.3");
    let swallowing =
        RobotModel::from_urdf_str(&text.replacen(shipped_box, &big_box, 1), Path::new("big_body.urdf")).unwrap();
    let run = |robot: &RobotModel| {
        // High in the air, so that nothing but the links themselves could touch.
        let mut sim = Simulation::new(robot, WorldSettings::default(), 1.0, &nominal()).unwrap();
        let mut torques = [0.0; JOINT_COUNT];
        torques[1] = 0.02; // lf hip, N·m
        torques[2] = -0.01; // lf knee
        for _ in 0..100 {
            sim.step(&torques);
        }
        sim.truth().joint_angles
    };
    let (free, swallowed) = (run(&robot()), run(&swallowing));
    assert!((free[1] - nominal()[1]).abs() > 0.05, "the torque moved the hip: {free:?}");
    assert_eq!(free, swallowed);
}

#[test]
fn stands_under_pd_control_and_carries_its_weight() {
    let robot = robot();
    let q0 = nominal();
    let mut sim = Simulation::new(&robot, WorldSettings::default(), 0.1905256, &q0).unwrap();
    let gains = VtcGains::per_joint_kind([20.0; 3], [0.3; 3], [2.4; JOINT_COUNT]);
    let stand = |sim: &mut Simulation, ticks: usize| {
        for _ in 0..ticks {
            let t = sim.truth();
            let tau =
                virtual_torque(&gains, &q0, &[0.0; JOINT_COUNT], &[0.0; JOINT_COUNT], &t.joint_angles, &t.joint_rates)
                    .unwrap();
            sim.step(&tau);
        }
    };
    stand(&mut sim, 2000);
    let t = sim.truth();
    let (roll, pitch, _) = t.body_attitude.euler_angles();
    assert!(roll.abs() < 0.5f64.to_radians() && pitch.abs() < 1.0f64.to_radians(), "roll {roll} pitch {pitch}");
    // The stance sags under PD by a few mm at most.
    assert!((t.body_position.z - (0.1905256 + 0.012)).abs() < 0.01, "height {}", t.body_position.z);
    // The ground carries the weight: sum of normal forces = m·g within 3%.
    let weight = robot.total_mass * 9.81;
    let carried: f64 = t.foot_normal_forces.iter().sum();
    assert!((carried - weight).abs() < 0.03 * weight, "carried {carried} N of {weight} N");
    // The momentum balances (crate::momentum): the contacts' normal and friction impulses, as
    // read from rapier, and gravity explain its change to within a weight × dt.
    assert!(sim.health().diverged_at_s.is_none() && sim.health().max_unexplained_momentum < 1.0, "{:?}", sim.health());
    // Still balanced, standing, once a sideways push (Δv 0.2 m/s) has gone through the contacts.
    sim.push(nalgebra::Vector3::new(0.0, 0.2, 0.0));
    stand(&mut sim, 200);
    assert!(sim.health().diverged_at_s.is_none() && sim.health().max_unexplained_momentum < 1.0, "{:?}", sim.health());
}
