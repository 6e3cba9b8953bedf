//! Unit tests of [`super`]: bisection, verdicts, targets, scales, the report.

use super::*;

fn trial(magnitude: f64, survived: bool) -> Trial {
    let verdict = if survived { Verdict::Survived } else { Verdict::Fell };
    Trial { magnitude, verdict, outcome: TrialOutcome::default() }
}

#[test]
fn the_bisection_tries_the_top_then_halves_towards_the_edge() {
    assert_eq!(next_magnitude(1.0, &[], 3), Some(1.0));
    assert_eq!(next_magnitude(1.0, &[trial(1.0, true)], 3), None, "the whole range held");
    let mut trials = vec![trial(1.0, false)];
    let mut tried = Vec::new();
    while let Some(m) = next_magnitude(1.0, &trials, 3) {
        tried.push(m);
        trials.push(trial(m, m <= 0.3));
    }
    assert_eq!(tried, vec![0.5, 0.25, 0.375]);
    assert_eq!(bounds(1.0, &trials), (0.25, Some(0.375)));
}

#[test]
fn shards_split_the_tasks_without_overlap_and_cover_them() {
    let axes = [Axis::PushLateral, Axis::SlopeUp];
    let all = tasks(&axes, 2, (0, 1));
    assert_eq!(all.len(), 2 * PUSH_PHASES + 2);
    let mut joined: Vec<Task> = (0..3).flat_map(|i| tasks(&axes, 2, (i, 3))).collect();
    joined.sort();
    let mut sorted = all.clone();
    sorted.sort();
    assert_eq!(joined, sorted);
}

#[test]
fn the_verdict_names_the_first_criterion_that_fails() {
    let ok = TrialOutcome { travel_share: 0.9, ..Default::default() };
    assert_eq!(ok.judge(Some(3.0)), Verdict::Survived);
    assert_eq!(TrialOutcome { last_outside_band_s: Some(4.2), ..ok.clone() }.judge(Some(3.0)), Verdict::NotRecovered);
    assert_eq!(TrialOutcome { last_outside_band_s: Some(3.9), ..ok.clone() }.judge(Some(3.0)), Verdict::Survived);
    assert_eq!(TrialOutcome { travel_share: 0.7, ..ok.clone() }.judge(None), Verdict::ShortTravel);
    assert_eq!(TrialOutcome { fell_at_s: Some(1.0), ..ok.clone() }.judge(None), Verdict::Fell);
    // On a slope, 3° off the posture reference is the limit; tilting past it outranks travel.
    let tilted = TrialOutcome { off_reference_max_deg: Some(3.01), travel_share: 0.7, ..ok.clone() };
    assert_eq!(tilted.judge(None), Verdict::OffReference);
    assert_eq!(TrialOutcome { off_reference_max_deg: Some(2.99), ..ok.clone() }.judge(None), Verdict::Survived);
    // A world that blew up says nothing of the robot: a fall it caused is not the robot's.
    let diverged = TrialOutcome { diverged_at_s: Some(0.9), fell_at_s: Some(1.0), ..ok.clone() };
    assert_eq!(diverged.judge(None), Verdict::Diverged);
    assert!(Axis::parse("push_sideways").unwrap_err().contains("push_lateral"));
}

#[test]
fn the_table_shows_the_bracket_the_worst_phase_was_bisected_to() {
    let scales =
        Scales { stance_height_m: 0.2, step_height_m: 0.02, mass_kg: 2.0, front_hip_x_m: 0.1, feet_span_x_m: 0.2 };
    let bisection = |axis, phase, survived: f64, failed: Option<f64>| Bisection {
        axis,
        controller: "vtc".into(),
        phase,
        survived,
        failed,
        failed_by: failed.map(|_| Verdict::ShortTravel),
        trials: Vec::new(),
    };
    let campaign = Campaign {
        robot: "r".into(),
        config_crc32: 0,
        controllers: vec!["vtc".into()],
        axes: vec![Axis::StepUp, Axis::PayloadCentre],
        steps: 4,
        duration_s: 10.0,
        scales,
        shard: [0, 1],
        baselines: BTreeMap::new(),
        bisections: vec![bisection(Axis::StepUp, 0, 25.0, Some(27.5)), bisection(Axis::PayloadCentre, 0, 4.0, None)],
    };
    let table = markdown(&campaign);
    // A step's magnitude is in mm: 25 survived, 27.5 failed: 1.250 and 1.375 step heights.
    assert!(table.contains("| 0 | step_up | mm (× step height) | 25.000 | 1.250 | ShortTravel at 1.375 |"), "{table}");
    assert!(table.contains("| ≥ 4.000 | ≥ 2.000 | — |"), "{table}");
}

#[test]
fn the_seeds_table_gives_each_cell_at_each_seed_its_median_spread_and_which_law_is_ahead() {
    let scales =
        Scales { stance_height_m: 0.2, step_height_m: 0.02, mass_kg: 2.0, front_hip_x_m: 0.1, feet_span_x_m: 0.2 };
    // Step up: vtc at 25, 30, 30 mm; olc at 27.5 each time; the range is 80 mm, 4 steps: 5 mm a step.
    let campaign = |vtc: f64, olc: f64| {
        let bisection = |controller: &str, survived: f64| Bisection {
            axis: Axis::StepUp,
            controller: controller.into(),
            phase: 0,
            survived,
            failed: Some(survived + 2.5),
            failed_by: Some(Verdict::Fell),
            trials: Vec::new(),
        };
        Campaign {
            robot: "r".into(),
            config_crc32: 0,
            controllers: vec!["vtc".into(), "olc".into()],
            axes: vec![Axis::StepUp],
            steps: 4,
            duration_s: 10.0,
            scales,
            shard: [0, 1],
            baselines: BTreeMap::new(),
            bisections: vec![bisection("vtc", vtc), bisection("olc", olc)],
        }
    };
    let campaigns = [campaign(25.0, 27.5), campaign(30.0, 27.5), campaign(30.0, 27.5)];
    let table = seeds_markdown(&[1, 2, 3], &campaigns);
    let step = scales.range(Axis::StepUp) / 16.0;
    let spread = (5.0 / step).round();
    assert!(
        table.contains(&format!("| step_up | vtc | 1.250, 1.500, 1.500 | 1.500 | {spread:.0} | 2 of 3 |")),
        "{table}"
    );
    assert!(table.contains("| step_up | olc | 1.375, 1.375, 1.375 | 1.375 | 0 | |"), "{table}");
}
