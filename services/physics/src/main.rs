//! quadvtc-physics: steps the rapier3d robot; publishes Sensors and Truth each tick, takes Command.
//!
//! Lockstep: publish Sensors k, wait for the Command answering k, step. Realtime: step on absolute
//! 1 ms deadlines with the newest Command, counting late and missed ones; a physics that fell
//! behind its schedule moves the schedule (a counted slip) rather than racing through missed
//! deadlines.

use anyhow::{anyhow, Context, Result};
use clap::Parser;
use quadvtc_ipc::{dead_peers, monotonic_ns, new_waitset, open_node, wait_for_optional_peer, wait_once, wait_precisely, wait_until, write_node_stats, Clock, Inbox, Outbox, PreciseTimer, ServiceArgs, TelemetryCounters, TelemetryReporter, Wake};
use quadvtc_physics::sensors::SensorModel;
use quadvtc_physics::sim::{Simulation, WorldSettings};
use quadvtc_physics::truth_log::TruthLog;
use quadvtc_shared::config::Config;
use quadvtc_shared::messages::{Command, Sensors, Truth};
use quadvtc_shared::nodes::Drives;
use quadvtc_shared::robot::RobotModel;
use std::time::{Duration, Instant};

#[derive(Parser)]
#[command(name = "quadvtc-physics", about = "quadvtc's physics process (started by `quadvtc run`)")]
struct Args {
    #[command(flatten)]
    service: ServiceArgs,
}

fn main() {
    if let Err(e) = run(Args::parse().service) {
        eprintln!("quadvtc-physics: error: {e:#}");
        std::process::exit(1);
    }
}

/// In real time, a tick that starts more than this many periods after its place in the schedule
/// moves the schedule instead (a slip): see the loop. Shorter lateness is caught up by stepping
/// on (each catch-up tick still waits for its answer, see [`LATE_ANSWER_PERIODS`]): slipping on a
/// tick or two of lateness would run the simulated world slower than real time.
const SLIP_AFTER_PERIODS: f64 = 10.0;

/// In real time, how long a tick that starts after its deadline (catching up) still waits for its
/// answer, in periods. Catching up without waiting would leave each catch-up tick unanswered: on
/// one core with every control process at the same SCHED_FIFO priority, physics would not even
/// yield for the chain to run, and three such ticks are a watchdog episode (the drives damp). A
/// healthy chain answers in a fraction of this; a silent one costs it only until the watchdog
/// finds the commands missing.
const LATE_ANSWER_PERIODS: f64 = 0.5;

fn run(args: ServiceArgs) -> Result<()> {
    let config = Config::load(&args.config)?;
    let robot = RobotModel::from_urdf_file(&config.urdf)?;
    let dt = 1.0 / config.control_rate;
    let duration = args.duration.unwrap_or(config.duration);
    let q0 = quadvtc_physics::nominal_joint_angles(&robot, config.body_height)?;
    let mut sim = Simulation::new(&robot, WorldSettings { dt, ..WorldSettings::default() }, config.body_height, &q0)?;
    let mut sensor_model = SensorModel::new(config.sensors, dt);
    let mut truth_log = TruthLog::create(&args.run_dir.join("truth.csv"))?;

    let node = open_node(&args.run_id, "physics")?;
    let command_in = Inbox::<Command>::open(&node)?;
    let mut sensors_out = Outbox::<Sensors>::open(&node)?;
    let mut truth_out = Outbox::<Truth>::open(&node)?;
    let mut telemetry = TelemetryReporter::open(&node, "physics", 100)?;
    let waitset = new_waitset()?;
    let _guard = waitset.attach_notification(command_in.listener()).map_err(|e| anyhow!("waitset: {e:?}"))?;
    // Real time waits for a Command until a deadline to the µs, not to epoll's next millisecond.
    let timer = PreciseTimer::new()?;
    let _timer_guard = waitset.attach_notification(&timer).map_err(|e| anyhow!("waitset: {e:?}"))?;
    let peer_timeout = Duration::from_secs_f64(args.peer_timeout);
    // The estimator and the controller subscribe to Sensors last, after their own downstream
    // peers are connected: two Sensors subscribers mean the whole loop is listening.
    wait_until(&args.run_id, "the estimator and the controller to subscribe to Sensors", peer_timeout, || sensors_out.subscribers() >= 2)?;
    // The viewer is not part of the loop: if it dies (or hangs) before subscribing, run without it.
    if !wait_for_optional_peer(&args.run_id, "viewer", "the viewer to subscribe to Truth", peer_timeout, || truth_out.subscribers() >= args.expect_viewers)? {
        eprintln!("quadvtc-physics: warning: the viewer did not subscribe to Truth (died or timed out); running without it");
    }
    eprintln!("quadvtc-physics: ready, {} clock, {duration} s", if args.clock == Clock::Lockstep { "lockstep" } else { "realtime" });

    let ticks = (duration / dt).round() as u64;
    let mut commands = Vec::with_capacity(16);
    // What the joints apply: the newest command, the damping of a SAFE one, the watchdog.
    let mut drives = Drives::new(&config, &robot);
    // A fixed histogram, not a list of every latency: memory stays flat however long the run.
    let mut latencies = quadvtc_shared::metrics::LatencyHistogram::new();
    let (mut late, mut missed, mut stale_commands, mut resent) = (0u64, 0u64, 0u64, 0u64);
    let mut step_ns_total = 0u64;
    let wall_start = Instant::now();
    // Real time: tick k is due at schedule_origin + k·dt; slips move the origin.
    let (mut schedule_origin, mut slips, mut slipped) = (wall_start, 0u64, Duration::ZERO);
    let mut terminated = false;
    let mut last_answered: Option<u64> = None;
    let mut faults = args.faults_for("physics")?;
    let mut last_sensors: Option<Sensors> = None;
    let mut sensors_lost = 0u64;
    for tick in 0..ticks {
        // Checked every tick: a physics behind its deadlines does not wait, so no wait sees it.
        if quadvtc_ipc::stop_requested() {
            terminated = true;
            break;
        }
        // A physics that fell behind its schedule (stopped, or starved on a loaded machine) moves
        // the schedule and goes on from now: the simulated world did not move while the simulator
        // did not run. Stepping on past the missed deadlines without waiting would leave every
        // catch-up tick unanswered, and the drives would damp a healthy stack for as long as the
        // stall had lasted: the robot sits down, and standing up from deep down can throw it.
        if args.clock == Clock::Realtime {
            let due = schedule_origin + Duration::from_secs_f64(tick as f64 * dt);
            let behind = Instant::now().saturating_duration_since(due);
            if behind > Duration::from_secs_f64(SLIP_AFTER_PERIODS * dt) {
                schedule_origin += behind;
                slips += 1;
                slipped += behind;
                if slips <= 3 {
                    eprintln!("quadvtc-physics: tick {tick}: {:.1} ms behind schedule; the schedule moves (slip {slips})", behind.as_secs_f64() * 1e3);
                }
            }
        }
        let deadline = schedule_origin + Duration::from_secs_f64((tick + 1) as f64 * dt);
        let truth = sim.truth();
        let reading = sensor_model.read(&truth);
        truth_log.write(tick, &truth)?;
        truth_out.send(quadvtc_physics::truth_message(&truth), tick, truth.time)?;
        let mut sensors_msg = Sensors::from_reading(Default::default(), &reading);
        sensors_msg.drives_damping_ticks = drives.damped_in_a_row();
        if faults.freeze_now(truth.time) {
            if let Some(previous) = last_sensors {
                sensors_msg = previous;
            }
        }
        last_sensors = Some(sensors_msg);
        // Taken before the send: the send wakes the estimator and the controller, which on a
        // busy core may run before this process does again; a stamp after the send would then
        // leave their work out of the latency.
        let sent_ns = monotonic_ns();
        let sent = Instant::now();
        if !sensors_out.send_unless_dropped(sensors_msg, tick, truth.time, &mut faults)? {
            sensors_lost += 1;
        }

        // Wait for the Command that answers this tick: until the deadline, or, catching up while
        // commands are flowing, for part of a period past the send.
        let answer_by = if drives.ticks_without_command() < u64::from(config.watchdog_ticks) {
            deadline.max(sent + Duration::from_secs_f64(LATE_ANSWER_PERIODS * dt))
        } else {
            deadline
        };
        let wait_start = Instant::now();
        let (mut answered, mut last_look) = (false, false);
        loop {
            commands.clear();
            command_in.receive_all(&mut commands)?;
            for c in &commands {
                if c.header.tick == tick {
                    answered = true;
                    latencies.record_ns(monotonic_ns().saturating_sub(sent_ns));
                } else if c.header.tick < tick {
                    stale_commands += 1;
                }
                drives.command(c);
                last_answered = Some(c.header.tick);
            }
            if answered || last_look {
                break;
            }
            let wake = match args.clock {
                Clock::Lockstep => wait_once(&waitset, Duration::from_millis(200))?,
                Clock::Realtime => wait_precisely(&waitset, &timer, answer_by)?,
            };
            match wake {
                Wake::Terminate => {
                    terminated = true;
                    break;
                }
                Wake::Notified => {}
                Wake::Timeout if args.clock == Clock::Lockstep => {
                    // A sample lost on the way (seen once at start-up, a connection not yet
                    // established): send this tick's Sensors again. Every service answers a
                    // repeated tick with its cached answer, so the run stays deterministic.
                    sensors_out.send(sensors_msg, tick, truth.time)?;
                    resent += 1;
                    let dead = dead_peers(&args.run_id)?;
                    if !dead.is_empty() {
                        return Err(anyhow!("tick {tick}: no command; peer(s) died: {}", dead.join(", ")));
                    }
                    if wait_start.elapsed() > peer_timeout {
                        return Err(anyhow!(
                            "tick {tick}: no command for {:.1} s (last answered tick: {last_answered:?}); the controller is stuck",
                            peer_timeout.as_secs_f64()
                        ));
                    }
                }
                // Past the deadline: one last look at what arrived meanwhile.
                Wake::Timeout => last_look = true,
            }
        }
        if terminated {
            break;
        }
        if !answered {
            missed += 1;
        } else if args.clock == Clock::Realtime && Instant::now() > deadline {
            late += 1;
        }
        // Real time: no command for `watchdog_ticks` ticks (the controller is gone or stuck) and
        // the drives damp on their own instead of holding the last command.
        let (torques, event) = drives.torques(tick, answered, &truth.joint_rates, args.clock == Clock::Realtime);
        if let Some(event) = event {
            eprintln!("quadvtc-physics: {event}");
        }
        let step_start = monotonic_ns();
        sim.step(&torques);
        let step_ns = monotonic_ns() - step_start;
        step_ns_total += step_ns;
        if args.clock == Clock::Realtime {
            let now = Instant::now();
            if deadline > now {
                std::thread::sleep(deadline - now);
            }
        }
        let counters = TelemetryCounters { received: command_in.received(), late, missed, seq_gaps: command_in.seq_gaps(), safe: drives.stats().safe_ticks };
        telemetry.tick(tick, sim.time(), step_ns, counters)?;
    }
    truth_log.finish()?;
    let wall = wall_start.elapsed().as_secs_f64();
    let percentile = |p: f64| latencies.percentile_us(p);
    let stats = serde_json::json!({
        "service": "physics",
        "ticks": sim_ticks(&sim, dt),
        "terminated_early": terminated,
        "wall_s": wall,
        "latency_us": { "p50": percentile(0.5), "p99": percentile(0.99), "p999": percentile(0.999), "max": percentile(1.0) },
        "late_ticks": late,
        "schedule_slips": slips,
        "slipped_s": slipped.as_secs_f64(),
        "missed_ticks": missed,
        "stale_commands": stale_commands,
        "sensors_resent": resent,
        "sensors_lost_by_fault": sensors_lost,
        "faults_applied": faults.applied,
        "command_seq_gaps": command_in.seq_gaps(),
        "commands_received": command_in.received(),
        "mean_step_us": step_ns_total as f64 / 1e3 / sim_ticks(&sim, dt).max(1) as f64,
    });
    write_node_stats(&args.run_dir, "physics.stats.json", stats, drives.stats()).context("physics stats")?;
    eprintln!("quadvtc-physics: done, {} ticks in {wall:.3} s", sim_ticks(&sim, dt));
    Ok(())
}

fn sim_ticks(sim: &Simulation, dt: f64) -> u64 {
    (sim.time() / dt).round() as u64
}
