//! quadvtc-physics: the robot from its URDF in its physics engine (rapier3d, or MuJoCo), and the clock of the run. Publishes Truth
//! and Sensors each tick, takes the Command that answers them and steps the world with it (the
//! loop is [`clocked_loop`](quadvtc_physics::clocked_loop)).

use anyhow::{anyhow, Context, Result};
use quadvtc_control::Inboxes;
use quadvtc_ipc::doorbell::open_doorbell_node;
use quadvtc_ipc::service::{self, memory, waitset_on, Service};
use quadvtc_ipc::{new_waitset, wait_for_optional_peers, Inbox, Outbox, PreciseTimer, TelemetryReporter};
use quadvtc_physics::clocked_loop::{self, Control, Ports, Schedule, World};
use quadvtc_physics::pushes::PushDriver;
use quadvtc_physics::sensors::SensorModel;
use quadvtc_physics::sim::WorldSettings;
use quadvtc_physics::truth_log::TruthLog;
use quadvtc_shared::data::messages::Sensors;
use quadvtc_shared::nodes::Drives;
use quadvtc_shared::run::options::Role;

fn main() {
    service::run(Role::Physics, "quadvtc's physics process (started by `quadvtc run`)", run);
}

fn run(mut s: Service) -> Result<()> {
    let (config, dt) = (&s.config, s.config.dt());
    let settings = WorldSettings::of(config);
    let q0 = quadvtc_physics::start_pose(&s.robot, config.body_height, &config.world.terrain, settings.start_xy)?
        .joint_angles;
    let sim =
        quadvtc_physics::engine::build(config.physics.engine.name(), &s.robot, settings, config.body_height, &q0)?;
    let duration = s.args.duration.unwrap_or(config.duration);
    let mut pushes = PushDriver::new(&config.world, dt, sim.mass());
    pushes.log_to(&s.args.run_dir.join("pushes.csv"));
    let mut world = World {
        sim,
        sensors: SensorModel::new(config.sensors, dt),
        truth_log: TruthLog::create(&s.args.run_dir.join("truth.csv"))?,
        drives: Drives::new(config, &s.robot),
        pushes,
    };

    // The control nodes in other processes, or in this one (the one-process grouping).
    let nodes = s.args.hosted_nodes(&[Role::Physics])?;
    let control_nodes = quadvtc_control::host::open_nodes(&s, &nodes)?;
    let ipc: Vec<_> = control_nodes.iter().map(|(r, n)| (*r, n)).collect();
    // Lockstep hands each tick on by doorbells (docs/engines.md, "The doorbell").
    let doorbell = match s.args.rings_doorbells() {
        true => Some(open_doorbell_node(&s.args.run_id, "physics")?),
        false => None,
    };
    let mut local = match nodes.len() > 1 {
        true => {
            let mut chain = quadvtc_control::Chain::open(&s, &nodes, &ipc)?;
            if let Some(d) = &doorbell {
                chain.ring_doorbells(d)?;
            }
            Some((chain, Inboxes::open(&s.args.grouping, &nodes, &ipc, None)?))
        }
        false => None,
    };
    let (command_in, waitset, timer) = match (&local, &doorbell) {
        (None, Some(d)) => (Some(Inbox::open_on_doorbell(&s.node, d)?), new_waitset()?, PreciseTimer::new()?),
        (None, None) => (Some(Inbox::open(&s.node)?), new_waitset()?, PreciseTimer::new()?),
        (Some(_), _) => (None, new_waitset()?, PreciseTimer::new()?),
    };
    let listeners: Vec<_> = command_in.iter().filter(|i| !i.on_doorbell()).map(Inbox::listener).collect();
    let _guards = waitset_on(&waitset, &listeners)?;
    let _timer_guard = waitset.attach_notification(&timer).map_err(|e| anyhow!("waitset: {e:?}"))?;
    let control = match (&command_in, &mut local) {
        (Some(command_in), _) => Control::Remote { command_in, waitset: &waitset, timer: &timer },
        (None, Some((chain, inboxes))) => Control::Local { chain, inboxes, received: 0 },
        (None, None) => unreachable!("a Command inbox unless the control nodes are in this process"),
    };
    let mut sensors_out = Outbox::open(&s.node)?;
    if let Some(d) = &doorbell {
        sensors_out.ring_doorbell(d)?;
    }
    let mut ports = Ports {
        control,
        sensors_out,
        truth_out: Outbox::open(&s.node)?,
        telemetry: TelemetryReporter::open(&s.node, "physics", quadvtc_ipc::TELEMETRY_EVERY_TICKS)?,
        // `quadvtc push` on the running stack: read each tick, never waited for.
        push_in: Inbox::open_polled(&s.node)?,
    };
    if let Some(recorder) = s.args.recorder::<Sensors>("physics")? {
        ports.sensors_out.record_into(recorder);
    }
    // The processes that take Sensors subscribe last, after their own downstream peers are
    // connected: when they have, the whole loop is listening.
    let readers: Vec<&str> = s.args.grouping.start_up_waits(&[Role::Physics]).iter().map(|(_, r)| r.name()).collect();
    s.wait_for(&format!("the {} to subscribe to Sensors", readers.join(" and the ")), || {
        readers.iter().all(|n| ports.sensors_out.subscribed_by(&s.args.run_id, n))
    })?;
    // The viewer and the bridge are not part of the loop: if one dies (or hangs) before
    // subscribing, run without it.
    let viewers = s.args.expect_viewers;
    if !wait_for_optional_peers(
        &s.args.run_id,
        &["viewer", "bridge"],
        "the viewer and the bridge to subscribe to Truth",
        s.peer_timeout,
        || ports.truth_out.subscribers() >= viewers,
    )? {
        tracing::warn!("the viewer or the bridge did not subscribe to Truth (died or timed out); running without it");
    }
    let handoff = match (doorbell.is_some(), s.args.clock) {
        (true, _) => " (doorbell hand-offs)",
        (false, quadvtc_shared::run::options::Clock::Lockstep) => " (WaitSet hand-offs)",
        (false, _) => "",
    };
    tracing::info!("ready, {} clock{handoff}, {duration} s", s.args.clock);

    let schedule = Schedule {
        clock: s.args.clock,
        dt,
        ticks: (duration / dt).round() as u64,
        watchdog_ticks: config.watchdog_ticks,
        peer_timeout: s.peer_timeout,
        run_id: s.args.run_id.clone(),
    };
    let mut faults = std::mem::take(&mut s.faults);
    let mut stats = clocked_loop::run(&mut world, &mut ports, &schedule, &mut faults)?;
    ports.sensors_out.finish_recording()?;
    drop(ports);
    if let Some((chain, inboxes)) = local {
        chain.finish(&s, quadvtc_ipc::Ended::UpstreamDone, &inboxes)?;
    }
    stats.memory = memory();
    s.write_stats(&stats).context("physics stats")?;
    tracing::info!("done, {} ticks in {:.3} s", stats.ticks, stats.wall_s);
    Ok(())
}
