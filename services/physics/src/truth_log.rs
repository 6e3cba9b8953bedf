//! `truth.csv`: the simulator's ground truth, one row per tick, for evaluation and figures.
//!
//! Columns: `tick, time_s, x_m, y_m, z_m, roll_deg, pitch_deg, yaw_deg`, then each foot's world
//! position `<leg>_x_m, <leg>_y_m, <leg>_z_m` (lf, rf, lh, rh), then `<leg>_contact` (0/1).
//! Fixed decimals, so that two runs of the same build and config are byte-identical.

use crate::sim::TruthState;
use anyhow::{Context, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

pub struct TruthLog {
    path: PathBuf,
    out: std::io::BufWriter<std::fs::File>,
}

/// Contact threshold for the log's contact columns, N.
const CONTACT_N: f64 = 1.0;

impl TruthLog {
    pub fn create(path: &Path) -> Result<Self> {
        let file = std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
        let mut out = std::io::BufWriter::new(file);
        let mut header = String::from("tick,time_s,x_m,y_m,z_m,roll_deg,pitch_deg,yaw_deg");
        for leg in ["lf", "rf", "lh", "rh"] {
            header += &format!(",{leg}_x_m,{leg}_y_m,{leg}_z_m");
        }
        for leg in ["lf", "rf", "lh", "rh"] {
            header += &format!(",{leg}_contact");
        }
        writeln!(out, "{header}")?;
        Ok(TruthLog { path: path.to_path_buf(), out })
    }

    pub fn write(&mut self, tick: u64, t: &TruthState) -> Result<()> {
        let (roll, pitch, yaw) = t.body_attitude.euler_angles();
        let p = t.body_position;
        write!(
            self.out,
            "{tick},{:.6},{:.9},{:.9},{:.9},{:.6},{:.6},{:.6}",
            t.time,
            p.x,
            p.y,
            p.z,
            roll.to_degrees(),
            pitch.to_degrees(),
            yaw.to_degrees()
        )
        .with_context(|| format!("writing {}", self.path.display()))?;
        for f in &t.foot_positions {
            write!(self.out, ",{:.9},{:.9},{:.9}", f.x, f.y, f.z)?;
        }
        for force in &t.foot_normal_forces {
            write!(self.out, ",{}", u8::from(*force > CONTACT_N))?;
        }
        writeln!(self.out)?;
        Ok(())
    }

    pub fn finish(mut self) -> Result<()> {
        self.out.flush().with_context(|| format!("writing {}", self.path.display()))
    }
}
