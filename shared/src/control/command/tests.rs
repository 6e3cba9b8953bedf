use super::*;

fn limits() -> StepLimits {
    let feet = [Vector2::new(0.1, 0.06), Vector2::new(0.1, -0.06), Vector2::new(-0.1, 0.06), Vector2::new(-0.1, -0.06)];
    StepLimits { max_step: 0.045, step_length: 0.03, nominal_speed: 0.06, stance_time: 0.5, feet }
}

fn settings() -> CommandSettings {
    CommandSettings { timeout: 0.5, ramp: 1.0, max_step_scale: 1.5 }
}

fn walk(vx: f64, vy: f64, yaw_rate: f64) -> Request {
    Request::Walk(BodyVelocity { vx, vy, yaw_rate })
}

#[test]
fn the_gait_speed_steps_exactly_the_gait_step_and_a_turn_steps_around_the_body() {
    let l = limits();
    for leg in LegId::ALL {
        assert_eq!(
            l.step(leg, &BodyVelocity { vx: 0.06, ..BodyVelocity::ZERO }),
            Vector2::new(0.03, 0.0),
            "bit for bit: the paper's run is unchanged"
        );
    }
    // 0.2 rad/s: each foot steps T_st·ω·|r| along the circle about the body origin.
    let w = BodyVelocity { yaw_rate: 0.2, ..BodyVelocity::ZERO };
    for leg in LegId::ALL {
        let (d, r) = (l.step(leg, &w), l.feet[leg as usize]);
        assert!(d.dot(&r).abs() < 1e-15, "tangential");
        assert!((d.norm() - 0.5 * 0.2 * r.norm()).abs() < 1e-15);
    }
    // The front-left foot steps left (+y) when turning left, the front-right one too.
    assert!(l.step(LegId::Lf, &w).x < 0.0 && l.step(LegId::Rf, &w).x > 0.0 && l.step(LegId::Lf, &w).y > 0.0);
}

#[test]
fn a_command_beyond_the_legs_is_scaled_down_as_a_whole() {
    let l = limits();
    let (v, clamped) = l.clamp(&BodyVelocity { vx: 0.3, vy: 0.0, yaw_rate: 0.5 });
    assert!(clamped);
    let longest = LegId::ALL.iter().map(|&leg| l.step(leg, &v).norm()).fold(0.0, f64::max);
    assert!((longest - 0.045).abs() < 1e-12, "{longest}");
    assert!((v.yaw_rate / v.vx - 0.5 / 0.3).abs() < 1e-12, "direction kept");
    assert_eq!(
        l.clamp(&BodyVelocity { vx: 0.06, ..BodyVelocity::ZERO }),
        (BodyVelocity { vx: 0.06, ..BodyVelocity::ZERO }, false)
    );
    let (vx, w) = l.fastest();
    assert!((vx - 0.09).abs() < 1e-12, "{vx}");
    assert!(
        !l.clamp(&BodyVelocity { yaw_rate: w * 0.999, ..BodyVelocity::ZERO }).1
            && l.clamp(&BodyVelocity { yaw_rate: w * 1.001, ..BodyVelocity::ZERO }).1
    );
}

#[test]
fn without_commands_the_gait_walks_at_its_own_speed_from_the_start() {
    let mut f = CommandFollower::new(settings(), limits(), Vec::new());
    for k in 0..3000 {
        let out = f.step(k as f64 * 1e-3, 1e-3);
        assert_eq!(out.velocity, BodyVelocity { vx: 0.06, ..BodyVelocity::ZERO });
        assert!(!out.stand && !out.clamped);
    }
    assert_eq!(f.request().1, CommandSource::Gait);
}

#[test]
fn a_scripted_turn_ramps_in_and_out_and_its_integral_is_what_was_asked() {
    let script = check_script(&[
        ScriptedCommandFile { at_s: 0.0, vx_mps: 0.05, vy_mps: 0.0, yaw_rate_dps: 0.0, stand: false },
        ScriptedCommandFile { at_s: 2.0, vx_mps: 0.05, vy_mps: 0.0, yaw_rate_dps: 15.0, stand: false },
        ScriptedCommandFile { at_s: 8.0, vx_mps: 0.05, vy_mps: 0.0, yaw_rate_dps: 0.0, stand: false },
        ScriptedCommandFile { at_s: 10.0, vx_mps: 0.0, vy_mps: 0.0, yaw_rate_dps: 0.0, stand: true },
    ])
    .unwrap();
    let mut f = CommandFollower::new(settings(), limits(), script);
    let dt = 1e-3;
    let (mut heading, mut stood_at) = (0.0, None);
    for k in 0..13_000 {
        let t = k as f64 * dt;
        let out = f.step(t, dt);
        if k == 0 {
            assert_eq!(out.velocity.vx, 0.05, "the first command, unramped");
        }
        if (2.5..7.0).contains(&t) {
            // Half-way up the ramp at 2.5 s, then steady.
            assert!(out.velocity.yaw_rate <= 15f64.to_radians() + 1e-12);
        }
        heading += out.velocity.yaw_rate * dt;
        if out.stand && stood_at.is_none() {
            stood_at = Some(t);
        }
    }
    assert!((heading.to_degrees() - 90.0).abs() < 0.05, "{}", heading.to_degrees());
    let stood_at = stood_at.expect("stands");
    assert!((stood_at - 11.0).abs() < 2e-3, "stands once the ramp down is over: {stood_at}");
    assert_eq!(f.stats().scripted, 4);
}

#[test]
fn a_live_command_times_out_into_a_stand_and_a_repeat_only_keeps_it_alive() {
    let mut f = CommandFollower::new(settings(), limits(), Vec::new());
    f.step(0.0, 1e-3);
    f.live(0.001, walk(0.04, 0.0, 0.0));
    let mut last = f.step(0.001, 1e-3);
    for k in 2..400 {
        if k % 100 == 0 {
            f.live(k as f64 * 1e-3, walk(0.04, 0.0, 0.0));
        }
        last = f.step(k as f64 * 1e-3, 1e-3);
    }
    assert_eq!(f.stats().timeouts, 0);
    assert_eq!(
        f.drain_events().filter(|e| matches!(e, CommandEvent::Applied { .. })).count(),
        1,
        "repeats are not new commands"
    );
    assert!(last.velocity.vx < 0.06 && last.velocity.vx > 0.04);
    // Silence from 0.3 s: times out after 0.8 s, then ramps down and stands.
    let mut stood = None;
    for k in 400..3000 {
        let out = f.step(k as f64 * 1e-3, 1e-3);
        if out.stand && stood.is_none() {
            stood = Some(k);
        }
    }
    assert_eq!(f.stats().timeouts, 1);
    assert!(f.drain_events().any(|e| matches!(e, CommandEvent::TimedOut { at } if (at - 0.801).abs() < 1e-9)));
    let stood = stood.expect("stands after the timeout") as f64 * 1e-3;
    assert!(stood > 0.8 && stood < 0.8 + 1.0 + 0.01, "{stood}");
    f.live(3.0, walk(f64::NAN, 0.0, 0.0));
    assert_eq!(f.stats().invalid, 1);
}

#[test]
fn script_errors_name_the_entry_and_the_field() {
    let e = |at_s: f64, vx: f64, stand: bool| ScriptedCommandFile {
        at_s,
        vx_mps: vx,
        vy_mps: 0.0,
        yaw_rate_dps: 0.0,
        stand,
    };
    assert_eq!(
        check_script(&[e(1.0, 0.0, false), e(0.5, 0.0, false)]).unwrap_err(),
        "command[1]: at_s = 0.5 comes before the previous command's 1 s (list them in time order)"
    );
    assert!(check_script(&[e(-1.0, 0.0, false)]).unwrap_err().starts_with("command[0]: at_s = -1"));
    assert!(check_script(&[e(0.0, f64::NAN, false)])
        .unwrap_err()
        .contains("vx_mps = NaN is outside the allowed range"));
    assert!(check_script(&[e(0.0, 0.1, true)]).unwrap_err().contains("stand = true with a velocity"));
}
