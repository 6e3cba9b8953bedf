//! `quadvtc replay RUN_DIR --out DIR`: a run's recorded control path through the nodes again
//! ([`quadvtc_shared::run::replay`]), with the run's config or another, and what differs.
//!
//! Writes `DIR/record/` (the replayed streams, in the recording's format: a replay can be
//! replayed), `DIR/replay.json` (identical or not; per stream and field the RMS and largest
//! difference and the first differing tick), `DIR/replay.rrd` (recorded and replayed curves side
//! by side, by `quadvtc-replay-view`) and `DIR/config.toml` (the config replayed with). Every
//! input is read and checked before anything is written.

use anyhow::{anyhow, bail, Context, Result};
use quadvtc_shared::data::record::{stream_path, ControlPathRecorder, StreamFile};
use quadvtc_shared::nodes::ControllerKind;
use quadvtc_shared::run::derived::DerivedConfig;
use quadvtc_shared::run::params;
use quadvtc_shared::run::replay::{self, ReplayFrom, StreamDiff, Streams};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub struct ReplayRequest {
    pub run_dir: PathBuf,
    pub out: PathBuf,
    pub config: Option<PathBuf>,
    pub from: ReplayFrom,
    pub controller: Option<ControllerKind>,
}

/// The streams compared, in the order of the chain.
const OUTPUTS: [&str; 4] = ["estimate", "setpoint", "command", "velocity_command"];

pub fn replay(r: &ReplayRequest) -> Result<serde_json::Value> {
    let run = &r.run_dir;
    if !run.is_dir() {
        bail!("{}: no such run directory", run.display());
    }
    if r.out.canonicalize().ok().is_some_and(|o| Some(o) == run.canonicalize().ok()) {
        bail!("--out {}: that is the recorded run's own directory; give a new one", r.out.display());
    }
    // Every input first: nothing is written if one is bad.
    let (recorded, ends) = Streams::read(run).map_err(|e| anyhow!("{e}"))?;
    let chain_end = recorded.chain_end();
    let run_config = run.join("config.toml");
    if !run_config.is_file() {
        bail!("{}: no config.toml (the run's resolved config is needed to replay it)", run.display());
    }
    let derived = DerivedConfig::from_file(&run_config).map_err(|e| anyhow!("{e}"))?;
    let derived = match &r.config {
        Some(file) => derived.with_file(file).map_err(|e| anyhow!("{e}"))?,
        None => derived,
    };
    let config = derived.load(r.config.as_deref().unwrap_or(&run_config)).map_err(|e| anyhow!("{e}"))?;
    let robot = config.load_robot().map_err(|e| anyhow!("{}: {e}", config.urdf.display()))?;
    let controller = match r.controller {
        Some(c) => c,
        None => controller_of(run)?,
    };
    let log = params::read_log(&run.join("params.log")).map_err(|e| anyhow!(e))?;

    let replayed = replay::replay(&recorded, &config, &robot, controller, r.from, &log)
        .map_err(|e| anyhow!("{}: {e}", run.display()))?;

    std::fs::create_dir_all(&r.out).with_context(|| format!("cannot create {}", r.out.display()))?;
    std::fs::write(r.out.join("config.toml"), derived.text())
        .with_context(|| format!("cannot write {}", r.out.join("config.toml").display()))?;
    let mut out = ControlPathRecorder::create(&r.out, "replay").map_err(|e| anyhow!("{e}"))?;
    let write = |out: &mut ControlPathRecorder| -> Result<(), quadvtc_shared::data::record::RecordError> {
        replayed.sensors.iter().try_for_each(|s| out.sensors.write(s))?;
        replayed.estimate.iter().try_for_each(|s| out.estimate.write(s))?;
        replayed.setpoint.iter().try_for_each(|s| out.setpoint.write(s))?;
        replayed.command.iter().try_for_each(|s| out.command.write(s))?;
        replayed.velocity_command.iter().try_for_each(|s| out.velocity_command.write(s))?;
        out.finish()
    };
    write(&mut out).map_err(|e| anyhow!("{e}"))?;

    let mut streams = BTreeMap::new();
    for stream in OUTPUTS {
        let (a, _) = StreamFile::open_up_to_cut(&stream_path(run, stream)).map_err(|e| anyhow!("{e}"))?;
        let b = StreamFile::open(&stream_path(&r.out, stream)).map_err(|e| anyhow!("{e}"))?;
        streams.insert(stream, replay::compare(&a, &b, chain_end.unwrap_or(u64::MAX)));
    }
    eprintln!("quadvtc replay: {}", describe_ends(&ends, chain_end));
    let identical = streams.values().all(|d| d.identical);
    let line = describe(identical, &streams);
    let summary = serde_json::json!({
        "identical": identical,
        "summary": line,
        "run_dir": run.display().to_string(),
        "from": r.from,
        "controller": controller.to_string(),
        "config": r.config.as_ref().map(|c| c.display().to_string()),
        "sensors_ticks": recorded.sensors.len(),
        // Where each recorded stream ends, and the tick replayed and compared up to.
        "stream_ends": ends,
        "replayed_up_to_tick": chain_end,
        "param_changes_applied": log.len(),
        "streams": streams,
    });
    let json_path = r.out.join("replay.json");
    std::fs::write(&json_path, serde_json::to_string_pretty(&summary)? + "\n")
        .with_context(|| format!("cannot write {}", json_path.display()))?;

    let view = crate::processes::resolve_binary("quadvtc-replay-view");
    let rrd = r.out.join("replay.rrd");
    let status = std::process::Command::new(&view)
        .args([
            "--recorded".as_ref(),
            run.as_os_str(),
            "--replayed".as_ref(),
            r.out.as_os_str(),
            "--out".as_ref(),
            rrd.as_os_str(),
            "--summary".as_ref(),
            line.as_ref(),
        ])
        .status()
        .with_context(|| format!("cannot start {}", view.display()))?;
    if !status.success() {
        bail!("{} failed ({status}): no {}", view.display(), rrd.display());
    }
    Ok(summary)
}

/// Where the recording's streams end, as one line: `sensors 9999, estimate 9999, ...; replayed up
/// to tick 9999`, with the bytes of a record cut short.
fn describe_ends(ends: &BTreeMap<&str, replay::StreamEnd>, chain_end: Option<u64>) -> String {
    let parts: Vec<String> = ["sensors", "estimate", "setpoint", "command", "velocity_command"]
        .iter()
        .filter_map(|name| ends.get(name).map(|e| (name, e)))
        .map(|(name, e)| {
            let last = e.last_tick.map(|t| format!("tick {t}")).unwrap_or_else(|| "empty".into());
            let cut = if e.dropped_bytes > 0 {
                format!(" (+{} bytes of a record cut short, left out)", e.dropped_bytes)
            } else {
                String::new()
            };
            format!("{name} ends at {last}{cut}")
        })
        .collect();
    let end = chain_end
        .map(|t| format!("replayed and compared up to tick {t}, the last the whole chain recorded"))
        .unwrap_or_else(|| "nothing to replay".into());
    format!("{}; {end}", parts.join(", "))
}

/// The controller the run was made with, from its summary.
fn controller_of(run: &Path) -> Result<ControllerKind> {
    let path = run.join("summary.json");
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!("{}: cannot read it to learn the run's controller (or pass --controller)", path.display())
    })?;
    let json: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
    let name = json["controller"]
        .as_str()
        .ok_or_else(|| anyhow!("{}: no \"controller\" (pass --controller)", path.display()))?;
    name.parse().map_err(|e| anyhow!("{}: controller: {e}", path.display()))
}

/// One line: identical, or the largest differences per stream.
pub fn describe(identical: bool, streams: &BTreeMap<&str, StreamDiff>) -> String {
    if identical {
        return "identical: every replayed stream equals the recorded one bit for bit (wall-clock stamps aside)".into();
    }
    let mut parts = Vec::new();
    for (name, d) in streams.iter().filter(|(_, d)| !d.identical) {
        let worst = d.fields.iter().max_by(|a, b| a.1.rms.total_cmp(&b.1.rms));
        let worst = worst
            .map(|(f, x)| {
                format!("; largest RMS {f} {:.3e} (max {:.3e}, from tick {})", x.rms, x.max, x.first_differing_tick)
            })
            .unwrap_or_default();
        parts.push(format!(
            "{name}: {} of {} fields differ, {} / {} ticks only recorded / replayed{worst}",
            d.fields_differing, d.fields_compared, d.ticks_only_recorded, d.ticks_only_replayed
        ));
    }
    format!("differs: {}", parts.join(" | "))
}
