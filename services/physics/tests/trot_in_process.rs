//! Regression checks: the trot in one process. The tuning aids that printed what they found
//! are examples now (`services/physics/examples/`).
use quadvtc_physics::single_process::{run, WalkFigures};
use quadvtc_shared::config::Config;
use quadvtc_shared::nodes::ControllerKind;
use quadvtc_shared::robot::RobotModel;
use std::path::Path;

/// The shipped configuration and robot, for a run of `duration` s.
fn shipped_for(duration: f64) -> (Config, RobotModel) {
    quadvtc_physics::single_process::shipped_for(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../.."), duration)
        .unwrap()
}

/// The paper's trot in one process (no IPC), both controllers, from ground truth. What holds
/// today is asserted; the paper's attitude bounds (Fig. 19–21) are printed and tracked in
/// docs/control.md until the closed loop meets them.
#[test]
fn trot_in_one_process_walks_without_falling() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let config = Config::load(&root.join("assets/quadvtc.toml")).unwrap();
    let robot = RobotModel::from_urdf_file(&config.urdf).unwrap();
    let ideal = config.gait.ideal_speed() * (config.duration - config.startup);
    for mode in [ControllerKind::VTC, ControllerKind::OLC] {
        let record = run(&robot, &config, mode).unwrap();
        let f = WalkFigures::of(&record, config.startup).unwrap();
        let lowest = record.truth.iter().map(|t| t.body_position.z).fold(f64::INFINITY, f64::min);
        println!("{mode:?}: {f}, lowest body {lowest:.4} m (ideal travel {ideal:.3} m)");
        assert!(
            f.pitch_max_deg < 30.0 && f.roll_max_deg < 30.0 && lowest > 0.8 * (config.body_height + 0.012),
            "{mode:?} fell"
        );
        assert!(f.travel_m >= 0.8 * ideal, "{mode:?} travelled {} m of {ideal} m", f.travel_m);
        assert!(f.estimator_rmse_deg <= 0.5, "{mode:?}: estimator attitude rmse {} deg", f.estimator_rmse_deg);
    }
}

/// Far from the world origin the trot walks as it does at the origin. In rapier's f32 build it
/// did not: 20 m out, the speed fell by a third within 40 s, and a 300-s run fell over once it
/// had walked a few metres; the f64 build holds.
#[test]
fn far_from_the_origin_the_trot_walks_as_at_the_origin() {
    use quadvtc_physics::sim::WorldSettings;
    use quadvtc_physics::single_process::run_custom;
    let (config, robot) = shipped_for(20.0);
    let speed_over_last_10_s = |start_xy: [f64; 2]| {
        let world = WorldSettings { dt: config.dt(), start_xy, ..WorldSettings::default() };
        let record = run_custom(&robot, &config, ControllerKind::VTC, config.posture, world).unwrap();
        let (a, b) = (&record.truth[10_000], record.truth.last().unwrap());
        (b.body_position - a.body_position).xy().norm() / (b.time - a.time)
    };
    let (here, far) = (speed_over_last_10_s([0.0, 0.0]), speed_over_last_10_s([100.0, -100.0]));
    println!("speed over 10..20 s: {here:.4} m/s at the origin, {far:.4} m/s 141 m from it");
    // The speed over 20-s windows of a 300-s trot varies by ±6 % (`examples/long_trot.rs`); f32, 20 m out,
    // lost 6 % in the first 20 s and 38 % in the next.
    let ideal = config.gait.ideal_speed();
    assert!(here > 0.8 * ideal && far > 0.8 * ideal, "ideal {ideal}: {here} here, {far} far");
    assert!((far - here).abs() < 0.1 * here, "{here} against {far}");
}

/// The trot lasts: five minutes in one process keep the pace, the height and the posture. (With
/// rapier's f32 build the speed decayed from 0.06 to 0.02 m/s by 140 s and the robot rolled over
/// at about 250 s.) The heading is not asserted: without an absolute reference it drifts with the
/// gyro bias, ~0.1°/s.
#[test]
fn a_five_minute_trot_keeps_its_pace_height_and_posture() {
    let (config, robot) = shipped_for(300.0);
    let record = run(&robot, &config, ControllerKind::VTC).unwrap();
    let ideal = config.gait.ideal_speed();
    let start_height = record.truth[0].body_position.z;
    let walking = (config.startup * 1000.0) as usize..record.truth.len();
    for t in &record.truth[walking.clone()] {
        let (r, p, _) = t.body_attitude.euler_angles();
        assert!(
            r.abs().max(p.abs()).to_degrees() <= 3.0,
            "at {:.1} s: roll {:.2}°, pitch {:.2}°",
            t.time,
            r.to_degrees(),
            p.to_degrees()
        );
        assert!(
            (t.body_position.z - start_height).abs() <= 0.01,
            "at {:.1} s: height {:.4} m",
            t.time,
            t.body_position.z
        );
    }
    for window in (60_000..=300_000).step_by(60_000) {
        let (a, b) = (&record.truth[window - 60_000], &record.truth[window - 1]);
        let speed = (b.body_position - a.body_position).xy().norm() / (b.time - a.time);
        assert!(speed >= 0.8 * ideal, "{:.0}..{:.0} s: {speed:.4} m/s of {ideal}", a.time, b.time);
    }
}

/// The worst phase of the sweep of `examples/damping_sweep.rs` (kill at tick 2026; 500–3000 swept every 5 ticks, every
/// tick near the worst): the number behind `assert_recovered`'s allowance for an outage's
/// damping (tests/src/lib.rs).
#[test]
fn a_controller_dead_for_48_ticks_at_the_worst_phase_lets_the_damping_tilt_the_body_8_degrees() {
    use quadvtc_physics::in_process::InProcessStack;
    let (config, robot) = shipped_for(3.0);
    let mut stack = InProcessStack::new(&robot, &config, ControllerKind::VTC).unwrap();
    for _ in 0..2026 {
        stack.step().unwrap();
    }
    let mut worst: f64 = 0.0;
    for _ in 0..49 {
        let t = stack.step_without_controller().unwrap();
        let (r, p, _) = t.truth.body_attitude.euler_angles();
        worst = worst.max(r.abs().max(p.abs()).to_degrees());
    }
    assert!((worst - 7.99).abs() < 0.2, "{worst:.2} deg");
    // The watchdog (3 ticks) made the drives damp for the rest of the outage.
    assert_eq!(stack.drives.stats().safe_episodes, 1);
    assert_eq!(stack.drives.stats().safe_ticks, 49 - u64::from(config.watchdog_ticks) + 1);
}

/// The stand's height after 2 s of the start-up stand with `solver_iterations` (and
/// `stabilization_iterations` each), m: its mean and its range over 2.0–2.9 s.
fn settled_stand(solver_iterations: usize, stabilization_iterations: usize) -> (f64, f64) {
    use quadvtc_physics::in_process::InProcessStack;
    use quadvtc_physics::sim::WorldSettings;
    let (mut config, robot) = shipped_for(3.5);
    config.startup = 3.0;
    let world = WorldSettings { solver_iterations, stabilization_iterations, ..WorldSettings::of(&config) };
    let mut stack = InProcessStack::with_world(&robot, &config, ControllerKind::VTC, world).unwrap();
    let mut heights = Vec::new();
    for tick in 0..2900 {
        let t = stack.step().unwrap();
        if tick >= 2000 {
            heights.push(t.truth.body_position.z);
        }
    }
    let mean = heights.iter().sum::<f64>() / heights.len() as f64;
    let range = heights.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        - heights.iter().cloned().fold(f64::INFINITY, f64::min);
    (mean, range)
}

/// The shipped solver setting (`physics.solver_iterations`, chosen for speed) settles the stand
/// where a solver with four times the iterations does, to 0.1 mm, and holds it still; one
/// iteration does neither (the stand bounces) unless it corrects positions twice
/// (`physics.stabilization_iterations = 2`), which settles it as well.
#[test]
fn the_shipped_solver_setting_stands_the_robot_as_a_converged_one_does() {
    let (config, _) = shipped_for(3.5);
    let (shipped, stabilization) = (config.physics.solver_iterations, config.physics.stabilization_iterations);
    let (height, range) = settled_stand(shipped, stabilization);
    let (reference, reference_range) = settled_stand(4 * shipped, stabilization);
    let (one, one_range) = settled_stand(1, 1);
    let (one_twice, one_twice_range) = settled_stand(1, 2);
    println!(
        "stand height {height:.5} m (range {:.3} mm) with {shipped} iterations, {reference:.5} m ({:.3} mm) with {}, {one:.5} m ({:.3} mm) with 1, {one_twice:.5} m ({:.3} mm) with 1 and 2 stabilization passes",
        range * 1e3, reference_range * 1e3, 4 * shipped, one_range * 1e3, one_twice_range * 1e3
    );
    assert!(
        (height - reference).abs() < 1e-4 && range < 1e-4 && reference_range < 1e-4,
        "{height} vs {reference}, ranges {range}, {reference_range}"
    );
    assert!(one_range > 1e-3, "one iteration was seen to bounce by 3.8 mm: {one_range}");
    assert!(
        (one_twice - reference).abs() < 1e-4 && one_twice_range < 1e-4,
        "one iteration, two stabilization passes: {one_twice} ({one_twice_range}) vs {reference}"
    );
}
