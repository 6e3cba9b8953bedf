//! Unit tests of [`super`]: landing, touch-down, reaching down, the height loop, the start ramp.
use super::*;
use crate::paper::trajectory::QuinticGait;

fn schedule() -> GaitSchedule {
    GaitSchedule::trot(QuinticGait { step_length: 0.04, step_height: 0.02, period: 0.4, duty: 0.5 })
}

fn settings() -> PlacementSettings {
    PlacementSettings {
        mode: PlacementMode::Placed,
        feedback: 0.1,
        reach_down_speed: 0.2,
        reach_down_limit: 0.03,
        touch_down_grace: 0.01,
        height_time_constant: 0.4,
        max_offset: 0.2,
        landing_rate: 0.5,
        stance_follow: 0.0,
    }
}

fn legs(contact: [bool; 4]) -> [LegInput; 4] {
    contact.map(|contact| LegInput { step: Vector2::new(0.04, 0.0), contact })
}

/// Runs `ticks` ticks of 1 ms from gait time `from`, contacts from `contact(leg, t)`.
fn run(
    f: &mut Footholds,
    from: f64,
    ticks: usize,
    error: Vector2<f64>,
    contact: impl Fn(usize, f64, &FootPlan) -> bool,
) -> Vec<[FootPlan; 4]> {
    run_with_height(f, from, ticks, error, |_| 0.0, contact)
}

fn run_with_height(
    f: &mut Footholds,
    from: f64,
    ticks: usize,
    error: Vector2<f64>,
    height_error: impl Fn(f64) -> f64,
    contact: impl Fn(usize, f64, &FootPlan) -> bool,
) -> Vec<[FootPlan; 4]> {
    let sched = schedule();
    let mut last = [FootPlan::default(); 4];
    let mut out = Vec::new();
    for k in 0..ticks {
        let t = from + k as f64 * 1e-3;
        let c = [0, 1, 2, 3].map(|i| contact(i, t, &last[i]));
        last = f.step(&sched, t, &legs(c), error, height_error(t), 1e-3);
        out.push(last);
    }
    out
}

/// On the ground when its offset is at or below height `z` (m) and not rising.
fn ground_at(z: f64) -> impl Fn(usize, f64, &FootPlan) -> bool {
    // The swing's last tick is a fraction of a µm above its end.
    move |_, _, p| p.offset.z <= z + 1e-6 && p.velocity.z <= 1e-9
}

#[test]
fn on_level_ground_at_the_commanded_speed_a_foot_lands_on_the_neutral_point_and_stands_at_body_speed() {
    let mut f = Footholds::new(settings());
    let plans = run(&mut f, 0.0, 800, Vector2::zeros(), ground_at(0.0));
    // lf swings over [0, 0.2) of each 0.4-s cycle; at 0.2 s it lands on step/2 = 20 mm.
    let landed = plans[200][0];
    assert!(!landed.swing);
    // (Within the one tick it may have stood: 0.2 mm.)
    assert!((landed.offset.x - 0.02).abs() < 2.1e-4 && landed.offset.z.abs() < 1e-6, "{:?}", landed.offset);
    assert_eq!(f.stats().late_touch_downs, 0);
    // Stance: −step/T_st = −0.2 m/s, constant (no zero-speed ends).
    for k in [201, 300, 399] {
        assert!((plans[k][0].velocity.x + 0.2).abs() < 1e-9, "{k}: {:?}", plans[k][0].velocity);
    }
    assert!((plans[399][0].offset.x + 0.02).abs() < 1e-3, "{:?}", plans[399][0].offset);
    assert_eq!(f.stats().late_touch_downs, 0);
}

#[test]
fn the_stance_feet_give_way_to_their_share_of_the_velocity_error() {
    // The body 0.1 m/s faster forward and 0.04 m/s to the left than commanded.
    let error = Vector2::new(0.1, 0.04);
    for share in [0.0, 0.25, 1.0] {
        let mut f = Footholds::new(PlacementSettings { stance_follow: share, ..settings() });
        let plans = run(&mut f, 0.0, 400, error, ground_at(0.0));
        // lf stands over [0.2, 0.4): −step/T_st less the share of the error.
        for k in [250, 399] {
            let v = plans[k][0].velocity;
            assert!((v.x - (-0.2 - share * 0.1)).abs() < 1e-9, "share {share}, {k}: {v:?}");
            assert!((v.y - (-share * 0.04)).abs() < 1e-9, "share {share}, {k}: {v:?}");
        }
    }
}

#[test]
fn from_a_stand_the_stance_feet_take_up_the_body_speed_over_the_first_stance() {
    let mut f = Footholds::new(settings());
    let plans = run(&mut f, 0.0, 250, Vector2::zeros(), ground_at(0.0));
    // rf stands over [0, 0.2): −0.2 m/s times the share of the first stance walked.
    for k in [0usize, 49, 99, 149] {
        let expected = -0.2 * (k + 1) as f64 * 1e-3 / 0.2;
        assert!((plans[k][1].velocity.x - expected).abs() < 1e-9, "{k}: {:?}", plans[k][1].velocity);
    }
    // A stand held on command starts it again.
    f.holding();
    let after = f.step(&schedule(), 0.25, &legs([true; 4]), Vector2::zeros(), 0.0, 1e-3);
    assert!((after[0].velocity.x + 0.2 * 1e-3 / 0.2).abs() < 1e-9, "{:?}", after[0].velocity);
}

/// lf's plans over 600 ticks of level ground, the velocity error `error` from tick 150 (three
/// quarters into its first swing) on.
fn with_error_from_mid_swing(error: Vector2<f64>) -> Vec<FootPlan> {
    let (mut f, sched) = (Footholds::new(settings()), schedule());
    let contact = ground_at(0.0);
    let mut last = [FootPlan::default(); 4];
    let mut out = Vec::new();
    for k in 0..600 {
        let t = k as f64 * 1e-3;
        let c = [0, 1, 2, 3].map(|i| contact(i, t, &last[i]));
        let e = if k >= 150 { error } else { Vector2::zeros() };
        last = f.step(&sched, t, &legs(c), e, 0.0, 1e-3);
        out.push(last[0]);
    }
    out
}

#[test]
fn late_in_a_swing_its_landing_point_moves_along_the_heading_at_the_landing_rate_and_sideways_at_once() {
    // 0.5 m/s of error each way, a lead of 0.2 s: a correction of 100 mm each way.
    let sideways = with_error_from_mid_swing(Vector2::new(0.0, 0.5));
    let both = with_error_from_mid_swing(Vector2::new(0.5, 0.5));
    for k in [150usize, 160, 190] {
        // Sideways the whole correction at once; along the heading 0.5 m/s · the time since.
        assert!((both[k].landing.y - 0.1).abs() < 1e-9, "{k}: {:?}", both[k].landing);
        let along = both[k].landing.x - sideways[k].landing.x;
        assert!((along - 0.5e-3 * (k - 149) as f64).abs() < 1e-9, "{k}: {along}");
    }
    // The next swing (lf's from 0.4 s) takes the whole correction from its lift-off.
    let along = both[410].landing.x - sideways[410].landing.x;
    assert!((along - 0.1).abs() < 1e-9, "{along}");
    // So the swing's target moves no more than its landing point did in that tick (without the
    // limit it jumped 0.9 of the 100 mm).
    let jump = both[150].offset.x - sideways[150].offset.x;
    assert!(jump > 0.0 && jump <= 0.5e-3, "the swing's target moved {jump} m in one tick");
}

#[test]
fn a_velocity_error_moves_the_landing_point_by_the_lead() {
    let mut f = Footholds::new(settings());
    let error = Vector2::new(0.0, 0.5);
    let plans = run(&mut f, 0.0, 200, error, ground_at(0.0));
    // Lead: T_st/2 + k = 0.1 + 0.1 s; 0.5 m/s sideways: 100 mm to the left.
    assert!((plans[150][0].landing.y - 0.1).abs() < 1e-9, "{:?}", plans[150][0].landing);
    // And no more than max_offset.
    let mut g = Footholds::new(PlacementSettings { max_offset: 0.05, ..settings() });
    let plans = run(&mut g, 0.0, 200, error, ground_at(0.0));
    assert!((plans[150][0].landing.y - 0.05).abs() < 1e-9);
}

#[test]
fn a_swing_that_meets_ground_early_stands_there() {
    let mut f = Footholds::new(settings());
    // A step 15 mm up under lf, met in the falling half of its swing.
    let plans = run(&mut f, 0.0, 400, Vector2::zeros(), |leg, _, p| {
        if leg == 0 {
            p.offset.z <= 0.015 && p.velocity.z < 0.0
        } else {
            p.offset.z <= 1e-9
        }
    });
    assert_eq!(f.stats().early_touch_downs, 1);
    // It stands where it met the step, then goes to the stance feet's level (time constant
    // a quarter of the stance: 50 ms).
    let touched = plans.iter().position(|p| !p[0].swing && p[0].offset.z > 0.01).unwrap();
    assert!(touched < 200, "{touched}");
    let later = plans[touched + 50][0];
    assert!(!later.swing && later.offset.z < plans[touched][0].offset.z * 0.6, "{:?}", later);
}

#[test]
fn a_swing_that_finds_no_ground_reaches_down_to_its_limit() {
    let mut f = Footholds::new(settings());
    // A hole under lf: no contact ever; the others on the ground.
    let plans = run(&mut f, 0.0, 400, Vector2::zeros(), |leg, _, p| leg != 0 && p.offset.z <= 1e-6);
    assert_eq!(f.stats().late_touch_downs, 0);
    // 0.2 m/s down for 0.15 s, but no further than 30 mm.
    let z = plans[390][0].offset.z;
    assert!((z + 0.03).abs() < 1e-6, "{z}");
    assert!(plans[390][0].swing && matches!(f.phase[0], LegPhase::Reaching { .. }));
    // Found at 20 mm down: it stands there, backed up by the lag's worth of reach (0.2 m/s ·
    // 10 ms), then goes to the stance feet's level.
    let mut g = Footholds::new(settings());
    let plans = run(&mut g, 0.0, 400, Vector2::zeros(), |leg, _, p| p.offset.z <= if leg == 0 { -0.02 } else { 1e-6 });
    assert_eq!(g.stats().late_touch_downs, 1);
    let first = plans.iter().position(|p| !p[0].swing && p[0].offset.z < -0.005).unwrap();
    assert!((plans[first][0].offset.z + 0.018).abs() < 5e-4, "{:?}", plans[first][0].offset);
    assert!(g.phase[0] == LegPhase::Stance && g.offset[0].z > plans[first][0].offset.z, "{:?}", g.offset[0]);
}

#[test]
fn the_hermite_meets_its_ends_and_its_velocity_is_its_derivative() {
    let (p0, v0, p1, v1) = (
        Vector3::new(0.1, -0.2, 0.0),
        Vector3::new(-0.3, 0.0, 0.1),
        Vector3::new(0.5, 0.1, 0.2),
        Vector3::new(0.2, 0.4, 0.0),
    );
    let d = 0.25;
    let (a, va) = hermite(p0, v0, p1, v1, 0.0, d);
    let (b, vb) = hermite(p0, v0, p1, v1, 1.0, d);
    assert!((a - p0).norm() < 1e-15 && (va - v0).norm() < 1e-12 && (b - p1).norm() < 1e-15 && (vb - v1).norm() < 1e-12);
    for s in [0.1, 0.37, 0.8] {
        let h = 1e-6;
        let numeric = (hermite(p0, v0, p1, v1, s + h, d).0 - hermite(p0, v0, p1, v1, s - h, d).0) / (2.0 * h * d);
        assert!((numeric - hermite(p0, v0, p1, v1, s, d).1).norm() < 1e-6, "{s}");
    }
}

#[test]
fn a_body_too_low_lowers_the_stance_feet_and_a_swing_lands_where_they_are() {
    let mut f = Footholds::new(settings());
    // The body 10 mm low over the first 0.2 s: the stance pair (rf, lh) go down at 10 mm / 0.4 s.
    let plans = run_with_height(&mut f, 0.0, 200, Vector2::zeros(), |_| -0.01, |leg, _, _| leg == 1 || leg == 2);
    let z = plans[199][1].offset.z;
    assert!((z + 0.01 * 0.2 / 0.4).abs() < 2e-5, "{z}");
    assert_eq!(plans[199][1].offset.z, plans[199][2].offset.z);
    // lf and rh land at their level.
    assert!((plans[199][0].landing.z - z).abs() < 1e-4, "{:?}", plans[199][0].landing);
}
