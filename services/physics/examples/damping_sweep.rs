//! How far the drives' damping alone tilts the body when the controller dies, by the phase of
//! the trot at which it dies: `cargo run --release -p quadvtc-physics --example damping_sweep --
//! FROM TO EVERY OUTAGE` (ticks; defaults 1800 2400 10 48). The worst phase it found is the
//! number behind `assert_recovered`'s allowance for an outage (tests/src/lib.rs) and a test in
//! `tests/trot_in_process.rs`.

use quadvtc_physics::in_process::InProcessStack;
use quadvtc_physics::single_process::shipped_for;
use quadvtc_shared::nodes::ControllerKind;
use std::path::Path;

fn main() {
    let defaults = [1800u64, 2400, 10, 48];
    let names = ["FROM", "TO", "EVERY", "OUTAGE"];
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut v = defaults;
    for (i, a) in args.iter().enumerate().take(4) {
        v[i] = a.parse().unwrap_or_else(|_| fail(&format!("{} '{a}' is not a whole number of ticks", names[i])));
    }
    let [from, to, every, outage] = v;
    if from >= to || every == 0 {
        fail(&format!("FROM {from} must be below TO {to}, and EVERY {every} at least 1"));
    }
    let (config, robot) =
        shipped_for(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../.."), 3.0).unwrap_or_else(|e| fail(&e));
    for kill in (from..to).step_by(every as usize) {
        let mut stack =
            InProcessStack::new(&robot, &config, ControllerKind::VTC).unwrap_or_else(|e| fail(&e.to_string()));
        let mut worst: f64 = 0.0;
        let result = (|| {
            for _ in 0..kill {
                stack.step()?;
            }
            for _ in 0..outage + 1 {
                let t = stack.step_without_controller()?;
                let (r, p, _) = t.truth.body_attitude.euler_angles();
                worst = worst.max(r.abs().max(p.abs()).to_degrees());
            }
            Ok::<(), quadvtc_physics::in_process::InProcessError>(())
        })();
        match result {
            Ok(()) => println!("kill {kill}: worst tilt over {outage} ticks of damping {worst:.2} deg"),
            Err(e) => println!("kill {kill}: {e}"),
        }
    }
}

fn fail(why: &str) -> ! {
    eprintln!("damping_sweep: {why}");
    std::process::exit(2)
}
