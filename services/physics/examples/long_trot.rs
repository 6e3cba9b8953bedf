//! A long trot in one process, for the drift over minutes (heading, speed, height), printed every
//! 20 s: `cargo run --release -p quadvtc-physics --example long_trot -- 300` (seconds).

use quadvtc_physics::single_process::{run, shipped_for};
use quadvtc_shared::nodes::ControllerKind;
use std::path::Path;

fn main() {
    let seconds: f64 = match std::env::args().nth(1).map(|s| s.parse::<f64>()) {
        None => 300.0,
        Some(Ok(s)) if s.is_finite() && (20.0..=3600.0).contains(&s) => s,
        Some(_) => {
            eprintln!("long_trot: the duration must be a number of seconds in [20, 3600]");
            std::process::exit(2)
        }
    };
    let (config, robot) =
        shipped_for(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../.."), seconds).unwrap_or_else(|e| {
            eprintln!("long_trot: {e}");
            std::process::exit(1)
        });
    let record = run(&robot, &config, ControllerKind::VTC).unwrap_or_else(|e| {
        eprintln!("long_trot: {e}");
        std::process::exit(1)
    });
    let every = (20.0 / config.dt()).round() as usize;
    println!("    t      x      y      z   roll  pitch  yaw_true yaw_est  speed (m/s over the last 20 s)");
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
