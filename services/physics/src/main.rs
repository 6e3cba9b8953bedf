//! quadvtc-physics: the rapier3d robot from its URDF, and the clock of the run. Publishes Truth
//! and Sensors each tick, takes the Command that answers them and steps the world with it (the
//! loop is [`clocked_loop`](quadvtc_physics::clocked_loop)).

use anyhow::{anyhow, Context, Result};
use quadvtc_ipc::service::{self, memory, waitset_on, Service};
use quadvtc_ipc::{new_waitset, wait_for_optional_peers, Inbox, Outbox, PreciseTimer, TelemetryReporter};
use quadvtc_physics::clocked_loop::{self, Ports, Schedule, World};
use quadvtc_physics::sensors::SensorModel;
use quadvtc_physics::sim::{Simulation, WorldSettings};
use quadvtc_physics::truth_log::TruthLog;
use quadvtc_shared::messages::Sensors;
use quadvtc_shared::nodes::Drives;
use quadvtc_shared::options::Role;

fn main() {
    service::run(Role::Physics, "quadvtc's physics process (started by `quadvtc run`)", run);
}

fn run(mut s: Service) -> Result<()> {
    let (config, dt) = (&s.config, 1.0 / s.config.control_rate);
    let q0 = quadvtc_physics::nominal_joint_angles(&s.robot, config.body_height)?;
    let mut world = World {
        sim: Simulation::new(&s.robot, WorldSettings::of(config), config.body_height, &q0)?,
        sensors: SensorModel::new(config.sensors, dt),
        truth_log: TruthLog::create(&s.args.run_dir.join("truth.csv"))?,
        drives: Drives::new(config, &s.robot),
    };

    let (command_in, waitset, timer) = (Inbox::open(&s.node)?, new_waitset()?, PreciseTimer::new()?);
    let _guards = waitset_on(&waitset, &[command_in.listener()])?;
    let _timer_guard = waitset.attach_notification(&timer).map_err(|e| anyhow!("waitset: {e:?}"))?;
    let mut ports = Ports {
        command_in: &command_in,
        waitset: &waitset,
        timer: &timer,
        sensors_out: Outbox::open(&s.node)?,
        truth_out: Outbox::open(&s.node)?,
        telemetry: TelemetryReporter::open(&s.node, "physics", quadvtc_ipc::TELEMETRY_EVERY_TICKS)?,
    };
    if let Some(recorder) = s.args.recorder::<Sensors>("physics")? {
        ports.sensors_out.record_into(recorder);
    }
    // The estimator and the controller subscribe to Sensors last, after their own downstream
    // peers are connected: two Sensors subscribers mean the whole loop is listening.
    s.wait_for("the estimator and the controller to subscribe to Sensors", || {
        ["estimator", "controller"].iter().all(|n| ports.sensors_out.subscribed_by(&s.args.run_id, n))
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
    let duration = s.args.duration.unwrap_or(config.duration);
    tracing::info!("ready, {} clock, {duration} s", s.args.clock);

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
    stats.memory = memory();
    s.write_stats(&stats).context("physics stats")?;
    tracing::info!("done, {} ticks in {:.3} s", stats.ticks, stats.wall_s);
    Ok(())
}
