//! The world beyond the robot in rapier, checked against what it must do: a push changes the
//! trunk's velocity by its Δv, the robot stands on a slope without sliding (and slides on ice),
//! the ground carries a payload's weight, the terrain is where its description says, and rough
//! ground with random pushes is the same run twice.

use nalgebra::Vector3;
use quadvtc_physics::in_process::InProcessStack;
use quadvtc_physics::sim::{Simulation, WorldSettings};
use quadvtc_shared::config::Config;
use quadvtc_shared::nodes::ControllerKind;
use quadvtc_shared::robot::{LegId, RobotModel};
use std::path::Path;

fn shipped_text() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/quadvtc.toml")).unwrap()
}

/// The shipped config with `extra` sections appended, read as if it were the shipped file.
fn config_with(extra: &str) -> (Config, RobotModel) {
    config_edited(&shipped_text(), extra)
}

/// `text` with `extra` appended, read as if it were the shipped file.
fn config_edited(text: &str, extra: &str) -> (Config, RobotModel) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/quadvtc.toml");
    let config = Config::parse(&format!("{text}\n{extra}"), &path).unwrap();
    let robot = config.load_robot().unwrap();
    (config, robot)
}

fn stack(config: &Config, robot: &RobotModel, mode: ControllerKind) -> InProcessStack {
    InProcessStack::new(robot, config, mode).unwrap()
}

#[test]
fn a_push_changes_the_trunks_velocity_by_its_dv_at_its_tick() {
    // Standing (the start-up stand lasts the whole run), pushed sideways and forwards at 1.0 s.
    let (config, robot) = config_with("[[push]]\nat_s = 1.0\ndv_mps = [0.3, 0.5, 0.0]\nframe = \"world\"\n");
    let config = Config { startup: 2.0, duration: 2.5, ..config };
    let mut s = stack(&config, &robot, ControllerKind::VTC);
    let mut before = Vector3::zeros();
    for tick in 0..1002u64 {
        let t = s.step().unwrap();
        if tick == 1000 {
            before = t.truth.body_linear_velocity;
        }
        if tick == 1001 {
            let dv = t.truth.body_linear_velocity - before;
            let asked = Vector3::new(0.3, 0.5, 0.0);
            assert!((dv.xy() - asked.xy()).norm() < 0.02 * asked.norm(), "Δv {dv:?}, asked {asked:?}");
        }
    }
    assert_eq!(s.pushes.applied.len(), 1);
    assert_eq!(s.pushes.applied[0].tick, 1000);
}

/// The robot held in its start pose by joint PD (the config's VTC gains) for `ticks`: each
/// foot's largest horizontal drift after the first 0.5 s, m, and the last truth.
fn held_stand(config: &Config, robot: &RobotModel, ticks: usize) -> (f64, quadvtc_physics::sim::TruthState) {
    let world = WorldSettings::of(config);
    let q0 =
        quadvtc_physics::start_pose(robot, config.body_height, &config.world.terrain, [0.0, 0.0]).unwrap().joint_angles;
    let mut sim = Simulation::new(robot, world, config.body_height, &q0).unwrap();
    let gains = quadvtc_shared::paper::vtc::VtcGains::per_joint_kind(config.vtc.kp, config.vtc.kd, [100.0; 12]);
    let (mut start, mut drift) = ([Vector3::zeros(); 4], 0.0f64);
    for tick in 0..ticks {
        let t = sim.truth();
        let tau = quadvtc_shared::paper::vtc::virtual_torque(
            &gains,
            &q0,
            &[0.0; 12],
            &[0.0; 12],
            &t.joint_angles,
            &t.joint_rates,
        )
        .unwrap();
        sim.step(&tau);
        if tick == 500 {
            start = t.foot_positions;
        }
        for (p, p0) in t.foot_positions.iter().zip(&start).filter(|_| tick > 500) {
            drift = drift.max((p - p0).xy().norm());
        }
    }
    (drift, sim.truth())
}

#[test]
fn on_a_10_degree_slope_the_standing_robot_does_not_slide_and_on_ice_it_does() {
    let slope = "[terrain]\nkind = \"slope\"\n[terrain.slope]\nangle_deg = 10.0\n";
    let (config, robot) = config_with(slope);
    assert_eq!(config.physics.friction, 0.9);
    let (drift, truth) = held_stand(&config, &robot, 2500);
    assert!(drift < 1e-3, "a foot slid {:.2} mm over 2 s", drift * 1e3);
    // It stands with its body parallel to the slope (nose up 10°), every foot loaded.
    let (_, pitch, _) = truth.body_attitude.euler_angles();
    assert!((pitch.to_degrees() + 10.0).abs() < 1.0, "pitch {} deg", pitch.to_degrees());
    assert!(truth.foot_normal_forces.iter().all(|&f| f > 1.0), "{:?}", truth.foot_normal_forces);
    // The same slope as ice under the whole start area: the robot slides down it.
    let (icy, _) =
        config_with(&format!("{slope}[[terrain.patch]]\nx_m = [-2.0, 2.0]\ny_m = [-2.0, 2.0]\nfriction = 0.05\n"));
    let (drift, _) = held_stand(&icy, &robot, 2500);
    assert!(drift > 0.02, "on μ 0.05 a foot moved only {:.2} mm", drift * 1e3);
}

#[test]
fn the_robot_starts_standing_on_the_terrain_where_the_terrain_says_it_is() {
    // A 16-bit PNG whose only raised part (30 mm) is the quadrant x > 0, y > 0 of the map: under
    // the left front foot alone. Flipped rows or columns would raise another foot.
    let dir = std::env::temp_dir().join(format!("quadvtc-world-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (w, h) = (201u32, 201u32); // 5-mm cells over [-0.5, 0.5] m
    let mut pixels = Vec::new();
    for row in 0..h {
        let y = 0.5 - row as f64 * 0.005; // the first row is the map's top
        for col in 0..w {
            let x = -0.5 + col as f64 * 0.005;
            let count: u16 = if x > 0.02 && y > 0.02 { 30 } else { 0 };
            pixels.extend_from_slice(&count.to_be_bytes());
        }
    }
    let png_path = dir.join("quadrant.png");
    {
        let file = std::fs::File::create(&png_path).unwrap();
        let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), w, h);
        encoder.set_color(png::ColorType::Grayscale);
        encoder.set_depth(png::BitDepth::Sixteen);
        encoder.write_header().unwrap().write_image_data(&pixels).unwrap();
    }
    let config_path = dir.join("quadvtc.toml");
    let text = shipped_text().replace(
        "urdf = \"quadvtc.urdf\"",
        &format!("urdf = \"{}\"", Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/quadvtc.urdf").display()),
    );
    let text = format!(
        "{text}\n[terrain]\nkind = \"heightmap\"\n[terrain.heightmap]\nfile = \"quadrant.png\"\ncell_mm = 5.0\nheight_scale_mm = 1.0\norigin_m = [-0.5, -0.5]\n"
    );
    std::fs::write(&config_path, text).unwrap();
    let config = Config::load(&config_path).unwrap();
    let robot = config.load_robot().unwrap();
    let terrain = &config.world.terrain;
    let (_, t) = held_stand(&config, &robot, 1000);
    for id in LegId::ALL {
        let p = t.foot_positions[id as usize];
        let r = robot.leg(id).foot_radius;
        let expected = terrain.height(p.x, p.y) + r;
        assert!((p.z - expected).abs() < 1.5e-3, "{id}: foot centre at {:.4} m, the ground says {expected:.4} m", p.z);
        assert!(t.foot_normal_forces[id as usize] > 0.5, "{id} carries no weight");
    }
    assert!(t.foot_positions[LegId::Lf as usize].z > 0.025, "the raised foot is the left front one");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_ground_carries_the_payload_and_the_scaled_links() {
    let carried = |extra: &str| {
        let (config, robot) = match extra {
            "MASS" => {
                config_edited(&shipped_text().replace("friction = 0.9\n", "friction = 0.9\nmass_scale = 1.5\n"), "")
            }
            _ => config_with(extra),
        };
        let config = Config { startup: 2.0, duration: 2.0, ..config };
        let mut s = stack(&config, &robot, ControllerKind::OLC);
        let mut sum = 0.0;
        for tick in 0..2000 {
            let t = s.step().unwrap();
            if tick >= 1500 {
                sum += t.truth.foot_normal_forces.iter().sum::<f64>() / 500.0;
            }
        }
        (sum, robot.total_mass)
    };
    let (plain, m) = carried("");
    assert!((plain - m * 9.81).abs() < 0.03 * m * 9.81, "{plain} N for {m} kg");
    let (loaded, _) = carried("[payload]\nmass_kg = 0.5\noffset_mm = [20.0, 0.0, 30.0]\n");
    assert!((loaded - (m + 0.5) * 9.81).abs() < 0.03 * (m + 0.5) * 9.81, "{loaded} N for {m} + 0.5 kg");
    let (heavy, _) = carried("MASS");
    assert!((heavy - 1.5 * m * 9.81).abs() < 0.03 * 1.5 * m * 9.81, "{heavy} N for 1.5 × {m} kg");
}

#[test]
fn rough_ground_and_random_pushes_give_the_same_run_twice() {
    let (config, robot) = config_with(
        "[terrain]\nkind = \"rough\"\n[terrain.rough]\namplitude_mm = 8.0\ncorrelation_mm = 80.0\nseed = 5\nx_range_m = [-1.0, 2.0]\ny_range_m = [-1.0, 1.0]\n[pushes]\npush_interval_s = 0.7\nmax_dv_mps = 0.2\nseed = 9\n",
    );
    let config = Config { duration: 2.5, ..config };
    let run = || {
        let mut s = stack(&config, &robot, ControllerKind::VTC);
        let truth: Vec<_> = (0..2500).map(|_| s.step().unwrap().truth).collect();
        (truth, s.pushes.applied.len())
    };
    let (a, pushes) = run();
    assert_eq!(pushes, 2, "pushes at 1.2 and 1.9 s");
    assert!(a == run().0, "two runs differ");
}
