//! Tuning aid and regression check: the trot in one process.
use quadvtc_physics::single_process::run;
use quadvtc_shared::config::Config;
use quadvtc_shared::nodes::ControllerKind;
use quadvtc_shared::robot::RobotModel;
use std::path::Path;

fn figures(record: &quadvtc_physics::single_process::RunRecord, startup: f64) -> (f64, f64, f64, f64, f64, f64, f64) {
    let walking: Vec<_> = record.truth.iter().zip(&record.estimates).filter(|(t, _)| t.time >= startup).collect();
    let rpy: Vec<(f64, f64, f64)> = walking.iter().map(|(t, _)| t.body_attitude.euler_angles()).collect();
    let p2p = |f: &dyn Fn(&(f64, f64, f64)) -> f64| {
        let v: Vec<f64> = rpy.iter().map(f).collect();
        (v.iter().cloned().fold(f64::NEG_INFINITY, f64::max) - v.iter().cloned().fold(f64::INFINITY, f64::min)).to_degrees()
    };
    let maxabs = |f: &dyn Fn(&(f64, f64, f64)) -> f64| rpy.iter().map(|r| f(r).abs()).fold(0.0, f64::max).to_degrees();
    let travel = walking.last().unwrap().0.body_position.x - walking.first().unwrap().0.body_position.x;
    let yaw_drift = (rpy.last().unwrap().2 - rpy.first().unwrap().2).to_degrees();
    let rmse = (walking
        .iter()
        .map(|(t, e)| {
            let (r1, p1, _) = t.body_attitude.euler_angles();
            let (r2, p2, _) = e.attitude.euler_angles();
            (r1 - r2).powi(2) + (p1 - p2).powi(2)
        })
        .sum::<f64>()
        / (2.0 * walking.len() as f64))
        .sqrt()
        .to_degrees();
    (p2p(&|r| r.1), p2p(&|r| r.0), maxabs(&|r| r.1), maxabs(&|r| r.0), yaw_drift, travel, rmse)
}

/// The shipped configuration and robot, for a run of `duration` s.
fn shipped_for(duration: f64) -> (Config, RobotModel) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut config = Config::load(&root.join("assets/quadvtc.toml")).unwrap();
    config.duration = duration;
    let robot = RobotModel::from_urdf_file(&config.urdf).unwrap();
    (config, robot)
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
    for mode in [ControllerKind::Vtc, ControllerKind::Olc] {
        let record = run(&robot, &config, mode).unwrap();
        let (pitch_p2p, roll_p2p, pitch_max, roll_max, yaw, travel, rmse) = figures(&record, config.startup);
        let lowest = record.truth.iter().map(|t| t.body_position.z).fold(f64::INFINITY, f64::min);
        println!(
            "{mode:?}: pitch p2p {pitch_p2p:.3} max {pitch_max:.3}, roll p2p {roll_p2p:.3} max {roll_max:.3}, yaw drift {yaw:.3} deg, \
             travel {travel:.4} m (ideal {ideal:.3}), lowest body {lowest:.4} m, estimator rmse {rmse:.3} deg"
        );
        assert!(pitch_max < 30.0 && roll_max < 30.0 && lowest > 0.8 * (config.body_height + 0.012), "{mode:?} fell");
        assert!(travel >= 0.8 * ideal, "{mode:?} travelled {travel} m of {ideal} m");
        assert!(rmse <= 0.5, "{mode:?}: estimator attitude rmse {rmse} deg");
    }
}

/// Gain sweep for tuning:
/// `cargo test --release -p quadvtc-physics --test trot_in_process tune -- --ignored --nocapture`.
#[test]
#[ignore]
fn tune() {
    use quadvtc_physics::sim::WorldSettings;
    use quadvtc_shared::planner::PostureGains;
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let base = Config::load(&root.join("assets/quadvtc.toml")).unwrap();
    let robot = RobotModel::from_urdf_file(&base.urdf).unwrap();
    // QV_TUNE="mode,kp,kd,posture_kp,posture_ki,solver_iterations,friction;..."
    let spec = std::env::var("QV_TUNE").unwrap_or_else(|_| "vtc,20,0.3,0.5,4,4,0.9;olc,20,0.3,0,0,4,0.9".into());
    for case in spec.split(';') {
        let v: Vec<&str> = case.split(',').collect();
        let f = |i: usize| v[i].parse::<f64>().unwrap();
        let mode = if v[0] == "olc" { ControllerKind::Olc } else { ControllerKind::Vtc };
        let mut config = base.clone();
        let gains = quadvtc_shared::config::JointGains { kp: [f(1); 3], kd: [f(2); 3] };
        config.vtc = gains;
        config.olc = gains;
        let posture = PostureGains { kp: f(3), ki: f(4), max_correction: 8f64.to_radians() };
        let world = WorldSettings { dt: 0.001, solver_iterations: f(5) as usize, friction: f(6), ..WorldSettings::default() };
        let record = quadvtc_physics::single_process::run_custom(&robot, &config, mode, posture, world).unwrap();
        let (pitch_p2p, roll_p2p, pitch_max, roll_max, yaw, travel, rmse) = figures(&record, config.startup);
        println!("{case}: pitch p2p {pitch_p2p:.3} max {pitch_max:.3}, roll p2p {roll_p2p:.3} max {roll_max:.3}, yaw {yaw:.3}, travel {travel:.4}, rmse {rmse:.3}");
    }
}

/// A long trot, for the drift over minutes (heading, speed, height):
/// `QV_LONG_S=300 cargo test --release -p quadvtc-physics --test trot_in_process long_trot -- --ignored --nocapture`.
#[test]
#[ignore]
fn long_trot() {
    let (config, robot) = shipped_for(std::env::var("QV_LONG_S").ok().and_then(|s| s.parse().ok()).unwrap_or(300.0));
    let record = run(&robot, &config, ControllerKind::Vtc).unwrap();
    let every = 20_000;
    println!("    t      x      y      z   roll  pitch  yaw_true yaw_est  speed(m/s over the last 20 s)");
    for k in (every..record.truth.len()).step_by(every) {
        let (t, e, before) = (&record.truth[k], &record.estimates[k], &record.truth[k - every]);
        let (r, p, y) = t.body_attitude.euler_angles();
        let (_, _, ye) = e.attitude.euler_angles();
        let d = t.body_position - before.body_position;
        println!(
            "{:5.0} {:6.3} {:6.3} {:6.4} {:6.2} {:6.2} {:8.2} {:7.2}  {:.4}",
            t.time,
            t.body_position.x,
            t.body_position.y,
            t.body_position.z,
            r.to_degrees(),
            p.to_degrees(),
            y.to_degrees(),
            ye.to_degrees(),
            d.xy().norm() / (t.time - before.time)
        );
    }
}

/// Far from the world origin the trot walks as it does at the origin. In rapier's f32 build it
/// did not: 20 m out, the speed fell by a third within 40 s, and a 300-s run fell over once it
/// had walked a few metres; the f64 build holds.
#[test]
fn far_from_the_origin_the_trot_walks_as_at_the_origin() {
    use quadvtc_physics::single_process::run_custom;
    use quadvtc_physics::sim::WorldSettings;
    let (config, robot) = shipped_for(20.0);
    let speed_over_last_10_s = |start_xy: [f64; 2]| {
        let world = WorldSettings { dt: 1.0 / config.control_rate, start_xy, ..WorldSettings::default() };
        let record = run_custom(&robot, &config, ControllerKind::Vtc, config.posture, world).unwrap();
        let (a, b) = (&record.truth[10_000], record.truth.last().unwrap());
        (b.body_position - a.body_position).xy().norm() / (b.time - a.time)
    };
    let (here, far) = (speed_over_last_10_s([0.0, 0.0]), speed_over_last_10_s([100.0, -100.0]));
    println!("speed over 10..20 s: {here:.4} m/s at the origin, {far:.4} m/s 141 m from it");
    // The speed over 20-s windows of a 300-s trot varies by ±6 % (`long_trot`); f32, 20 m out,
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
    let record = run(&robot, &config, ControllerKind::Vtc).unwrap();
    let ideal = config.gait.ideal_speed();
    let start_height = record.truth[0].body_position.z;
    let walking = (config.startup * 1000.0) as usize..record.truth.len();
    for t in &record.truth[walking.clone()] {
        let (r, p, _) = t.body_attitude.euler_angles();
        assert!(r.abs().max(p.abs()).to_degrees() <= 3.0, "at {:.1} s: roll {:.2}°, pitch {:.2}°", t.time, r.to_degrees(), p.to_degrees());
        assert!((t.body_position.z - start_height).abs() <= 0.01, "at {:.1} s: height {:.4} m", t.time, t.body_position.z);
    }
    for window in (60_000..=300_000).step_by(60_000) {
        let (a, b) = (&record.truth[window - 60_000], &record.truth[window - 1]);
        let speed = (b.body_position - a.body_position).xy().norm() / (b.time - a.time);
        assert!(speed >= 0.8 * ideal, "{:.0}..{:.0} s: {speed:.4} m/s of {ideal}", a.time, b.time);
    }
}

/// How far the drives' damping alone tilts the body when the controller dies, by the phase of
/// the trot at which it dies: `QV_FROM`, `QV_TO`, `QV_EVERY` (ticks), `QV_OUTAGE` (ticks dead).
#[test]
#[ignore]
fn damping_sag_by_phase() {
    use quadvtc_physics::in_process::InProcessStack;
    let (config, robot) = shipped_for(3.0);
    let outage: u64 = std::env::var("QV_OUTAGE").ok().and_then(|s| s.parse().ok()).unwrap_or(48);
    let from: u64 = std::env::var("QV_FROM").ok().and_then(|s| s.parse().ok()).unwrap_or(1800);
    let to: u64 = std::env::var("QV_TO").ok().and_then(|s| s.parse().ok()).unwrap_or(2400);
    let every: usize = std::env::var("QV_EVERY").ok().and_then(|s| s.parse().ok()).unwrap_or(10);
    for kill in (from..to).step_by(every) {
        let mut stack = InProcessStack::new(&robot, &config, ControllerKind::Vtc).unwrap();
        for _ in 0..kill {
            stack.step().unwrap();
        }
        let mut worst: f64 = 0.0;
        for _ in 0..outage + 1 {
            let t = stack.step_without_controller().unwrap();
            let (r, p, _) = t.truth.body_attitude.euler_angles();
            worst = worst.max(r.abs().max(p.abs()).to_degrees());
        }
        println!("kill {kill}: worst tilt over {outage} ticks of damping {worst:.2} deg");
    }
}

/// The worst phase of the sweep above (kill at tick 2026; 500–3000 swept every 5 ticks, every
/// tick near the worst): the number behind `assert_recovered`'s allowance for an outage's
/// damping (tests/src/lib.rs).
#[test]
fn a_controller_dead_for_48_ticks_at_the_worst_phase_lets_the_damping_tilt_the_body_8_degrees() {
    use quadvtc_physics::in_process::InProcessStack;
    let (config, robot) = shipped_for(3.0);
    let mut stack = InProcessStack::new(&robot, &config, ControllerKind::Vtc).unwrap();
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
    let mut stack = InProcessStack::with_world(&robot, &config, ControllerKind::Vtc, world).unwrap();
    let mut heights = Vec::new();
    for tick in 0..2900 {
        let t = stack.step().unwrap();
        if tick >= 2000 {
            heights.push(t.truth.body_position.z);
        }
    }
    let mean = heights.iter().sum::<f64>() / heights.len() as f64;
    let range = heights.iter().cloned().fold(f64::NEG_INFINITY, f64::max) - heights.iter().cloned().fold(f64::INFINITY, f64::min);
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
    assert!((height - reference).abs() < 1e-4 && range < 1e-4 && reference_range < 1e-4, "{height} vs {reference}, ranges {range}, {reference_range}");
    assert!(one_range > 1e-3, "one iteration was seen to bounce by 3.8 mm: {one_range}");
    assert!((one_twice - reference).abs() < 1e-4 && one_twice_range < 1e-4, "one iteration, two stabilization passes: {one_twice} ({one_twice_range}) vs {reference}");
}
