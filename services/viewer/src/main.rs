//! quadvtc-viewer: subscribes to Truth, Estimate, Setpoint, Command and Telemetry and logs them
//! with the rerun SDK: to a recording (`save`), a viewer it spawns (`spawn`) or a running viewer
//! (`connect=URL`).
//!
//! It is never on the control path: its subscriptions lose the oldest samples when it falls
//! behind (safe overflow; the losses are counted), 3D is decimated (every `--frame-every` ticks)
//! and curves every `--curve-every` ticks. On SIGINT/SIGTERM or when physics leaves it closes its
//! stream, which writes the recording's footer ([`logger`]).

mod logger;
mod scene;
mod world_draw;

use anyhow::Result;
use logger::{Item, Logger, ViewerArgs};
use quadvtc_ipc::service::{self, memory, Service};
use quadvtc_ipc::{new_waitset, Handled, Inbox};
use quadvtc_shared::data::messages::{Command, Estimate, ParamChangeEvent, Setpoint, Telemetry, Truth};
use quadvtc_shared::data::stats::{ViewerDrops, ViewerStats};
use quadvtc_shared::run::options::{Role, ViewerMode};

/// How often the viewer drains its inboxes.
const POLL_PERIOD: std::time::Duration = std::time::Duration::from_micros(500);

fn main() {
    service::run_with(Role::Viewer, "quadvtc's rerun viewer process (started by `quadvtc run`)", run);
}

fn run(s: Service, a: ViewerArgs) -> Result<()> {
    let (meshes_drawn, meshes_not_drawn) = scene::mesh_census(&s.robot);
    let mut settings = a.settings(&s.args.run_dir);
    let mass = s.robot.total_mass * s.config.physics.mass_scale + s.config.world.payload.mass;
    settings.world = Some((s.config.world.clone(), logger::WorldTiming { dt: s.config.dt(), mass }));
    let logger = Logger::start(settings, &s.robot)?;

    // Read on a timer, not woken: a wake-up of this process (on its own core) by every sample
    // would put a cross-core wake-up on the control path each tick (docs/benchmarks.md).
    let estimate_in = Inbox::<Estimate>::open_polled(&s.node)?;
    let setpoint_in = Inbox::<Setpoint>::open_polled(&s.node)?;
    let command_in = Inbox::<Command>::open_polled(&s.node)?;
    let telemetry_in = Inbox::<Telemetry>::open_polled(&s.node)?;
    let params_in = Inbox::<ParamChangeEvent>::open_polled(&s.node)?;
    // Truth last: physics starts stepping once it sees this subscriber, so everything else is
    // ready by then and the first samples are not lost to a viewer still opening its topics.
    let truth_in = Inbox::<Truth>::open_polled(&s.node)?;
    let waitset = new_waitset()?;

    let (mut truths, mut estimates, mut setpoints, mut commands, mut telemetry, mut params) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut queue_drops = 0u64;
    // Physics re-sends a tick's Sensors when its answer went missing (lockstep), and every
    // service answers it again from its cache: such a repeat is drawn once.
    let (mut newest_ticks, mut repeats_skipped) = ([None::<u64>; 3], 0u64);
    let ended = s.serve(
        &waitset,
        || truth_in.publishers() > 0,
        || {
            truth_in.receive_all(&mut truths)?;
            estimate_in.receive_all(&mut estimates)?;
            setpoint_in.receive_all(&mut setpoints)?;
            command_in.receive_all(&mut commands)?;
            telemetry_in.receive_all(&mut telemetry)?;
            params_in.receive_all(&mut params)?;
            let before = estimates.len() + setpoints.len() + commands.len();
            estimates.retain(|e| first_time(&mut newest_ticks[0], e.header.tick));
            setpoints.retain(|p| first_time(&mut newest_ticks[1], p.header.tick));
            commands.retain(|c| first_time(&mut newest_ticks[2], c.header.tick));
            repeats_skipped += (before - estimates.len() - setpoints.len() - commands.len()) as u64;
            let got = !truths.is_empty() || !telemetry.is_empty();
            let items = (truths.drain(..).map(Item::Truth))
                .chain(estimates.drain(..).map(Item::Estimate))
                .chain(setpoints.drain(..).map(Item::Setpoint))
                .chain(commands.drain(..).map(Item::Command))
                .chain(telemetry.drain(..).map(Item::Telemetry))
                .chain(params.drain(..).map(Item::ParamChange));
            for item in items {
                queue_drops += u64::from(logger.queue.try_send(item).is_err());
            }
            // Every POLL_PERIOD: in lockstep the chain runs ~7 ticks a millisecond, and each topic's
            // buffer holds 16 samples.
            Ok(Handled { progressed: got, wake_by: Some(std::time::Instant::now() + POLL_PERIOD) })
        },
    )?;
    // Every sample published that the viewer never logged: lost before the first one it read
    // (a slow start) and between the ones it read (a full buffer).
    let lost = |missed: u64, gaps: u64| missed + gaps;
    let mut dropped = ViewerDrops {
        truth: lost(truth_in.missed_before_first(), truth_in.seq_gaps()),
        estimate: lost(estimate_in.missed_before_first(), estimate_in.seq_gaps()),
        setpoint: lost(setpoint_in.missed_before_first(), setpoint_in.seq_gaps()),
        command: lost(command_in.missed_before_first(), command_in.seq_gaps()),
        telemetry: telemetry_in.seq_gaps(),
        log_queue: queue_drops,
        at_close: 0,
    };
    let truth_received = truth_in.received();
    // The run's iceoryx2 resources go before the recording closes, which can take a while after
    // a run the viewer fell behind in: killed then, it leaves nothing behind in shared memory.
    drop((waitset, truth_in, estimate_in, setpoint_in, command_in, telemetry_in, params_in));
    let run_dir = s.args.run_dir.clone();
    drop(s);
    let finished = logger.finish();
    dropped.at_close = finished.map(|f| f.dropped_at_close).unwrap_or(0);
    quadvtc_shared::data::stats::write(
        &run_dir,
        &ViewerStats {
            ended: format!("{ended:?}"),
            mode: a.viewer.to_string(),
            truth_received,
            repeated_ticks_skipped: repeats_skipped,
            dropped,
            log_calls: finished.map(|f| f.log_calls),
            recording_files: finished.filter(|_| a.viewer == ViewerMode::Save).map(|f| f.files),
            meshes_drawn,
            meshes_not_drawn,
            memory: memory(),
        },
    )?;
    if finished.is_none() {
        // The sink's threads may never let go: do not wait for them on the way out.
        std::process::exit(0);
    }
    Ok(())
}

/// Whether `tick` is newer than the newest seen so far (then it becomes the newest).
fn first_time(newest: &mut Option<u64>, tick: u64) -> bool {
    if newest.is_some_and(|n| tick <= n) {
        return false;
    }
    *newest = Some(tick);
    true
}
