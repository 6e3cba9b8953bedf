//! The viewer's logging thread and where its stream goes.
//!
//! rerun's `log()` can block (a slow or vanished viewer), so it runs on a thread of its own, fed
//! by a bounded queue: the IPC side always drains its subscriptions and sees SIGTERM. With `save`
//! the recording is cut into files every `segment_s` of simulated time: rerun's file sink holds
//! every chunk's metadata in memory until its file closes.
//!
//! Memory is bounded at every stage, so a viewer that cannot keep up (a CPU hog beside it) drops
//! and counts instead of growing: the queue ([`LOG_QUEUE`] items; the IPC side drops what does
//! not fit), rerun's batcher ([`BATCHER_BYTES_IN_FLIGHT`]: `log()` waits past it), and the file
//! sink's queue, which the logging thread lets drain every [`SINK_FLUSH_EVERY_S`] of simulated
//! time (it waits for the file to be written). At the end the queue gets [`CLOSE_LOG_S`] more;
//! what is still queued then is dropped (counted) and the file closes with its footer.

use crate::scene::Scene;
use anyhow::{anyhow, Result};
use quadvtc_shared::data::messages::{Command, Estimate, Mode, ParamChangeEvent, Setpoint, Telemetry, Truth};
use quadvtc_shared::robot::RobotModel;
use quadvtc_shared::run::options::ViewerMode;
use std::path::{Path, PathBuf};
use std::sync::{mpsc, Arc, OnceLock};
use std::time::{Duration, Instant};

/// Samples the IPC thread may hand to the logging thread before it starts dropping them.
pub const LOG_QUEUE: usize = 8192;
/// rerun's batcher: bytes of logged data in its channels before `log()` waits.
pub const BATCHER_BYTES_IN_FLIGHT: u64 = 16 << 20;
/// `save`: the logging thread waits until the file sink has written what it was given, every
/// this many seconds of simulated time (the sink's own queue holds up to 1024 chunks).
pub const SINK_FLUSH_EVERY_S: f64 = 2.0;
/// At the end, how long the logging thread goes on with what is queued before it drops the rest.
pub const CLOSE_LOG_S: f64 = 2.0;

/// One sample on its way from the IPC thread to the logging thread.
pub enum Item {
    Truth(Truth),
    Estimate(Estimate),
    Setpoint(Setpoint),
    Command(Command),
    Telemetry(Telemetry),
    ParamChange(ParamChangeEvent),
}

/// The viewer's own arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct ViewerArgs {
    /// save | spawn | connect=URL (e.g. connect=rerun+http://127.0.0.1:9876/proxy)
    #[arg(long, default_value = "save")]
    pub viewer: ViewerMode,
    /// Recording file for `save` [default: RUN_DIR/run.rrd]
    #[arg(long)]
    pub rrd: Option<PathBuf>,
    /// Recording id: runs that share one open together in the viewer (used by --compare)
    #[arg(long)]
    pub recording_id: Option<String>,
    /// Entity path prefix of this run (e.g. `vtc`, `olc`)
    #[arg(long, default_value = "")]
    pub prefix: String,
    /// Log the 3D scene every N ticks (10 = 100 Hz at 1 kHz)
    #[arg(long, default_value_t = 10)]
    pub frame_every: u64,
    /// Log the curves every N ticks
    #[arg(long, default_value_t = 1)]
    pub curve_every: u64,
    /// With `save`: start a new file every this many seconds of simulated time (run.rrd, then
    /// run-2.rrd, run-3.rrd, ...; 0: one file)
    #[arg(long, default_value_t = 30.0)]
    pub segment_s: f64,
}

impl ViewerArgs {
    /// The logging thread's settings for a run writing into `run_dir`.
    pub fn settings(&self, run_dir: &Path) -> LoggerSettings {
        LoggerSettings {
            mode: self.viewer.clone(),
            first_file: self.rrd.clone().unwrap_or_else(|| run_dir.join("run.rrd")),
            recording_id: self.recording_id.clone(),
            prefix: self.prefix.clone(),
            frame_every: self.frame_every,
            curve_every: self.curve_every,
            segment_s: self.segment_s,
            world: None,
        }
    }
}

/// What the logging thread draws, and how.
pub struct LoggerSettings {
    pub mode: ViewerMode,
    /// `save`: the first file (then `<stem>-2.rrd`, ...).
    pub first_file: PathBuf,
    pub recording_id: Option<String>,
    /// Entity path prefix of this run.
    pub prefix: String,
    pub frame_every: u64,
    pub curve_every: u64,
    /// `save`: a new file every this many simulated seconds (0: one file).
    pub segment_s: f64,
    /// The world beyond the robot: its terrain, patches and pushes are drawn.
    pub world: Option<(quadvtc_shared::world::WorldConfig, WorldTiming)>,
}

/// What turns the world's pushes into ticks and velocities: the control period (s) and the
/// simulated mass (kg).
#[derive(Debug, Clone, Copy)]
pub struct WorldTiming {
    pub dt: f64,
    pub mass: f64,
}

/// What the logging thread did, once its stream is closed.
#[derive(Debug, Clone, Copy)]
pub struct Finished {
    pub log_calls: u64,
    pub files: u32,
    /// Items dropped at the end ([`CLOSE_LOG_S`]).
    pub dropped_at_close: u64,
}

/// The running logging thread: send [`Item`]s into `queue`; [`Logger::finish`] to close.
pub struct Logger {
    pub queue: mpsc::SyncSender<Item>,
    /// When the end was asked for (unset: still running); the logging thread reads it.
    closing: Arc<OnceLock<Instant>>,
    mode: ViewerMode,
    done: mpsc::Receiver<Finished>,
    thread: std::thread::JoinHandle<()>,
}

impl Logger {
    pub fn start(settings: LoggerSettings, robot: &RobotModel) -> Result<Logger> {
        if !(settings.segment_s.is_finite() && settings.segment_s >= 0.0) {
            return Err(anyhow!("--segment-s {}: must be a number of seconds >= 0 (0: one file)", settings.segment_s));
        }
        let rec = open_stream(&settings)?;
        let (queue, items) = mpsc::sync_channel::<Item>(LOG_QUEUE);
        let (done_tx, done) = mpsc::channel();
        let closing = Arc::new(OnceLock::new());
        let robot = robot.clone();
        let mode = settings.mode.clone();
        let thread = {
            let closing = closing.clone();
            std::thread::spawn(move || {
                let mut scene = Scene::new(
                    rec.clone(),
                    &robot,
                    &settings.prefix,
                    settings.frame_every.max(1),
                    settings.curve_every.max(1),
                );
                if let Some((world, timing)) = &settings.world {
                    scene.set_world(crate::world_draw::WorldDrawing::new(world, timing.dt, timing.mass));
                }
                let (files, dropped_at_close) = draw(&mut scene, &rec, &settings, items, &closing);
                let log_calls = scene.log_calls();
                drop(scene);
                // Dropping the last handle writes the recording's footer; a file sink is given
                // the time it takes (the launcher's grace for the viewer bounds it).
                let wait = if settings.mode == ViewerMode::Save {
                    Duration::from_secs(3600)
                } else {
                    Duration::from_millis(1000)
                };
                let _ = rec.flush_with_timeout(wait);
                drop(rec);
                let _ = done_tx.send(Finished { log_calls, files, dropped_at_close });
            })
        };
        Ok(Logger { queue, closing, mode, done, thread })
    }

    /// Close the queue and let the stream close. A file sink is waited for (its last file gets
    /// its footer however far behind the viewer was); a viewer or server on the other end is
    /// given 1.5 s and then abandoned (`None`): it may have vanished.
    pub fn finish(self) -> Option<Finished> {
        let _ = self.closing.set(Instant::now());
        drop(self.queue);
        let wait = match self.mode {
            ViewerMode::Save => Duration::from_secs(3600),
            _ => Duration::from_millis(1500) + Duration::from_secs_f64(CLOSE_LOG_S),
        };
        match self.done.recv_timeout(wait) {
            Ok(result) => {
                let _ = self.thread.join();
                Some(result)
            }
            Err(_) => {
                tracing::warn!("the rerun sink did not close within {:.1} s; exiting without it", wait.as_secs_f64());
                None
            }
        }
    }
}

/// Draw every item until the queue closes, or until [`CLOSE_LOG_S`] after the end was asked for
/// (the rest is dropped); returns the number of files written and the items dropped at the end.
fn draw(
    scene: &mut Scene,
    rec: &rerun::RecordingStream,
    settings: &LoggerSettings,
    items: mpsc::Receiver<Item>,
    closing: &OnceLock<Instant>,
) -> (u32, u64) {
    // The layout goes in the first file only: rerun 0.36's Blueprint::send leaks the stream it
    // builds (two threads and ~0.8 MB a call).
    if let Err(e) = scene.send_blueprint() {
        tracing::warn!("no default layout: {e}");
    }
    let _ = scene.log_scene_static();
    let segments_every = (settings.mode == ViewerMode::Save && settings.segment_s > 0.0).then_some(settings.segment_s);
    let (mut last_mode, mut last_safe, mut segment) = (None::<u32>, false, 1u32);
    let (mut last_command, mut last_clamped) = (None, false);
    let mut next_sink_flush = SINK_FLUSH_EVERY_S;
    for item in items.iter() {
        if closing.get().is_some_and(|t| t.elapsed().as_secs_f64() > CLOSE_LOG_S) {
            let dropped = 1 + items.try_iter().count() as u64;
            tracing::warn!("the run ended with {dropped} items not yet logged; dropped after {CLOSE_LOG_S} s, the recording closes without them");
            return (segment, dropped);
        }
        if let (ViewerMode::Save, Item::Truth(t)) = (&settings.mode, &item) {
            if t.header.sim_time >= next_sink_flush {
                next_sink_flush = t.header.sim_time + SINK_FLUSH_EVERY_S;
                // The file sink's queue drains before more is logged: a starved viewer waits
                // here, and its IPC side drops what no longer fits the queue (counted).
                let _ = rec.flush_with_timeout(Duration::from_secs(60));
            }
        }
        if let (Some(every), Item::Truth(t)) = (segments_every, &item) {
            if t.header.sim_time >= every * f64::from(segment) {
                segment += 1;
                let path = quadvtc_ipc::recording_file(&settings.first_file, segment);
                match rec.save(&path) {
                    // Each file carries the static scene.
                    Ok(()) => {
                        let _ = scene.log_scene_static();
                    }
                    Err(e) => tracing::warn!(
                        "cannot start {}: {e}; the recording goes on in the previous file",
                        path.display()
                    ),
                }
            }
        }
        match item {
            Item::Truth(t) => scene.truth(&t),
            Item::Estimate(e) => scene.estimate(&e),
            Item::Setpoint(s) => {
                if last_command != Some(s.commands_applied) {
                    if s.commands_applied > 0 {
                        scene.event(s.header.sim_time, &command_text(&s), false);
                    }
                    last_command = Some(s.commands_applied);
                }
                let clamped = s.command_clamped != 0;
                if clamped != last_clamped {
                    scene.event(
                        s.header.sim_time,
                        if clamped { "command beyond the legs' reach: clamped" } else { "command within reach" },
                        clamped,
                    );
                    last_clamped = clamped;
                }
                if last_mode != Some(s.mode) {
                    let (text, warning) = match Mode::from_wire(s.mode) {
                        Mode::Walk => ("gait starts", false),
                        Mode::Stand | Mode::Safe => ("standing", false),
                        Mode::Crouch => ("fallen: the legs fold into the crouch", true),
                        Mode::Damp => ("fallen: crouched, the joints damped", true),
                    };
                    scene.event(s.header.sim_time, text, warning);
                    last_mode = Some(s.mode);
                }
                scene.setpoint(&s)
            }
            Item::Command(c) => {
                let safe = Mode::from_wire(c.mode) == Mode::Safe;
                if safe != last_safe {
                    scene.event(
                        c.header.sim_time,
                        if safe { "controller in safe damping mode" } else { "controller tracking again" },
                        safe,
                    );
                    last_safe = safe;
                }
                scene.command(&c)
            }
            Item::Telemetry(t) => scene.telemetry(&t),
            Item::ParamChange(p) => scene.event(p.header.sim_time, &p.describe(), false),
        }
    }
    (segment, 0)
}

fn open_stream(settings: &LoggerSettings) -> Result<rerun::RecordingStream> {
    let mut builder = rerun::RecordingStreamBuilder::new("quadvtc");
    if let Some(id) = &settings.recording_id {
        builder = builder.recording_id(id.clone());
    }
    Ok(match &settings.mode {
        ViewerMode::Save => {
            // A file sink keeps every chunk's metadata in memory for the footer until the end:
            // fewer, larger chunks (a 2-s flush instead of 0.2 s) keep the viewer's memory
            // growth over a long run ten times smaller (a 10-s flush held 180 MB of pending rows).
            let batching = rerun::log::ChunkBatcherConfig {
                flush_tick: Duration::from_secs(2),
                flush_num_bytes: 8 << 20,
                max_bytes_in_flight: BATCHER_BYTES_IN_FLIGHT,
                ..Default::default()
            };
            builder = builder.batcher_config(batching);
            save(builder, &settings.first_file)?
        }
        // Spawn and connect: the default batching, but as little in flight as with a file.
        ViewerMode::Spawn => builder
            .batcher_config(bounded_batching())
            .spawn()
            .map_err(|e| anyhow!("cannot spawn a rerun viewer (is `rerun` 0.36.3 on PATH? see README): {e}"))?,
        ViewerMode::Connect(url) => builder
            .batcher_config(bounded_batching())
            .connect_grpc_opts(url.clone())
            .map_err(|e| anyhow!("cannot connect to the viewer at {url}: {e}"))?,
        ViewerMode::None => {
            return Err(anyhow!("--viewer none: a viewer process needs a sink (save, spawn or connect=URL)"))
        }
    })
}

fn bounded_batching() -> rerun::log::ChunkBatcherConfig {
    rerun::log::ChunkBatcherConfig { max_bytes_in_flight: BATCHER_BYTES_IN_FLIGHT, ..Default::default() }
}

fn save(builder: rerun::RecordingStreamBuilder, path: &Path) -> Result<rerun::RecordingStream> {
    builder.save(path).map_err(|e| anyhow!("cannot write the recording {}: {e}", path.display()))
}

/// The command a set-point says took effect, as the viewer's event line says it.
fn command_text(s: &Setpoint) -> String {
    let source = match s.command_source {
        1 => "scripted",
        2 => "live",
        3 => "timeout",
        _ => "gait",
    };
    if s.command_stand != 0 {
        format!("{source} command: stand")
    } else {
        let [vx, vy, w] = s.command_target;
        format!("{source} command: vx {vx:.3} m/s, vy {vy:.3} m/s, yaw rate {:.1} deg/s", w.to_degrees())
    }
}
