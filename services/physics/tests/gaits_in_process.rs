//! Gaits other than the trot, from the config's `[gait]`, stepped in one process: they run and
//! put their feet down in their own pattern. No performance bounds: the posture gains and the
//! step are the trot's, tuned for it.

use quadvtc_physics::sim::TruthState;
use quadvtc_physics::single_process::run;
use quadvtc_shared::config::Config;
use quadvtc_shared::nodes::ControllerKind;
use quadvtc_shared::paper::trajectory::{GaitPattern, GaitSchedule};
use quadvtc_shared::robot::{LegId, RobotModel};
use std::path::Path;

fn shipped_with(pattern: GaitPattern, duty: f64, duration: f64) -> (Config, RobotModel) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut config = Config::load(&root.join("assets/quadvtc.toml")).unwrap();
    (config.pattern, config.gait.duty, config.duration) = (pattern, duty, duration);
    let robot = RobotModel::from_urdf_file(&config.urdf).unwrap();
    (config, robot)
}

/// Over the walking ticks after the first cycle: the share of (tick, leg) pairs on which the
/// simulated foot's contact (normal force above 1 N) is what `schedule` plans (stance: on the
/// ground). Swing and stance ends are left out (a quarter of each phase): touch-down and
/// lift-off times move with the body.
fn agreement(truth: &[TruthState], config: &Config, schedule: &GaitSchedule) -> f64 {
    let (swing, period) = (schedule.gait.swing_time(), schedule.gait.period);
    let stance = period - swing;
    let (mut agree, mut all) = (0u32, 0u32);
    for t in truth.iter().filter(|t| t.time >= config.startup + period) {
        for leg in LegId::ALL {
            let cycle = schedule.leg_cycle_time(leg, t.time - config.startup);
            let planned_stance = if (0.25 * swing..0.75 * swing).contains(&cycle) {
                false
            } else if (swing + 0.25 * stance..swing + 0.75 * stance).contains(&cycle) {
                true
            } else {
                continue;
            };
            all += 1;
            agree += u32::from((t.foot_normal_forces[leg as usize] > 1.0) == planned_stance);
        }
    }
    f64::from(agree) / f64::from(all.max(1))
}

/// The sets of legs in the air, in the order the set-points put them there (runs of the same
/// set merged; the stand's "none" left out).
fn swing_sequence(planned: &[[bool; 4]]) -> Vec<Vec<LegId>> {
    let mut sequence: Vec<Vec<LegId>> = Vec::new();
    for swing in planned {
        let legs: Vec<LegId> = LegId::ALL.into_iter().filter(|&l| swing[l as usize]).collect();
        if !legs.is_empty() && sequence.last() != Some(&legs) {
            sequence.push(legs);
        }
    }
    sequence
}

/// A pace and a walk from the config run through the stack's nodes in one process without a
/// panic or a fall, and the planner's set-points lift the legs in the pattern's order. The
/// simulated feet follow the walk's timing (three feet down, statically stable) better than any
/// other pattern's, as the trot's follow the trot's. The pace's do not lift at all on this robot
/// (at mid-swing they still carry 2–8 N): under the joint PD alone the stance legs sag and the
/// swing legs stay loaded, the cause that also keeps the trot's hind feet low (docs/control.md). Only
/// the pace's plan is checked.
#[test]
fn a_pace_and_a_walk_from_the_config_lift_their_legs_in_their_pattern() {
    use LegId::{Lf, Lh, Rf, Rh};
    let patterns = [GaitPattern::Trot, GaitPattern::Pace, GaitPattern::Walk];
    let cases: [(GaitPattern, f64, Vec<Vec<LegId>>, bool); 3] = [
        (GaitPattern::Pace, 0.5, vec![vec![Lf, Lh], vec![Rf, Rh]], false),
        (GaitPattern::Walk, 0.75, vec![vec![Lh], vec![Lf], vec![Rh], vec![Rf]], true),
        (GaitPattern::Trot, 0.5, vec![vec![Lf, Rh], vec![Rf, Lh]], true),
    ];
    for (pattern, duty, cycle, feet_follow) in cases {
        let (config, robot) = shipped_with(pattern, duty, 4.0);
        let record = run(&robot, &config, ControllerKind::VTC).unwrap();
        let lowest = record.truth.iter().map(|t| t.body_position.z).fold(f64::INFINITY, f64::min);
        let tilt = record.truth.iter().map(|t| {
            let (r, p, _) = t.body_attitude.euler_angles();
            r.abs().max(p.abs()).to_degrees()
        });
        let max_tilt = tilt.fold(0.0, f64::max);
        assert!(
            lowest > 0.8 * config.body_height && max_tilt < 30.0,
            "{pattern:?} fell: lowest body {lowest:.3} m, tilt {max_tilt:.1} deg"
        );
        let sequence = swing_sequence(&record.planned_swing);
        let cycles = ((config.duration - config.startup) / config.gait.period).floor() as usize;
        assert!(sequence.len() >= cycles * cycle.len(), "{pattern:?}: {sequence:?}");
        for (k, legs) in sequence.iter().enumerate() {
            assert_eq!(legs, &cycle[k % cycle.len()], "{pattern:?}: swing {k} of {sequence:?}");
        }
        let scores: Vec<(GaitPattern, f64)> = patterns
            .iter()
            .map(|&p| (p, agreement(&record.truth, &config, &GaitSchedule { gait: config.gait, pattern: p })))
            .collect();
        println!("{pattern:?} duty {duty}: the feet's agreement with each pattern's timing {scores:.3?}; lowest body {lowest:.3} m, max tilt {max_tilt:.1} deg");
        if feet_follow {
            let own = scores.iter().find(|s| s.0 == pattern).unwrap().1;
            let best_other = scores.iter().filter(|s| s.0 != pattern).map(|s| s.1).fold(0.0, f64::max);
            assert!(own > best_other + 0.1, "{pattern:?}: the feet follow another pattern's timing better: {scores:?}");
        }
    }
}

/// The stance-load feed-forward carries the body: under the PD law alone the trotting body
/// sags below its planned height until the joints' position errors hold its weight; with the
/// feed-forward carrying the weight the sag is at most half as deep.
#[test]
fn the_stance_load_feed_forward_carries_the_body() {
    let mean_sag = |stance_load: f64| {
        let (mut config, robot) = shipped_with(GaitPattern::Trot, 0.5, 3.0);
        config.stance_load = stance_load;
        let record = run(&robot, &config, ControllerKind::VTC).unwrap();
        let planned = config.body_height + robot.legs[0].foot_radius;
        let walking: Vec<f64> = record
            .truth
            .iter()
            .filter(|t| t.time >= config.startup + 0.5)
            .map(|t| planned - t.body_position.z)
            .collect();
        walking.iter().sum::<f64>() / walking.len() as f64
    };
    let (without, with) = (mean_sag(0.0), mean_sag(1.0));
    println!(
        "mean sag below the planned height: PD alone {:.2} mm, with the feed-forward {:.2} mm",
        without * 1e3,
        with * 1e3
    );
    assert!(without > 0.0 && with.abs() <= 0.5 * without, "sag {without} m without, {with} m with");
}
