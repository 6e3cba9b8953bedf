//! The machine's own floor for a real-time tick, measured with no stack running: a bare 1-kHz
//! loop on one CPU, sleeping to absolute deadlines as physics does (how late each wake-up is),
//! then busy for as long (the longest gap between two reads of the clock: time the CPU was
//! taken away). What the stack's real-time figures are compared against in `quadvtc bench`.

use crate::launch_file::pin_current_thread;
use anyhow::Result;
use quadvtc_shared::data::stats::LatencyUs;
use quadvtc_shared::run::metrics::LatencyHistogram;
use serde::Serialize;
use std::time::{Duration, Instant};

/// One probe's figures.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct TimerFloor {
    pub cpu: usize,
    pub seconds: f64,
    /// Wake-ups measured (one per ms of the sleeping half).
    pub ticks: u64,
    /// Lateness of each wake-up from a 1-ms periodic sleep, µs.
    pub wake_late_us: LatencyUs,
    /// Wake-ups more than 1 ms late (a whole tick lost).
    pub wakes_over_1ms: u64,
    /// Busy loop: the longest time between two clock reads, µs, and how many gaps exceeded 1 ms.
    pub busy_max_gap_us: f64,
    pub busy_gaps_over_1ms: u64,
}

/// Probe `cpu` for `seconds` asleep, then `seconds` busy, on a thread of its own.
pub fn probe(cpu: usize, seconds: f64) -> Result<TimerFloor> {
    std::thread::spawn(move || -> Result<TimerFloor> {
        pin_current_thread(&[cpu])?;
        let mut late = LatencyHistogram::new();
        let mut over = 0;
        let ticks = (seconds * 1000.0).round() as u64;
        let start = Instant::now();
        for k in 1..=ticks {
            let due = start + Duration::from_millis(k);
            // The same sleep physics takes to its tick (std's, relative to now).
            if let Some(left) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(left);
            }
            let ns = Instant::now().saturating_duration_since(due).as_nanos() as u64;
            late.record_ns(ns);
            over += u64::from(ns > 1_000_000);
        }
        let (mut max_gap, mut gaps) = (Duration::ZERO, 0);
        let end = Instant::now() + Duration::from_secs_f64(seconds);
        let mut previous = Instant::now();
        while previous < end {
            let now = Instant::now();
            let gap = now - previous;
            max_gap = max_gap.max(gap);
            gaps += u64::from(gap > Duration::from_millis(1));
            previous = now;
        }
        Ok(TimerFloor {
            cpu,
            seconds,
            ticks: late.count(),
            wake_late_us: late.summary_us(),
            wakes_over_1ms: over,
            busy_max_gap_us: max_gap.as_secs_f64() * 1e6,
            busy_gaps_over_1ms: gaps,
        })
    })
    .join()
    .map_err(|_| anyhow::anyhow!("the timer probe's thread panicked"))?
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_short_probe_sees_every_tick_and_wakes_no_earlier_than_asked() {
        let cpu = crate::launch_file::launcher_cpus()[0];
        let start = Instant::now();
        let f = probe(cpu, 0.05).unwrap();
        assert_eq!((f.cpu, f.ticks), (cpu, 50));
        assert!(start.elapsed() >= Duration::from_millis(100), "50 ms asleep at 1 kHz, then 50 ms busy");
        assert!(f.wake_late_us.max >= f.wake_late_us.p50 && f.busy_max_gap_us > 0.0, "{f:?}");
    }
}
