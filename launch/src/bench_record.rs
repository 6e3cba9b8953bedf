//! The recording's cost on the loop, in one thread: two in-process stacks
//! ([`InProcessStack`]) of the same trot, one recording its control path and one not, stepped by
//! turns in blocks of [`BLOCK_TICKS`] on one CPU, each block timed.
//!
//! Both stacks do the same work tick for tick (lockstep is deterministic), and a block pair
//! lasts some 50–100 ms, so a host whose speed moves from one run to the next (the four-process
//! runs of `bench --only record`: 1.8 s and 3.1 s a minute apart) moves both halves of a pair
//! alike. What is left is what the recording adds to a tick: the copy of each sample into its
//! ring and whatever that copy evicts from the caches of the rest of the tick. Measured against
//! a tick with no hand-offs, it is an upper bound for the same cost in the four-process run.

use anyhow::{anyhow, Result};
use quadvtc_physics::in_process::InProcessStack;
use quadvtc_shared::config::Config;
use quadvtc_shared::data::record::ControlPathRecorder;
use quadvtc_shared::robot::RobotModel;
use quadvtc_shared::run::options::ControllerKind;
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

/// Ticks a stack runs before the other takes its turn.
pub const BLOCK_TICKS: u64 = 50;

/// What one interleaved run measured.
#[derive(Debug, Clone, Serialize)]
pub struct Interleaved {
    pub ticks: u64,
    /// Each block pair's time recorded over not recorded.
    pub pair_ratios: Vec<f64>,
    /// Total time of the recorded blocks, of the others, s.
    pub recorded_s: f64,
    pub not_recorded_s: f64,
}

impl Interleaved {
    /// The median of the pairs' ratios, less one, in %.
    pub fn overhead_pct(&self) -> f64 {
        let mut sorted = self.pair_ratios.clone();
        sorted.sort_by(f64::total_cmp);
        (sorted.get(sorted.len() / 2).copied().unwrap_or(f64::NAN) - 1.0) * 100.0
    }
}

/// `duration_s` of the trot of `robot` under `controller`, on `cpu`, the recorded stack writing
/// into `dir`.
pub fn run(
    robot: &RobotModel,
    config: &Config,
    controller: ControllerKind,
    duration_s: f64,
    cpu: usize,
    dir: &Path,
) -> Result<Interleaved> {
    let (robot, config, dir) = (robot.clone(), config.clone(), dir.to_path_buf());
    // On a thread of its own, pinned before the recorder starts: its writer threads then go to
    // the other CPUs, as they do in a service.
    std::thread::spawn(move || -> Result<Interleaved> {
        crate::launch_file::pin_current_thread(&[cpu])?;
        std::fs::create_dir_all(&dir)?;
        let mut recorded = InProcessStack::new(&robot, &config, controller)?;
        recorded.record_into(ControlPathRecorder::create(&dir, "bench").map_err(|e| anyhow!("{e}"))?);
        let mut plain = InProcessStack::new(&robot, &config, controller)?;
        let ticks = (duration_s / config.dt()).round() as u64;
        let (mut pair_ratios, mut recorded_s, mut not_recorded_s) = (Vec::new(), 0.0, 0.0);
        let mut done = 0;
        while done < ticks {
            let n = BLOCK_TICKS.min(ticks - done);
            // Which stack goes first alternates: neither always finds the other's caches.
            let (a, b) =
                if pair_ratios.len() % 2 == 0 { (&mut recorded, &mut plain) } else { (&mut plain, &mut recorded) };
            let first = block(a, n)?;
            let second = block(b, n)?;
            let (with, without) = if pair_ratios.len() % 2 == 0 { (first, second) } else { (second, first) };
            pair_ratios.push(with / without);
            recorded_s += with;
            not_recorded_s += without;
            done += n;
        }
        recorded.finish_recording().map_err(|e| anyhow!("{e}"))?;
        Ok(Interleaved { ticks, pair_ratios, recorded_s, not_recorded_s })
    })
    .join()
    .map_err(|_| anyhow!("the interleaved recording benchmark panicked"))?
}

/// Step `stack` `n` ticks; the time taken, s.
fn block(stack: &mut InProcessStack, n: u64) -> Result<f64> {
    let start = Instant::now();
    for _ in 0..n {
        std::hint::black_box(stack.step()?);
    }
    Ok(start.elapsed().as_secs_f64())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_overhead_is_the_median_pair_less_one() {
        let i = Interleaved {
            ticks: 250,
            pair_ratios: vec![1.10, 0.90, 1.02, 5.0, 1.01],
            recorded_s: 0.0,
            not_recorded_s: 0.0,
        };
        // One slow pair (a stall) does not move it.
        assert!((i.overhead_pct() - 2.0).abs() < 1e-9, "{}", i.overhead_pct());
        let none = Interleaved { ticks: 0, pair_ratios: vec![], recorded_s: 0.0, not_recorded_s: 0.0 };
        assert!(none.overhead_pct().is_nan());
    }
}
