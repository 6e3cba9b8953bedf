//! quadvtc-viewer: subscribes to Truth, Estimate, Setpoint, Command and Telemetry and logs them
//! with the rerun SDK — to a recording (`save`), a viewer it spawns (`spawn`) or a running viewer
//! (`connect=URL`).
//!
//! It is never on the control path: its subscriptions lose the oldest samples when it falls
//! behind (safe overflow; the losses are counted), 3D is decimated (every `--frame-every` ticks)
//! and curves every `--curve-every` ticks. On SIGINT/SIGTERM or when physics leaves it drops its
//! stream, which writes the recording's footer; if the sink does not let go within 1.5 s (a viewer
//! that vanished), it exits anyway.

mod scene;

use anyhow::{anyhow, Result};
use clap::Parser;
use quadvtc_ipc::{new_waitset, open_node, serve, write_stats, Inbox, ServiceArgs};
use quadvtc_shared::config::Config;
use quadvtc_shared::messages::{mode, Command, Estimate, Setpoint, Telemetry, Truth};
use quadvtc_shared::robot::RobotModel;
use std::path::PathBuf;
use std::time::Duration;

#[derive(Parser)]
#[command(name = "quadvtc-viewer", about = "quadvtc's rerun viewer process (started by `quadvtc run`)")]
struct Args {
    #[command(flatten)]
    service: ServiceArgs,
    /// save | spawn | connect=URL (e.g. connect=rerun+http://127.0.0.1:9876/proxy)
    #[arg(long, default_value = "save")]
    viewer: String,
    /// Recording file for `save` [default: RUN_DIR/run.rrd]
    #[arg(long)]
    rrd: Option<PathBuf>,
    /// Recording id: runs that share one open together in the viewer (used by --compare)
    #[arg(long)]
    recording_id: Option<String>,
    /// Entity path prefix of this run (e.g. `vtc`, `olc`)
    #[arg(long, default_value = "")]
    prefix: String,
    /// Log the 3D scene every N ticks (10 = 100 Hz at 1 kHz)
    #[arg(long, default_value_t = 10)]
    frame_every: u64,
    /// Log the curves every N ticks
    #[arg(long, default_value_t = 1)]
    curve_every: u64,
    /// With `save`: start a new file every this many seconds of simulated time (run.rrd, then
    /// run-2.rrd, run-3.rrd, ...; 0: one file). rerun's file sink holds every chunk's metadata in
    /// memory until the file is closed, so one file for a long run grows the viewer without bound.
    #[arg(long, default_value_t = 30.0)]
    segment_s: f64,
}

fn main() {
    let args = Args::parse();
    match run(args) {
        Ok(()) => {}
        Err(e) => {
            eprintln!("quadvtc-viewer: error: {e:#}");
            std::process::exit(1);
        }
    }
}

fn recording_path(args: &Args) -> PathBuf {
    args.rrd.clone().unwrap_or_else(|| args.service.run_dir.join("run.rrd"))
}

fn open_stream(args: &Args) -> Result<rerun::RecordingStream> {
    let mut builder = rerun::RecordingStreamBuilder::new("quadvtc");
    if let Some(id) = &args.recording_id {
        builder = builder.recording_id(id.clone());
    }
    let stream = match args.viewer.as_str() {
        "save" => {
            let path = recording_path(args);
            // A file sink keeps every chunk's metadata in memory for the footer until the end:
            // fewer, larger chunks (a 2-s flush instead of 0.2 s) keep the viewer's memory growth
            // over a long run ten times smaller (a longer flush holds more pending rows: 10 s held 180 MB). Nobody watches a file live.
            let batching = rerun::log::ChunkBatcherConfig { flush_tick: Duration::from_secs(2), flush_num_bytes: 8 << 20, ..Default::default() };
            builder = builder.batcher_config(batching);
            builder.save(&path).map_err(|e| anyhow!("cannot write the recording {}: {e}", path.display()))?
        }
        "spawn" => builder.spawn().map_err(|e| anyhow!("cannot spawn a rerun viewer (is `rerun` 0.36.3 on PATH? see README): {e}"))?,
        other => match other.strip_prefix("connect=") {
            Some(url) => builder.connect_grpc_opts(url.to_string()).map_err(|e| anyhow!("cannot connect to the viewer at {url}: {e}"))?,
            None => return Err(anyhow!("--viewer '{other}' is not one of save, spawn, connect=URL")),
        },
    };
    Ok(stream)
}

/// One sample on its way from the IPC thread to the logging thread.
enum Item {
    Truth(Truth),
    Estimate(Estimate),
    Setpoint(Setpoint),
    Command(Command),
    Telemetry(Telemetry),
}

/// Samples the IPC thread may hand to the logging thread before it starts dropping them.
const LOG_QUEUE: usize = 8192;

fn run(args: Args) -> Result<()> {
    let config = Config::load(&args.service.config)?;
    let robot = RobotModel::from_urdf_file(&config.urdf)?;
    let rec = open_stream(&args)?;

    // rerun's log() can block (a slow or vanished viewer): it runs on its own thread, fed by a
    // bounded queue, so that the IPC side always drains its subscriptions and sees SIGTERM.
    let (queue, items) = std::sync::mpsc::sync_channel::<Item>(LOG_QUEUE);
    let (done_tx, done_rx) = std::sync::mpsc::channel::<(u64, u32)>();
    if !(args.segment_s.is_finite() && args.segment_s >= 0.0) {
        return Err(anyhow!("--segment-s {}: must be a number of seconds >= 0 (0: one file)", args.segment_s));
    }
    let segments_every = (args.viewer == "save" && args.segment_s > 0.0).then_some(args.segment_s);
    let first_file = recording_path(&args);
    let logger = {
        let rec = rec.clone();
        let (prefix, frame_every, curve_every) = (args.prefix.clone(), args.frame_every.max(1), args.curve_every.max(1));
        std::thread::spawn(move || {
            let mut scene = scene::Scene::new(rec.clone(), &robot, &prefix, frame_every, curve_every);
            if let Err(e) = scene.send_blueprint() {
                eprintln!("quadvtc-viewer: no default layout: {e}");
            }
            let _ = scene.log_scene_static();
            let mut last_mode: Option<u32> = None;
            let mut last_safe = false;
            let mut segment = 1u32;
            for item in items {
                // A new file every `segments_every` s of simulated time: closing one frees what
                // the sink held for its footer. Each file carries the static scene; the layout
                // only the first (rerun 0.36's Blueprint::send leaks the stream it builds: two
                // threads and ~0.8 MB a call, seen as a viewer growing with every file).
                if let (Some(every), Item::Truth(t)) = (segments_every, &item) {
                    if t.header.sim_time >= every * f64::from(segment) {
                        segment += 1;
                        let path = quadvtc_ipc::recording_file(&first_file, segment);
                        match rec.save(&path) {
                            Ok(()) => {
                                let _ = scene.log_scene_static();
                            }
                            Err(e) => eprintln!("quadvtc-viewer: cannot start {}: {e}; the recording goes on in the previous file", path.display()),
                        }
                    }
                }
                match item {
                    Item::Truth(t) => scene.truth(&t),
                    Item::Estimate(e) => scene.estimate(&e),
                    Item::Setpoint(s) => {
                        if last_mode != Some(s.mode) {
                            let text = if s.mode == mode::WALK { "trot starts" } else { "standing" };
                            scene.event(s.header.sim_time, text, false);
                            last_mode = Some(s.mode);
                        }
                        scene.setpoint(&s)
                    }
                    Item::Command(c) => {
                        let safe = c.mode == mode::SAFE;
                        if safe != last_safe {
                            scene.event(c.header.sim_time, if safe { "controller in safe damping mode" } else { "controller tracking again" }, safe);
                            last_safe = safe;
                        }
                        scene.command(&c)
                    }
                    Item::Telemetry(t) => scene.telemetry(&t),
                }
            }
            let calls = scene.log_calls();
            drop(scene);
            // Dropping the last handle writes the recording's footer.
            let _ = rec.flush_with_timeout(Duration::from_millis(1000));
            drop(rec);
            let _ = done_tx.send((calls, segment));
        })
    };
    drop(rec);

    let node = open_node(&args.service.run_id, "viewer")?;
    let estimate_in = Inbox::<Estimate>::open(&node)?;
    let setpoint_in = Inbox::<Setpoint>::open(&node)?;
    let command_in = Inbox::<Command>::open(&node)?;
    let telemetry_in = Inbox::<Telemetry>::open(&node)?;
    let waitset = new_waitset()?;
    // Truth last: physics starts stepping once it sees this subscriber, so everything else is
    // ready by then and the first samples are not lost to a viewer still opening its topics.
    let truth_in = Inbox::<Truth>::open(&node)?;
    let _g1 = waitset.attach_notification(truth_in.listener()).map_err(|e| anyhow!("waitset: {e:?}"))?;
    let _g2 = waitset.attach_notification(telemetry_in.listener()).map_err(|e| anyhow!("waitset: {e:?}"))?;

    let (mut truths, mut estimates, mut setpoints, mut commands, mut telemetry) = (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut queue_drops = 0u64;
    // Physics re-sends a tick's Sensors when its answer went missing (lockstep), and every
    // service answers it again from its cache: such a repeat is drawn once.
    let (mut newest_ticks, mut repeats_skipped) = ([None::<u64>; 3], 0u64);
    let peer_timeout = Duration::from_secs_f64(args.service.peer_timeout);
    let ended = serve(&args.service.run_id, &waitset, Duration::from_millis(100), peer_timeout, || truth_in.publishers() > 0, || {
        truths.clear();
        estimates.clear();
        setpoints.clear();
        commands.clear();
        telemetry.clear();
        truth_in.receive_all(&mut truths)?;
        estimate_in.receive_all(&mut estimates)?;
        setpoint_in.receive_all(&mut setpoints)?;
        command_in.receive_all(&mut commands)?;
        telemetry_in.receive_all(&mut telemetry)?;
        let before = estimates.len() + setpoints.len() + commands.len();
        estimates.retain(|e| first_time(&mut newest_ticks[0], e.header.tick));
        setpoints.retain(|p| first_time(&mut newest_ticks[1], p.header.tick));
        commands.retain(|c| first_time(&mut newest_ticks[2], c.header.tick));
        repeats_skipped += (before - estimates.len() - setpoints.len() - commands.len()) as u64;
        let got = !truths.is_empty() || !telemetry.is_empty();
        let items = truths
            .drain(..)
            .map(Item::Truth)
            .chain(estimates.drain(..).map(Item::Estimate))
            .chain(setpoints.drain(..).map(Item::Setpoint))
            .chain(commands.drain(..).map(Item::Command))
            .chain(telemetry.drain(..).map(Item::Telemetry));
        for item in items {
            if queue.try_send(item).is_err() {
                queue_drops += 1;
            }
        }
        Ok(got)
    })?;
    drop(queue);
    // Let the logger finish and the stream close; a sink that will not let go is abandoned.
    let (calls, segments) = match done_rx.recv_timeout(Duration::from_millis(1500)) {
        Ok((calls, segments)) => {
            let _ = logger.join();
            (Some(calls), Some(segments))
        }
        Err(_) => {
            eprintln!("quadvtc-viewer: the rerun sink did not close within 1.5 s; exiting without it");
            (None, None)
        }
    };
    // Every sample published that the viewer never logged: lost before the first one it read
    // (a slow start) and between the ones it read (a full buffer).
    let drops = [
        ("Truth", truth_in.missed_before_first() + truth_in.seq_gaps()),
        ("Estimate", estimate_in.missed_before_first() + estimate_in.seq_gaps()),
        ("Setpoint", setpoint_in.missed_before_first() + setpoint_in.seq_gaps()),
        ("Command", command_in.missed_before_first() + command_in.seq_gaps()),
        ("Telemetry", telemetry_in.seq_gaps()),
        ("log_queue", queue_drops),
    ];
    write_stats(
        &args.service.run_dir,
        "viewer.stats.json",
        serde_json::json!({
            "service": "viewer",
            "ended": format!("{ended:?}"),
            "mode": args.viewer,
            "truth_received": truth_in.received(),
            "repeated_ticks_skipped": repeats_skipped,
            "dropped": drops.iter().map(|(k, v)| (k.to_string(), serde_json::json!(v))).collect::<serde_json::Map<_, _>>(),
            "log_calls": calls,
            "recording_files": if args.viewer == "save" { segments } else { None },
        }),
    )?;
    if calls.is_none() {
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
