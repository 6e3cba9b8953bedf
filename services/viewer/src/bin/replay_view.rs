//! quadvtc-replay-view: a replay's rerun recording, the recorded and the replayed curves side by
//! side (`quadvtc replay` runs it). Each curve is `replay/<stream>/<field>/{recorded,replayed}`
//! on the `sim_time` timeline: the estimate's attitude, velocity and height, the set-point's
//! posture correction and the lf leg's joint targets, every joint torque of the command.

use anyhow::{anyhow, Context, Result};
use clap::Parser;
use quadvtc_shared::data::record::{stream_path, StreamFile};
use std::path::PathBuf;

#[derive(Parser)]
#[command(about = "Write a replay's rerun recording: the recorded and the replayed control path side by side")]
struct Args {
    /// The recorded run's directory
    #[arg(long)]
    recorded: PathBuf,
    /// The replay's output directory (its record/ folder)
    #[arg(long)]
    replayed: PathBuf,
    /// The .rrd file to write
    #[arg(long)]
    out: PathBuf,
    /// A line of text to log as the replay's summary
    #[arg(long, default_value = "")]
    summary: String,
}

/// (stream, field, scale to the unit in the name, curve name).
const CURVES: [(&str, &str, f64, &str); 19] = [
    ("estimate", "roll_pitch_yaw[0]", 57.29577951308232, "roll_deg"),
    ("estimate", "roll_pitch_yaw[1]", 57.29577951308232, "pitch_deg"),
    ("estimate", "roll_pitch_yaw[2]", 57.29577951308232, "yaw_deg"),
    ("estimate", "body_velocity[0]", 1.0, "vx_mps"),
    ("estimate", "body_height", 1.0, "height_m"),
    ("setpoint", "posture_correction[0]", 57.29577951308232, "correction_roll_deg"),
    ("setpoint", "posture_correction[1]", 57.29577951308232, "correction_pitch_deg"),
    ("setpoint", "q_desired[1]", 1.0, "lf_hip_q_d_rad"),
    ("setpoint", "q_desired[2]", 1.0, "lf_knee_q_d_rad"),
    ("command", "torques[0]", 1.0, "lf_side_nm"),
    ("command", "torques[1]", 1.0, "lf_hip_nm"),
    ("command", "torques[2]", 1.0, "lf_knee_nm"),
    ("command", "torques[4]", 1.0, "rf_hip_nm"),
    ("command", "torques[5]", 1.0, "rf_knee_nm"),
    ("command", "torques[7]", 1.0, "lh_hip_nm"),
    ("command", "torques[8]", 1.0, "lh_knee_nm"),
    ("command", "torques[10]", 1.0, "rh_hip_nm"),
    ("command", "torques[11]", 1.0, "rh_knee_nm"),
    ("command", "torques[3]", 1.0, "rf_side_nm"),
];

fn main() {
    if let Err(e) = run(Args::parse()) {
        eprintln!("quadvtc-replay-view: {e:#}");
        std::process::exit(1);
    }
}

fn run(args: Args) -> Result<()> {
    let rec = rerun::RecordingStreamBuilder::new("quadvtc-replay")
        .save(&args.out)
        .map_err(|e| anyhow!("cannot write {}: {e}", args.out.display()))?;
    for (side, dir) in [("recorded", &args.recorded), ("replayed", &args.replayed)] {
        for stream in ["estimate", "setpoint", "command"] {
            // A recording cut short by a dead writer is drawn up to its last whole record.
            let (file, _) = StreamFile::open_up_to_cut(&stream_path(dir, stream)).map_err(|e| anyhow!("{e}"))?;
            let time =
                file.header.fields.iter().find(|f| f.name == "header.sim_time").context("no header.sim_time")?.clone();
            let curves: Vec<_> = CURVES
                .iter()
                .filter(|c| c.0 == stream)
                .filter_map(|(_, field, scale, name)| {
                    file.header
                        .fields
                        .iter()
                        .find(|f| f.name == *field)
                        .map(|f| (f.clone(), *scale, format!("replay/{stream}/{name}/{side}")))
                })
                .collect();
            for k in 0..file.len() {
                rec.set_duration_secs("sim_time", file.value(k, &time));
                for (field, scale, path) in &curves {
                    rec.log(path.as_str(), &rerun::Scalars::single(file.value(k, field) * scale))
                        .map_err(|e| anyhow!("{e}"))?;
                }
            }
        }
    }
    if !args.summary.is_empty() {
        rec.set_duration_secs("sim_time", 0.0);
        rec.log("replay/summary", &rerun::TextLog::new(args.summary.as_str())).map_err(|e| anyhow!("{e}"))?;
    }
    rec.flush_blocking().map_err(|e| anyhow!("cannot write {}: {e}", args.out.display()))?;
    Ok(())
}
