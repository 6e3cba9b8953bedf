//! Tuning aid and regression check: the trot in one process.
use quadvtc_physics::single_process::run;
use quadvtc_shared::config::Config;
use quadvtc_shared::planner::ControlMode;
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

/// The paper's trot in one process (no IPC), both controllers, from ground truth. What holds
/// today is asserted; the paper's attitude bounds (Fig. 19–21) are printed and tracked in
/// docs/control.md until the closed loop meets them.
#[test]
fn trot_in_one_process_walks_without_falling() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let config = Config::load(&root.join("assets/quadvtc.toml")).unwrap();
    let robot = RobotModel::from_urdf_file(&config.urdf).unwrap();
    let ideal = config.gait.ideal_speed() * (config.duration - config.startup);
    for mode in [ControlMode::Vtc, ControlMode::Olc] {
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
        let mode = if v[0] == "olc" { ControlMode::Olc } else { ControlMode::Vtc };
        let mut config = base.clone();
        let gains = quadvtc_shared::config::JointGains { kp: [f(1); 3], kd: [f(2); 3] };
        config.vtc = gains;
        config.olc = gains;
        let posture = PostureGains { kp: f(3), ki: f(4), max_correction: 8f64.to_radians() };
        let world = WorldSettings { dt: 0.001, solver_iterations: f(5) as usize, friction: f(6) };
        let record = quadvtc_physics::single_process::run_custom(&robot, &config, mode, posture, world).unwrap();
        let (pitch_p2p, roll_p2p, pitch_max, roll_max, yaw, travel, rmse) = figures(&record, config.startup);
        println!("{case}: pitch p2p {pitch_p2p:.3} max {pitch_max:.3}, roll p2p {roll_p2p:.3} max {roll_max:.3}, yaw {yaw:.3}, travel {travel:.4}, rmse {rmse:.3}");
    }
}
