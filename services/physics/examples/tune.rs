//! A gain sweep of the trot in one process, printing each case's walk figures:
//! `cargo run --release -p quadvtc-physics --example tune -- "vtc,20,0.3,0.5,4,4,0.9" "olc,20,0.3,0,0,4,0.9"`.
//! Each case is `controller,kp,kd,posture_kp,posture_ki,solver_iterations,friction` (joint gains
//! in N·m/rad and N·m·s/rad on every joint; posture gains in rad/s per rad and 1/s).

use quadvtc_physics::sim::WorldSettings;
use quadvtc_physics::single_process::{run_custom, shipped_for, WalkFigures};
use quadvtc_shared::config::JointGains;
use quadvtc_shared::control::planner::PostureGains;
use quadvtc_shared::nodes::ControllerKind;
use std::path::Path;

fn main() {
    let cases: Vec<String> = std::env::args().skip(1).collect();
    let cases = if cases.is_empty() {
        vec!["vtc,20,0.3,0.5,4,4,0.9".to_string(), "olc,20,0.3,0,0,4,0.9".to_string()]
    } else {
        cases
    };
    let (base, robot) =
        shipped_for(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../.."), 10.0).unwrap_or_else(|e| fail(&e));
    for case in &cases {
        let fields: Vec<&str> = case.split(',').collect();
        if fields.len() != 7 {
            fail(&format!("case '{case}': expected 7 fields (controller,kp,kd,posture_kp,posture_ki,solver_iterations,friction), got {}", fields.len()));
        }
        let number = |i: usize, name: &str| {
            fields[i]
                .parse::<f64>()
                .unwrap_or_else(|_| fail(&format!("case '{case}': {name} '{}' is not a number", fields[i])))
        };
        let mode: ControllerKind =
            fields[0].parse().unwrap_or_else(|e: String| fail(&format!("case '{case}': controller {e}")));
        let mut config = base.clone();
        let gains = JointGains { kp: [number(1, "kp"); 3], kd: [number(2, "kd"); 3] };
        (config.vtc, config.olc) = (gains, gains);
        let posture = PostureGains {
            kp: number(3, "posture_kp"),
            ki: number(4, "posture_ki"),
            max_correction: 8f64.to_radians(),
            ..base.posture
        };
        let world = WorldSettings {
            dt: config.dt(),
            solver_iterations: number(5, "solver_iterations") as usize,
            friction: number(6, "friction"),
            ..WorldSettings::of(&config)
        };
        match run_custom(&robot, &config, mode, posture, world) {
            Ok(record) => match WalkFigures::of(&record, config.startup) {
                Some(f) => println!("{case}: {f}"),
                None => println!("{case}: the run ended before the walk began"),
            },
            Err(e) => println!("{case}: {e}"),
        }
    }
}

fn fail(why: &str) -> ! {
    eprintln!("tune: {why}");
    std::process::exit(2)
}
