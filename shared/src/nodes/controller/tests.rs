use super::*;
use crate::control::laws::JointInputs;
use crate::data::messages::Header;
use std::path::Path;

const MS: u64 = 1_000_000;
/// The set-point wait of the shipped config's 1 kHz.
const SETPOINT_WAIT_NS: u64 = 300_000;

#[test]
fn the_set_point_wait_is_a_part_of_the_period_at_any_rate() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let config = Config::load(&root.join("assets/quadvtc.toml")).unwrap();
    let robot = RobotModel::from_urdf_file(&config.urdf).unwrap();
    for (rate_hz, wait_ns) in [(1000.0, SETPOINT_WAIT_NS), (250.0, 1_200_000), (5000.0, 60_000)] {
        let node = ControllerNode::new(
            &Config { control_rate: rate_hz, ..config.clone() },
            &robot,
            ControllerKind::VTC,
            Clock::Realtime,
        );
        assert_eq!(node.setpoint_wait_ns, wait_ns, "at {rate_hz} Hz");
        assert!(node.setpoint_wait_ns < node.period_ns);
    }
}

fn setup(clock: Clock) -> (ControllerNode, Config) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let config = Config::load(&root.join("assets/quadvtc.toml")).unwrap();
    let robot = RobotModel::from_urdf_file(&config.urdf).unwrap();
    (ControllerNode::new(&config, &robot, ControllerKind::VTC, clock), config)
}

/// Sensors of `tick`, sent at `tick` ms, the joints at `q` and still, a live (noisy) IMU.
fn sensors(tick: u64, q: [f64; 12]) -> Sensors {
    let header = Header { seq: tick, tick, sim_time: tick as f64 * 1e-3, send_time_ns: tick * MS };
    Sensors {
        header,
        joint_angles: q,
        joint_rates: [0.1; 12],
        gyro: [1e-3 * tick as f64, 0.0, 0.0],
        accel: [0.0, 0.0, 9.81],
        ..Default::default()
    }
}

fn setpoint(tick: u64, q: [f64; 12]) -> Setpoint {
    Setpoint {
        header: Header { seq: tick, tick, sim_time: tick as f64 * 1e-3, send_time_ns: tick * MS },
        q_desired: q,
        mode: Mode::Walk.wire(),
        ..Default::default()
    }
}

fn step(node: &mut ControllerNode, now_ns: u64) -> (Vec<ControllerAnswer>, Option<u64>) {
    let mut out = Vec::new();
    let wake = node.step(now_ns, &mut out, &mut |_, _| {});
    (out, wake)
}

const Q: [f64; 12] = [0.0, 0.5, -1.0, 0.0, 0.5, -1.0, 0.0, 0.5, -1.0, 0.0, 0.5, -1.0];

#[test]
fn a_tick_is_answered_by_the_vtc_law_and_a_repeat_from_the_cache() {
    let (mut node, _) = setup(Clock::Lockstep);
    let mut q_d = Q;
    q_d[1] += 0.1;
    node.sensors(sensors(0, Q));
    assert!(step(&mut node, 0).0.is_empty(), "lockstep waits for the set-point");
    node.setpoint(setpoint(0, q_d));
    let (out, wake) = step(&mut node, 10 * MS);
    assert_eq!((out.len(), wake), (1, None));
    let c = out[0].sample;
    assert_eq!(c.mode, Mode::Walk.wire());
    // kp·Δq − kd·q̇ on the hip-pitch joint (eq. 32–34), same as the law stepped alone.
    let (zeros, rate) = ([0.0; 12], [0.1; 12]);
    let inputs = JointInputs {
        q_desired: &q_d,
        rate_desired: &zeros,
        torque_ff: &zeros,
        q: &Q,
        rate: &rate,
        standing_on_command: false,
    };
    let (expected, _) = node.controller.step(&inputs);
    assert_eq!(c.torques, expected);
    assert!(c.torques[1] > 0.0);
    node.sensors(sensors(0, Q));
    let (again, _) = step(&mut node, 11 * MS);
    assert_eq!((again[0].sample, again[0].repeat), (c, true));
    assert_eq!((node.stats().commands_sent, node.stats().repeated_inputs), (1, 1));
}

#[test]
fn real_time_waits_for_its_set_point_until_the_wait_is_over_then_takes_the_newest() {
    let (mut node, _) = setup(Clock::Realtime);
    node.setpoint(setpoint(9, Q));
    node.sensors(sensors(10, Q));
    let (out, wake) = step(&mut node, 10 * MS + 100_000);
    assert!(out.is_empty());
    assert_eq!(wake, Some(10 * MS + SETPOINT_WAIT_NS));
    let (out, wake) = step(&mut node, 10 * MS + SETPOINT_WAIT_NS + 1);
    assert_eq!((out.len(), out[0].sample.mode), (1, Mode::Walk.wire()));
    assert_eq!(
        wake,
        Some(11 * MS + SETPOINT_WAIT_NS),
        "then by the next tick's deadline, unless a set-point wakes it first"
    );
    let (out, wake) = step(&mut node, 12 * MS);
    assert!(out.is_empty());
    assert_eq!(wake, Some(12 * MS + SETPOINT_WAIT_NS), "physics late: look again a wait from now");
    assert_eq!(node.stats().stale_setpoints, 1);
}

#[test]
fn a_set_point_watchdog_ticks_old_gets_the_damping_torque() {
    let (mut node, config) = setup(Clock::Realtime);
    let old = 10 - u64::from(config.watchdog_ticks);
    node.setpoint(setpoint(old, Q));
    node.sensors(sensors(10, Q));
    let (out, _) = step(&mut node, 11 * MS);
    let c = out[0].sample;
    assert_eq!(c.mode, Mode::Safe.wire());
    // τ = −Kd·q̇ per joint kind.
    for i in 0..12 {
        assert!((c.torques[i] + config.safe_kd[i % 3] * 0.1).abs() < 1e-12, "{i}: {}", c.torques[i]);
    }
    let s = node.stats();
    assert_eq!(
        (s.watchdog_safe_ticks, s.safe_ticks, s.safe_reaction_ticks),
        (1, 1, Some(u64::from(config.watchdog_ticks)))
    );
    assert_eq!(s.safe_reaction_answered_ticks, Some(1), "only tick 10 was answered past set-point {old}");
    assert_eq!(node.drain_events().collect::<Vec<_>>(), vec![ControllerEvent::SafeMode { tick: 10, entered: true }]);
}

#[test]
fn a_stalled_controller_that_skips_a_tick_still_damps_on_the_first_tick_past_the_watchdog() {
    let (mut node, config) = setup(Clock::Realtime);
    let w = u64::from(config.watchdog_ticks);
    let newest = 100;
    node.setpoint(setpoint(newest, Q));
    node.sensors(sensors(newest, Q));
    step(&mut node, newest * MS + 1);
    // Set-points stop; ticks newest+1 .. newest+w-1 are answered on the newest (stale), then
    // the process stalls and finds two Sensors waiting: it answers only the newer one.
    for tick in newest + 1..newest + w {
        node.sensors(sensors(tick, Q));
        let (out, _) = step(&mut node, tick * MS + SETPOINT_WAIT_NS + 1);
        assert_eq!(out[0].sample.mode, Mode::Walk.wire(), "tick {tick}");
    }
    node.sensors(sensors(newest + w, Q));
    node.sensors(sensors(newest + w + 1, Q));
    let (out, _) = step(&mut node, (newest + w + 1) * MS + SETPOINT_WAIT_NS + 1);
    assert_eq!((out.len(), out[0].tick, out[0].sample.mode), (1, newest + w + 1, Mode::Safe.wire()));
    let s = node.stats();
    assert_eq!((s.skipped_ticks, s.safe_reaction_ticks, s.safe_reaction_answered_ticks), (1, Some(w + 1), Some(w)));
}

#[test]
fn a_real_time_runs_first_ticks_wait_for_their_own_set_points_without_deadline_or_watchdog() {
    let (mut node, _) = setup(Clock::Realtime);
    let late = 20 * MS;
    for tick in 0..REALTIME_WARMUP_TICKS {
        node.sensors(sensors(tick, Q));
        let (out, wake) = step(&mut node, tick * MS + late);
        assert!(out.is_empty() && wake.is_none(), "tick {tick}: waits for its set-point, on no deadline");
        node.setpoint(setpoint(tick, Q));
        let (out, _) = step(&mut node, tick * MS + late + 1);
        assert_eq!((out.len(), out[0].tick, out[0].sample.mode), (1, tick, Mode::Walk.wire()));
    }
    let s = *node.stats();
    assert_eq!((s.safe_ticks, s.stale_setpoints, s.recovery_blends), (0, 0, 0), "a slow start is not an outage");
    // From then on, real time: the deadline, then the newest set-point.
    let tick = REALTIME_WARMUP_TICKS;
    node.sensors(sensors(tick, Q));
    let (out, wake) = step(&mut node, tick * MS + 1);
    assert!(out.is_empty());
    assert_eq!(wake, Some(tick * MS + SETPOINT_WAIT_NS));
    let (out, _) = step(&mut node, tick * MS + SETPOINT_WAIT_NS + 1);
    assert_eq!((out[0].sample.mode, node.stats().stale_setpoints), (Mode::Walk.wire(), 1));
}

#[test]
fn the_first_set_point_of_a_controller_joining_a_run_may_take_the_watchdogs_ticks() {
    let (mut node, config) = setup(Clock::Realtime);
    let joined = 500;
    node.sensors(sensors(joined, Q));
    let first_wait = u64::from(config.watchdog_ticks) * MS;
    let (out, wake) = step(&mut node, joined * MS + SETPOINT_WAIT_NS * 2);
    assert!(out.is_empty());
    assert_eq!(wake, Some(joined * MS + first_wait));
    node.setpoint(setpoint(joined, Q));
    let (out, _) = step(&mut node, joined * MS + first_wait - 1);
    assert_eq!(out[0].sample.mode, Mode::Walk.wire());
    assert_eq!(node.stats().safe_ticks, 0);
}

#[test]
fn a_frozen_imu_is_answered_with_the_damping_torque_once_it_repeats_for_the_watchdogs_ticks() {
    let (mut node, config) = setup(Clock::Lockstep);
    let mut safe_from = None;
    for tick in 0..10 {
        let mut s = sensors(tick, Q);
        s.gyro = [0.01, 0.02, 0.03];
        node.sensors(s);
        node.setpoint(setpoint(tick, Q));
        let (out, _) = step(&mut node, tick * MS);
        if out[0].sample.mode == Mode::Safe.wire() && safe_from.is_none() {
            safe_from = Some(tick);
        }
    }
    assert_eq!(safe_from, Some(u64::from(config.watchdog_ticks)));
    assert_eq!(node.stats().frozen_sensor_ticks, 10 - u64::from(config.watchdog_ticks));
}

#[test]
fn a_controller_joining_a_run_blends_its_set_point_in_from_the_joints() {
    let (mut node, _) = setup(Clock::Lockstep);
    let mut far = Q;
    far[2] -= 0.4;
    node.sensors(sensors(500, Q));
    node.setpoint(setpoint(500, far));
    let (out, _) = step(&mut node, 500 * MS);
    // At the blend's start the set-point is where the joints are: no pull towards `far`.
    let (zeros, rate) = ([0.0; 12], [0.1; 12]);
    let inputs = JointInputs {
        q_desired: &Q,
        rate_desired: &zeros,
        torque_ff: &zeros,
        q: &Q,
        rate: &rate,
        standing_on_command: false,
    };
    let (at_the_joints, _) = node.controller.step(&inputs);
    for (got, want) in out[0].sample.torques.iter().zip(&at_the_joints) {
        assert!((got - want).abs() < 1e-6, "{:?} against {at_the_joints:?}", out[0].sample.torques);
    }
    assert_eq!(node.stats().recovery_blends, 1);
    assert!(matches!(node.drain_events().next(), Some(ControllerEvent::Blended { tick: 500, .. })));
}

#[test]
fn a_corrupted_set_point_is_caught_as_non_finite_and_damped() {
    let (mut node, _) = setup(Clock::Lockstep);
    node.sensors(sensors(0, Q));
    node.setpoint(setpoint(0, Q));
    let mut out = Vec::new();
    node.step(0, &mut out, &mut |_, p| p.q_desired[0] = f64::NAN);
    assert_eq!(out[0].sample.mode, Mode::Safe.wire());
    assert_eq!((node.stats().non_finite_ticks, node.stats().safe_ticks), (1, 1));
}

#[test]
fn after_a_fall_the_planner_asks_for_damping_and_gets_it_without_a_safe_mode() {
    let (mut node, config) = setup(Clock::Lockstep);
    let mut crouch = setpoint(0, Q);
    crouch.mode = Mode::Crouch.wire();
    node.setpoint(crouch);
    node.sensors(sensors(0, Q));
    let (out, _) = step(&mut node, MS);
    // Folding is tracked: the law's torque, the mode passed on.
    assert_eq!(out[0].sample.mode, Mode::Crouch.wire());
    let mut damp = setpoint(1, [0.4; 12]);
    damp.mode = Mode::Damp.wire();
    node.setpoint(damp);
    node.sensors(sensors(1, Q));
    let (out, _) = step(&mut node, 2 * MS);
    let c = out[0].sample;
    assert_eq!(c.mode, Mode::Damp.wire());
    // τ = −Kd·q̇ whatever the set-point's angles.
    for i in 0..12 {
        assert!((c.torques[i] + config.safe_kd[i % 3] * 0.1).abs() < 1e-12, "{i}: {}", c.torques[i]);
    }
    assert_eq!((node.stats().fallen_damping_ticks, node.stats().safe_ticks, node.stats().mode_changes), (1, 0, 0));
}
