//! The physics service's tick loop: physics is the clock of the run. Each tick it publishes
//! Truth and Sensors, waits for the Command that answers them, and steps the world with what the
//! drives apply ([`Drives`]).
//!
//! Lockstep: the wait has no deadline (a silent wait re-sends the tick's Sensors; every node
//! answers a repeated tick from its cache, so the run stays deterministic). Real time: tick `k`
//! is due at `origin + k·dt`; the wait ends at the deadline, to the µs, and a tick stepped
//! without its Command is a missed one. A physics that fell far behind its schedule moves the
//! schedule (a counted slip) rather than racing through missed deadlines. The real-time clock
//! starts once the chain has answered its first [`REALTIME_WARMUP_TICKS`] (each waited for as
//! in lockstep): the first ticks of every process are slow (first touches of shared memory,
//! cold caches), and a control loop that has not yet run warm has no schedule to keep.

use crate::engine::PhysicsEngine;
use crate::sensors::SensorModel;
use crate::truth_log::TruthLog;
use anyhow::{anyhow, Result};
use quadvtc_control::{Chain, Inboxes};
use quadvtc_ipc::faults::Faults;
use quadvtc_ipc::{
    dead_peers, monotonic_ns, stop_requested, wait_once, wait_precisely, Inbox, Outbox, PreciseTimer, ServiceWaitSet,
    TelemetryCounters, TelemetryReporter, Wake,
};
use quadvtc_shared::data::messages::{Command, PushRequest, Sensors, Truth};
use quadvtc_shared::data::stats::PhysicsStats;
use quadvtc_shared::nodes::{Clock, Drives, REALTIME_WARMUP_TICKS};
use quadvtc_shared::run::chain_profile::ChainProfile;
use quadvtc_shared::run::metrics::LatencyHistogram;
use std::time::{Duration, Instant};

/// In real time, a tick that starts more than this many periods after its place in the schedule
/// moves the schedule instead (a slip). Shorter lateness is caught up by stepping on (each
/// catch-up tick still waits for its answer, see [`LATE_ANSWER_PERIODS`]): slipping on a tick
/// or two of lateness would run the simulated world slower than real time.
const SLIP_AFTER_PERIODS: f64 = 10.0;

/// In real time, how long a tick that starts after its deadline (catching up) still waits for its
/// answer, in periods. Catching up without waiting would leave each catch-up tick unanswered: on
/// one core with every control process at the same SCHED_FIFO priority, physics would not even
/// yield for the chain to run, and three such ticks are a watchdog episode (the drives damp). A
/// healthy chain answers in a fraction of this; a silent one costs it only until the watchdog
/// finds the commands missing.
const LATE_ANSWER_PERIODS: f64 = 0.5;

/// The simulated robot and what is measured and logged of it.
pub struct World {
    pub sim: Box<dyn PhysicsEngine>,
    pub sensors: SensorModel,
    pub truth_log: TruthLog,
    /// What the joints apply: the newest command, the damping of a SAFE one, the watchdog.
    pub drives: Drives,
    /// The world's pushes, applied at their ticks.
    pub pushes: crate::pushes::PushDriver,
}

/// Where each tick's Command comes from.
pub enum Control<'a> {
    /// The control nodes run in other processes: the Command comes on its inbox, the wait on
    /// the WaitSet (the inbox and the timer attached to it).
    Remote {
        command_in: &'a Inbox<Command>,
        waitset: &'a ServiceWaitSet,
        /// Ends real-time waits at the deadline to the µs (the WaitSet alone rounds to ms).
        timer: &'a PreciseTimer,
    },
    /// The control nodes run in this process (the one-process grouping): each tick's Sensors
    /// are handed to them by a call, and their Command comes back the same way.
    Local { chain: &'a mut Chain, inboxes: &'a Inboxes, received: u64 },
}

impl Control<'_> {
    fn received(&self) -> u64 {
        match self {
            Control::Remote { command_in, .. } => command_in.received(),
            Control::Local { received, .. } => *received,
        }
    }

    fn seq_gaps(&self) -> u64 {
        match self {
            Control::Remote { command_in, .. } => command_in.seq_gaps(),
            Control::Local { .. } => 0,
        }
    }
}

/// The loop's iceoryx2 ports and where its Commands come from.
pub struct Ports<'a> {
    pub control: Control<'a>,
    pub sensors_out: Outbox<Sensors>,
    pub truth_out: Outbox<Truth>,
    pub telemetry: TelemetryReporter,
    /// Pushes asked for on the running stack.
    pub push_in: Inbox<PushRequest>,
}

/// How the loop is run.
pub struct Schedule {
    pub clock: Clock,
    /// Control period, s.
    pub dt: f64,
    pub ticks: u64,
    /// Ticks without a command before the drives damp on their own.
    pub watchdog_ticks: u32,
    /// Lockstep: how long without a command before the controller is declared stuck.
    pub peer_timeout: Duration,
    pub run_id: String,
}

/// Run the ticks; returns the stats (memory figures left for the caller).
pub fn run(world: &mut World, ports: &mut Ports<'_>, schedule: &Schedule, faults: &mut Faults) -> Result<PhysicsStats> {
    let (clock, dt) = (schedule.clock, schedule.dt);
    let mut stats = PhysicsStats::default();
    let mut commands = Vec::with_capacity(16);
    // A fixed histogram, not a list of every latency: memory stays flat however long the run.
    let mut latencies = LatencyHistogram::new();
    let (mut chain, mut wake_late) = (ChainProfile::new(), LatencyHistogram::new());
    let mut step_ns_total = 0u64;
    let mut live_pushes = Vec::with_capacity(4);
    let wall_start = Instant::now();
    let (mut schedule_origin, mut slipped) = (wall_start, Duration::ZERO);
    let mut last_answered: Option<u64> = None;
    let mut last_sensors: Option<Sensors> = None;
    for tick in 0..schedule.ticks {
        // Checked every tick: a physics behind its deadlines does not wait, so no wait sees it.
        if stop_requested() {
            stats.terminated_early = true;
            break;
        }
        // A physics that fell behind (stopped, or starved on a loaded machine) moves the schedule
        // and goes on from now: the simulated world did not move while the simulator did not
        // run. Stepping on past the missed deadlines would leave every catch-up tick unanswered,
        // and the drives would damp a healthy stack for as long as the stall had lasted.
        if clock == Clock::Realtime {
            let due = schedule_origin + Duration::from_secs_f64(tick as f64 * dt);
            let behind = Instant::now().saturating_duration_since(due);
            if behind > Duration::from_secs_f64(SLIP_AFTER_PERIODS * dt) {
                schedule_origin += behind;
                slipped += behind;
                stats.schedule_slips += 1;
                // Each one, up to 100 (a stall a few times a minute on a VM): the log tells a
                // stall of the machine from one of the stack.
                if stats.schedule_slips <= 100 {
                    tracing::warn!(
                        "tick {tick}: {:.1} ms behind schedule; the schedule moves (slip {})",
                        behind.as_secs_f64() * 1e3,
                        stats.schedule_slips
                    );
                }
            }
        }
        let deadline = schedule_origin + Duration::from_secs_f64((tick + 1) as f64 * dt);
        let truth = world.sim.truth();
        let reading = world.sensors.read(&truth);
        ports.truth_out.send(crate::truth_message(&truth), tick, truth.time)?;
        let mut sensors = Sensors::from_reading(Default::default(), &reading);
        sensors.drives_damping_ticks = world.drives.damped_in_a_row();
        if faults.freeze_now(truth.time) {
            if let Some(previous) = last_sensors {
                sensors = previous;
            }
        }
        last_sensors = Some(sensors);
        // Taken before the send: the send wakes the estimator and the controller, which on a
        // busy core may run before this process does again; a stamp after the send would then
        // leave their work out of the latency.
        let (sent_ns, sent) = (monotonic_ns(), Instant::now());
        let mut handed = ports.sensors_out.send_unless_dropped(sensors, tick, truth.time, faults)?;
        if handed.is_none() {
            stats.sensors_lost_by_fault += 1;
        }

        // Until the deadline, or, catching up while commands are flowing, part of a period more.
        // Real time waits for its warm-up ticks' answers as lockstep does (see the module
        // documentation).
        let warming_up = clock == Clock::Realtime && tick < REALTIME_WARMUP_TICKS;
        let waits_as_lockstep = clock == Clock::Lockstep || warming_up;
        let answer_by = if world.drives.ticks_without_command() < u64::from(schedule.watchdog_ticks) {
            deadline.max(sent + Duration::from_secs_f64(LATE_ANSWER_PERIODS * dt))
        } else {
            deadline
        };
        let wait_start = Instant::now();
        let (mut answered, mut last_look) = (false, false);
        let resent_before = stats.sensors_resent;
        loop {
            commands.clear();
            match &mut ports.control {
                Control::Remote { command_in, .. } => command_in.receive_all(&mut commands)?,
                Control::Local { chain, inboxes, received } => {
                    if let Some(sensors) = handed.take() {
                        chain.wake(inboxes, Some(&sensors))?;
                        commands.extend_from_slice(chain.sent());
                        *received += commands.len() as u64;
                    }
                }
            }
            for c in &commands {
                if c.header.tick == tick {
                    answered = true;
                    let received_ns = monotonic_ns();
                    latencies.record_ns(received_ns.saturating_sub(sent_ns));
                    chain.record(tick, sent_ns, c, received_ns);
                } else if c.header.tick < tick {
                    stats.stale_commands += 1;
                }
                world.drives.command(c);
                last_answered = Some(c.header.tick);
            }
            if answered || last_look {
                break;
            }
            let (command_in, waitset, timer) = match &ports.control {
                Control::Remote { command_in, waitset, timer } => (*command_in, *waitset, *timer),
                Control::Local { .. } => {
                    // A call that did not answer: its Sensors lost to a fault. Real time: the
                    // tick is missed. Lockstep: it is handed again, as a silent wait re-sends it;
                    // a chain that does not answer the same sample twice never will.
                    if !waits_as_lockstep {
                        last_look = true;
                        continue;
                    }
                    if stats.sensors_resent > resent_before {
                        return Err(anyhow!("tick {tick}: the control nodes in this process did not answer it"));
                    }
                    handed = Some(ports.sensors_out.send(sensors, tick, truth.time)?);
                    stats.sensors_resent += 1;
                    continue;
                }
            };
            let wake = match (waits_as_lockstep, command_in.on_doorbell()) {
                (true, true) => command_in.wait(Duration::from_millis(200))?,
                (true, false) => wait_once(waitset, Duration::from_millis(200))?,
                // Real time: the deadline; a doorbell inbox (lockstep only) would not wake it.
                (false, _) => wait_precisely(waitset, timer, answer_by)?,
            };
            match wake {
                Wake::Terminate => {
                    stats.terminated_early = true;
                    break;
                }
                Wake::Notified => {}
                Wake::Timeout if waits_as_lockstep => {
                    // A sample lost on the way (seen once at start-up, a connection not yet
                    // established): send this tick's Sensors again.
                    ports.sensors_out.send(sensors, tick, truth.time)?;
                    stats.sensors_resent += 1;
                    let dead = dead_peers(&schedule.run_id)?;
                    if !dead.is_empty() {
                        return Err(anyhow!("tick {tick}: no command; peer(s) died: {}", dead.join(", ")));
                    }
                    if wait_start.elapsed() > schedule.peer_timeout {
                        let waited = schedule.peer_timeout.as_secs_f64();
                        return Err(anyhow!("tick {tick}: no command for {waited:.1} s (last answered tick: {last_answered:?}); the controller is stuck"));
                    }
                }
                // Past the deadline: one last look at what arrived meanwhile.
                Wake::Timeout => last_look = true,
            }
        }
        if stats.terminated_early {
            break;
        }
        if warming_up {
            // This tick ends now (it waited until answered); the next is due at once.
            let elapsed = Instant::now().saturating_duration_since(schedule_origin);
            schedule_origin += elapsed.saturating_sub(Duration::from_secs_f64((tick + 1) as f64 * dt));
        } else if !answered {
            stats.missed_ticks += 1;
        } else if clock == Clock::Realtime && Instant::now() > deadline {
            stats.late_ticks += 1;
        }
        // Real time: no command for `watchdog_ticks` ticks and the drives damp on their own.
        let (torques, event) = world.drives.torques(tick, answered, &truth.joint_rates, clock == Clock::Realtime);
        if let Some(event) = event {
            tracing::info!("{event}");
        }
        ports.push_in.receive_all(&mut live_pushes)?;
        for p in live_pushes.drain(..) {
            world.pushes.live(tick, p.push(truth.time));
        }
        if let Some(p) = world.pushes.apply(tick, &truth, world.sim.as_mut())? {
            tracing::info!("push at {:.3} s: Δv ({:.3}, {:.3}, {:.3}) m/s", p.time, p.dv.x, p.dv.y, p.dv.z);
        }
        let step_start = monotonic_ns();
        world.sim.step(&torques);
        let step_ns = monotonic_ns() - step_start;
        step_ns_total += step_ns;
        // The log's row for this tick, once the tick's chain is done: file I/O (a write(2) every
        // few KiB) stays off the Sensors→Command path.
        world.truth_log.write(tick, &truth)?;
        if clock == Clock::Realtime {
            let now = Instant::now();
            if deadline > now {
                std::thread::sleep(deadline - now);
                wake_late.record_ns(Instant::now().saturating_duration_since(deadline).as_nanos() as u64);
            }
        }
        let counters = TelemetryCounters {
            received: ports.control.received(),
            late: stats.late_ticks,
            missed: stats.missed_ticks,
            seq_gaps: ports.control.seq_gaps(),
            safe: world.drives.stats().safe_ticks,
        };
        ports.telemetry.tick(tick, world.sim.time(), step_ns, counters)?;
    }
    world.truth_log.finish()?;
    stats.ticks = (world.sim.time() / dt).round() as u64;
    stats.wall_s = wall_start.elapsed().as_secs_f64();
    stats.latency_us = latencies.summary_us();
    stats.slipped_s = slipped.as_secs_f64();
    stats.faults_applied = faults.applied;
    stats.pushes_applied = world.pushes.applied.len() as u64;
    stats.commands_received = ports.control.received();
    stats.command_seq_gaps = ports.control.seq_gaps();
    stats.mean_compute_us = step_ns_total as f64 / 1e3 / stats.ticks.max(1) as f64;
    stats.chain_us = chain.summary();
    stats.wake_late_us = wake_late.summary_us();
    stats.drives = *world.drives.stats();
    stats.engine_health = world.sim.health().clone();
    Ok(stats)
}
