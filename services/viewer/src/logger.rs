//! The viewer's logging thread and where its stream goes.
//!
//! rerun's `log()` can block (a slow or vanished viewer), so it runs on a thread of its own, fed
//! by a bounded queue: the IPC side always drains its subscriptions and sees SIGTERM. With `save`
//! the recording is cut into files every `segment_s` of simulated time: rerun's file sink holds
//! every chunk's metadata in memory until its file closes.

use crate::scene::Scene;
use anyhow::{anyhow, Result};
use quadvtc_shared::messages::{Command, Estimate, Mode, ParamChangeEvent, Setpoint, Telemetry, Truth};
use quadvtc_shared::options::ViewerMode;
use quadvtc_shared::robot::RobotModel;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Duration;

/// Samples the IPC thread may hand to the logging thread before it starts dropping them.
pub const LOG_QUEUE: usize = 8192;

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
}

/// The running logging thread: send [`Item`]s into `queue`; drop it to finish.
pub struct Logger {
    pub queue: mpsc::SyncSender<Item>,
    /// Log calls made and files written, sent once the stream is closed.
    done: mpsc::Receiver<(u64, u32)>,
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
        let robot = robot.clone();
        let thread = std::thread::spawn(move || {
            let mut scene = Scene::new(rec.clone(), &robot, &settings.prefix, settings.frame_every.max(1), settings.curve_every.max(1));
            let segment = draw(&mut scene, &rec, &settings, items);
            let calls = scene.log_calls();
            drop(scene);
            // Dropping the last handle writes the recording's footer.
            let _ = rec.flush_with_timeout(Duration::from_millis(1000));
            drop(rec);
            let _ = done_tx.send((calls, segment));
        });
        Ok(Logger { queue, done, thread })
    }

    /// Close the queue and let the stream close: the log calls made and the files written, or
    /// `None` if the sink did not let go within 1.5 s (a viewer that vanished; abandoned).
    pub fn finish(self) -> Option<(u64, u32)> {
        drop(self.queue);
        match self.done.recv_timeout(Duration::from_millis(1500)) {
            Ok(result) => {
                let _ = self.thread.join();
                Some(result)
            }
            Err(_) => {
                tracing::warn!("the rerun sink did not close within 1.5 s; exiting without it");
                None
            }
        }
    }
}

/// Draw every item until the queue closes; returns the number of files written.
fn draw(scene: &mut Scene, rec: &rerun::RecordingStream, settings: &LoggerSettings, items: mpsc::Receiver<Item>) -> u32 {
    // The layout goes in the first file only: rerun 0.36's Blueprint::send leaks the stream it
    // builds (two threads and ~0.8 MB a call).
    if let Err(e) = scene.send_blueprint() {
        tracing::warn!("no default layout: {e}");
    }
    let _ = scene.log_scene_static();
    let segments_every = (settings.mode == ViewerMode::Save && settings.segment_s > 0.0).then_some(settings.segment_s);
    let (mut last_mode, mut last_safe, mut segment) = (None::<u32>, false, 1u32);
    let (mut last_command, mut last_clamped) = (None, false);
    for item in items {
        if let (Some(every), Item::Truth(t)) = (segments_every, &item) {
            if t.header.sim_time >= every * f64::from(segment) {
                segment += 1;
                let path = quadvtc_ipc::recording_file(&settings.first_file, segment);
                match rec.save(&path) {
                    // Each file carries the static scene.
                    Ok(()) => {
                        let _ = scene.log_scene_static();
                    }
                    Err(e) => tracing::warn!("cannot start {}: {e}; the recording goes on in the previous file", path.display()),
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
                    scene.event(s.header.sim_time, if clamped { "command beyond the legs' reach: clamped" } else { "command within reach" }, clamped);
                    last_clamped = clamped;
                }
                if last_mode != Some(s.mode) {
                    let text = if Mode::from_wire(s.mode) == Mode::Walk { "gait starts" } else { "standing" };
                    scene.event(s.header.sim_time, text, false);
                    last_mode = Some(s.mode);
                }
                scene.setpoint(&s)
            }
            Item::Command(c) => {
                let safe = Mode::from_wire(c.mode) == Mode::Safe;
                if safe != last_safe {
                    scene.event(c.header.sim_time, if safe { "controller in safe damping mode" } else { "controller tracking again" }, safe);
                    last_safe = safe;
                }
                scene.command(&c)
            }
            Item::Telemetry(t) => scene.telemetry(&t),
            Item::ParamChange(p) => scene.event(p.header.sim_time, &p.describe(), false),
        }
    }
    segment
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
            let batching = rerun::log::ChunkBatcherConfig { flush_tick: Duration::from_secs(2), flush_num_bytes: 8 << 20, ..Default::default() };
            builder = builder.batcher_config(batching);
            save(builder, &settings.first_file)?
        }
        ViewerMode::Spawn => builder.spawn().map_err(|e| anyhow!("cannot spawn a rerun viewer (is `rerun` 0.36.3 on PATH? see README): {e}"))?,
        ViewerMode::Connect(url) => builder.connect_grpc_opts(url.clone()).map_err(|e| anyhow!("cannot connect to the viewer at {url}: {e}"))?,
        ViewerMode::None => return Err(anyhow!("--viewer none: a viewer process needs a sink (save, spawn or connect=URL)")),
    })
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
