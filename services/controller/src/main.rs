//! quadvtc-controller: Sensors and Setpoint in, Command out: one Command answering each Sensors
//! sample, by the VTC law (eq. 32–34), or the safe damping torque.

use anyhow::{anyhow, Result};
use clap::Parser;
use quadvtc_ipc::{monotonic_ns, new_waitset, open_node, serve, wait_until, write_stats, Clock, ControllerKind, Handled, Inbox, LastAnswer, Outbox, Seen, ServiceArgs, TelemetryCounters, TelemetryReporter};
use quadvtc_shared::config::Config;
use quadvtc_shared::controller::{Controller, ControllerMode, RecoveryBlend};
use quadvtc_shared::frozen_sensor::FrozenSensorDetector;
use quadvtc_shared::messages::{mode, Command, Sensors, Setpoint};
use quadvtc_shared::robot::RobotModel;
use quadvtc_shared::vtc::VtcGains;
use std::collections::VecDeque;
use std::time::{Duration, Instant};

#[derive(Parser)]
#[command(name = "quadvtc-controller", about = "quadvtc's VTC controller process (started by `quadvtc run`)")]
struct Args {
    #[command(flatten)]
    service: ServiceArgs,
}

fn main() {
    if let Err(e) = run(Args::parse().service) {
        eprintln!("quadvtc-controller: error: {e:#}");
        std::process::exit(1);
    }
}

/// In real time, a Sensors sample older than this is answered with the newest set-point: short
/// enough that the answer and the physics step still fit in the 1 ms tick.
const REALTIME_SETPOINT_WAIT_NS: u64 = 300_000;

fn run(args: ServiceArgs) -> Result<()> {
    let config = Config::load(&args.config)?;
    let robot = RobotModel::from_urdf_file(&config.urdf)?;
    let gains = match args.controller {
        ControllerKind::Vtc => config.vtc,
        ControllerKind::Olc => config.olc,
    };
    let effort: [f64; 12] = std::array::from_fn(|i| robot.legs[i / 3].effort_limit[i % 3]);
    let mut controller = Controller::new(VtcGains::per_joint_kind(gains.kp, gains.kd, effort), std::array::from_fn(|i| config.safe_kd[i % 3]));

    let node = open_node(&args.run_id, "controller")?;
    let mut command_out = Outbox::<Command>::open(&node)?;
    let mut telemetry = TelemetryReporter::open(&node, "controller", 100)?;
    let peer_timeout = Duration::from_secs_f64(args.peer_timeout);
    wait_until(&args.run_id, "physics to subscribe to Command", peer_timeout, || command_out.subscribers() >= 1)?;
    let setpoint_in = Inbox::<Setpoint>::open(&node)?;
    let sensors_in = Inbox::<Sensors>::open(&node)?;
    let waitset = new_waitset()?;
    let _g1 = waitset.attach_notification(sensors_in.listener()).map_err(|e| anyhow!("waitset: {e:?}"))?;
    let _g2 = waitset.attach_notification(setpoint_in.listener()).map_err(|e| anyhow!("waitset: {e:?}"))?;

    // How often a silent loop looks for a dead peer; a Sensors sample waiting for its set-point
    // asks for its own, precise wake-up (`Handled::wake_by`).
    let poll = Duration::from_millis(100);
    let mut sensors_buf = Vec::with_capacity(16);
    let mut setpoint_buf = Vec::with_capacity(16);
    let mut pending: VecDeque<Sensors> = VecDeque::with_capacity(16);
    let mut setpoints: VecDeque<Setpoint> = VecDeque::with_capacity(16);
    let (mut answered, mut stale_setpoints, mut safe_ticks, mut repeats) = (0u64, 0u64, 0u64, 0u64);
    let mut last_answer = LastAnswer::<Command>::default();
    let (mut watchdog_ticks, mut mode_changes, mut in_safe_mode) = (0u64, 0u64, false);
    let mut last_reaction: Option<u64> = None;
    let mut faults = args.faults_for("controller")?;
    let mut frozen = FrozenSensorDetector::new(config.watchdog_ticks, config.sensors.gyro_noise > 0.0);
    let mut frozen_ticks = 0u64;
    let mut blend = RecoveryBlend::new(config.recovery_blend);
    let first_setpoint_wait_ns = (f64::from(config.watchdog_ticks) / config.control_rate * 1e9) as u64;
    let ended = serve(&args.run_id, &waitset, poll, peer_timeout, || sensors_in.publishers() > 0, || {
        sensors_buf.clear();
        setpoint_buf.clear();
        sensors_in.receive_all(&mut sensors_buf)?;
        setpoint_in.receive_all(&mut setpoint_buf)?;
        pending.extend(sensors_buf.iter().copied());
        for s in &setpoint_buf {
            if setpoints.len() == 16 {
                setpoints.pop_front();
            }
            setpoints.push_back(*s);
        }
        let mut progressed = !sensors_buf.is_empty() || !setpoint_buf.is_empty();
        let mut wake_by = None;
        // Before the first set-point there is no plan to be stale: the planner's first tick (cold
        // caches, first touches of shared memory) may take longer, so wait for it up to the
        // watchdog's ticks; physics's own watchdog stands guard meanwhile.
        let setpoint_wait_ns = if setpoints.is_empty() { first_setpoint_wait_ns } else { REALTIME_SETPOINT_WAIT_NS };
        while let Some(sensors) = pending.front().copied() {
            let tick = sensors.header.tick;
            let waited_too_long = monotonic_ns().saturating_sub(sensors.header.send_time_ns) > setpoint_wait_ns;
            match last_answer.check(tick) {
                Seen::Repeat(answer) => {
                    pending.pop_front();
                    repeats += 1;
                    command_out.send(answer, tick, sensors.header.sim_time)?;
                    progressed = true;
                    continue;
                }
                Seen::Old => {
                    pending.pop_front();
                    progressed = true;
                    continue;
                }
                Seen::New => {}
            }
            let matching = setpoints.iter().rev().find(|p| p.header.tick == tick).copied();
            let setpoint = match (matching, args.clock) {
                (Some(p), _) => Some(p),
                (None, Clock::Realtime) if waited_too_long => {
                    stale_setpoints += 1;
                    setpoints.back().copied()
                }
                _ => None,
            };
            // Watchdog (real time): no set-point at all, or one older than `watchdog_ticks`,
            // gets the safe damping torque rather than tracking a stale target.
            let stale = |p: &Setpoint| tick.saturating_sub(p.header.tick) >= u64::from(config.watchdog_ticks);
            let setpoint = match setpoint {
                Some(p) if args.clock == Clock::Realtime && stale(&p) => None,
                None if args.clock == Clock::Realtime && waited_too_long => None,
                None => {
                    // Real time: wake when the wait for this set-point is over, to the µs.
                    if args.clock == Clock::Realtime {
                        let over_ns = sensors.header.send_time_ns + setpoint_wait_ns;
                        wake_by = Some(Instant::now() + Duration::from_nanos(over_ns.saturating_sub(monotonic_ns())));
                    }
                    break;
                }
                some => some,
            };
            pending.pop_front();
            let start = monotonic_ns();
            let t = sensors.header.sim_time;
            let (torques, m) = match setpoint {
                // A sensor repeating itself bit for bit (a hung sensor board) is stale input: the
                // safe damping torque, on the last rates it reported.
                _ if frozen.frozen(&sensors.gyro, &sensors.accel) => {
                    frozen_ticks += 1;
                    (controller.safe_torque(&sensors.joint_rates), ControllerMode::SafeDamping)
                }
                Some(p) => {
                    let blends_before = blend.blends;
                    let (mut q_desired, rate_desired) = blend.apply(&robot, tick, t, sensors.drives_damping_ticks, &p.q_desired, &p.rate_desired, &sensors.joint_angles);
                    if blend.blends > blends_before {
                        eprintln!("quadvtc-controller: tick {tick}: set-point blended in from the joints over {} s", config.recovery_blend);
                    }
                    if faults.nan_now(t) {
                        q_desired[0] = f64::NAN;
                    }
                    controller.step(&q_desired, &rate_desired, &sensors.joint_angles, &sensors.joint_rates)
                }
                None => {
                    watchdog_ticks += 1;
                    (controller.safe_torque(&sensors.joint_rates), ControllerMode::SafeDamping)
                }
            };
            if (m == ControllerMode::SafeDamping) != in_safe_mode {
                in_safe_mode = m == ControllerMode::SafeDamping;
                mode_changes += 1;
                if in_safe_mode {
                    // Ticks from the newest set-point to this entry into safe mode (none before the
                    // first set-point: at start-up there is no plan yet, nothing went stale).
                    if let Some(newest) = setpoints.back() {
                        last_reaction = Some(tick.saturating_sub(newest.header.tick));
                    }
                }
                eprintln!(
                    "quadvtc-controller: tick {tick}: {}",
                    if in_safe_mode { "safe damping mode (stale or bad inputs)" } else { "tracking again" }
                );
            }
            if m == ControllerMode::SafeDamping {
                safe_ticks += 1;
            }
            let command = Command {
                torques,
                mode: match (m, setpoint) {
                    (ControllerMode::Tracking, Some(p)) => p.mode,
                    _ => mode::SAFE,
                },
                answers_sensors_seq: sensors.header.seq,
                ..Default::default()
            };
            if let Some(delay) = faults.delay_now(t) {
                std::thread::sleep(delay);
            }
            command_out.send_unless_dropped(command, tick, sensors.header.sim_time, &mut faults)?;
            last_answer.record(tick, command);
            answered += 1;
            let counters = TelemetryCounters {
                received: sensors_in.received() + setpoint_in.received(),
                late: stale_setpoints,
                seq_gaps: sensors_in.seq_gaps() + setpoint_in.seq_gaps(),
                safe: safe_ticks,
                ..Default::default()
            };
            telemetry.tick(tick, sensors.header.sim_time, monotonic_ns() - start, counters)?;
            progressed = true;
        }
        Ok(Handled { progressed, wake_by })
    })?;
    write_stats(
        &args.run_dir,
        "controller.stats.json",
        serde_json::json!({
            "service": "controller",
            "ended": format!("{ended:?}"),
            "commands_sent": answered,
            "sensors_received": sensors_in.received(),
            "sensors_seq_gaps": sensors_in.seq_gaps(),
            "setpoints_received": setpoint_in.received(),
            "setpoint_seq_gaps": setpoint_in.seq_gaps(),
            "stale_setpoints": stale_setpoints,
            "safe_ticks": safe_ticks,
            "non_finite_ticks": controller.non_finite_ticks,
            "repeated_inputs": repeats,
            "watchdog_ticks": watchdog_ticks,
            "mode_changes": mode_changes,
            "safe_reaction_ticks": last_reaction,
            "frozen_sensor_ticks": frozen_ticks,
            "recovery_blends": blend.blends,
            "faults_applied": faults.applied,
            "mean_compute_us": telemetry.mean_compute_us(),
        }),
    )?;
    Ok(())
}
