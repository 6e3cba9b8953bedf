//! `truth.csv`: the simulator's ground truth, one row per tick, for evaluation and figures. The
//! row and its columns are [`quadvtc_shared::logs::TruthRecord`].

use crate::sim::TruthState;
use anyhow::{Context, Result};
use quadvtc_shared::logs::TruthRecord;
use std::io::Write;
use std::path::{Path, PathBuf};

pub struct TruthLog {
    path: PathBuf,
    out: std::io::BufWriter<std::fs::File>,
}

/// Contact threshold for the log's contact columns, N.
const CONTACT_N: f64 = 1.0;

/// The log's row for `tick` of the simulator's state.
pub fn truth_record(tick: u64, t: &TruthState) -> TruthRecord {
    let (roll, pitch, yaw) = t.body_attitude.euler_angles();
    TruthRecord {
        tick,
        time_s: t.time,
        position_m: t.body_position.into(),
        roll_deg: roll.to_degrees(),
        pitch_deg: pitch.to_degrees(),
        yaw_deg: yaw.to_degrees(),
        feet_m: t.foot_positions.map(Into::into),
        contacts: t.foot_normal_forces.map(|f| f > CONTACT_N),
    }
}

impl TruthLog {
    pub fn create(path: &Path) -> Result<Self> {
        let file = std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
        let mut out = std::io::BufWriter::new(file);
        TruthRecord::write_header(&mut out).with_context(|| format!("writing {}", path.display()))?;
        Ok(TruthLog { path: path.to_path_buf(), out })
    }

    pub fn write(&mut self, tick: u64, t: &TruthState) -> Result<()> {
        truth_record(tick, t).write_row(&mut self.out).with_context(|| format!("writing {}", self.path.display()))
    }

    pub fn finish(&mut self) -> Result<()> {
        self.out.flush().with_context(|| format!("writing {}", self.path.display()))
    }
}
