//! Where one tick's time goes: the Sensors → Command chain cut into its hand-offs and its
//! stages' compute, from the [`ChainStamps`] that Estimate, Setpoint and Command carry on.
//!
//! Physics records every answered tick (fixed histograms: memory stays flat however long the
//! run) and keeps the breakdown of the slowest ticks, which is what a stall looks like.

use crate::data::messages::{ChainStamps, Command};
use crate::data::stats::{ChainProfileUs, SlowTick};
use crate::run::metrics::LatencyHistogram;

/// The seven parts of a tick's chain, in order; their durations add up to Sensors→Command.
pub const STAGES: [&str; 7] =
    ["to_estimator", "estimator", "to_planner", "planner", "to_controller", "controller", "to_physics"];

/// How many of the slowest ticks are kept with their breakdown.
pub const SLOW_TICKS_KEPT: usize = 8;

/// The durations of the seven parts (ns), or `None` when a stage did not stamp (one process, a
/// stale set-point, a repeated answer) or the stamps are out of order.
pub fn stage_durations_ns(
    sensors_sent_ns: u64,
    chain: &ChainStamps,
    command_sent_ns: u64,
    received_ns: u64,
) -> Option<[u64; 7]> {
    let sent = [chain.sent_ns[0], chain.sent_ns[1], command_sent_ns];
    let points =
        [sensors_sent_ns, chain.took_ns[0], sent[0], chain.took_ns[1], sent[1], chain.took_ns[2], sent[2], received_ns];
    if points.contains(&0) || points.windows(2).any(|w| w[1] < w[0]) {
        return None;
    }
    let mut d = [0; 7];
    for k in 0..7 {
        d[k] = points[k + 1] - points[k];
    }
    Some(d)
}

/// The accumulator physics keeps over a run.
#[derive(Debug, Clone)]
pub struct ChainProfile {
    stages: Vec<LatencyHistogram>,
    /// Ticks whose chain could not be cut (see [`stage_durations_ns`]).
    pub unstamped: u64,
    slowest: Vec<SlowTick>,
}

impl Default for ChainProfile {
    fn default() -> Self {
        Self::new()
    }
}

impl ChainProfile {
    pub fn new() -> Self {
        ChainProfile {
            stages: (0..STAGES.len()).map(|_| LatencyHistogram::new()).collect(),
            unstamped: 0,
            slowest: Vec::with_capacity(SLOW_TICKS_KEPT + 1),
        }
    }

    /// Record the answer to tick `tick`, received at `received_ns`, to Sensors sent at
    /// `sensors_sent_ns` (all CLOCK_MONOTONIC).
    pub fn record(&mut self, tick: u64, sensors_sent_ns: u64, command: &Command, received_ns: u64) {
        let Some(d) = stage_durations_ns(sensors_sent_ns, &command.chain, command.header.send_time_ns, received_ns)
        else {
            self.unstamped += 1;
            return;
        };
        for (h, &ns) in self.stages.iter_mut().zip(&d) {
            h.record_ns(ns);
        }
        let total_us = (received_ns - sensors_sent_ns) as f64 / 1e3;
        if self.slowest.len() < SLOW_TICKS_KEPT || total_us > self.slowest.last().map_or(0.0, |s| s.total_us) {
            let at = self.slowest.partition_point(|s| s.total_us >= total_us);
            self.slowest.insert(at, SlowTick { tick, total_us, stages_us: d.map(|ns| ns as f64 / 1e3) });
            self.slowest.truncate(SLOW_TICKS_KEPT);
        }
    }

    /// The profile as the stats file carries it.
    pub fn summary(&self) -> ChainProfileUs {
        ChainProfileUs {
            stages: STAGES.iter().zip(&self.stages).map(|(name, h)| (name.to_string(), h.summary_us())).collect(),
            ticks: self.stages.first().map_or(0, LatencyHistogram::count),
            unstamped: self.unstamped,
            slowest: self.slowest.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::messages::Header;

    fn command(took: [u64; 3], sent: [u64; 2], command_sent: u64) -> Command {
        Command {
            header: Header { send_time_ns: command_sent, ..Default::default() },
            chain: ChainStamps { took_ns: took, sent_ns: [sent[0], sent[1], 0] },
            ..Default::default()
        }
    }

    #[test]
    fn the_parts_add_up_to_the_whole_and_the_slowest_ticks_are_kept_in_order() {
        let mut p = ChainProfile::new();
        for tick in 0..20u64 {
            let base = (tick + 1) * 1_000_000;
            // hops of 5 µs, stages of 10 µs; tick 7 has a 3-ms hop into the planner.
            let stall = if tick == 7 { 3_000_000 } else { 0 };
            let c = command(
                [base + 5_000, base + 20_000 + stall, base + 35_000 + stall],
                [base + 15_000, base + 30_000 + stall],
                base + 45_000 + stall,
            );
            p.record(tick, base, &c, base + 50_000 + stall);
        }
        let s = p.summary();
        assert_eq!(s.ticks, 20);
        assert_eq!(s.slowest.len(), SLOW_TICKS_KEPT);
        assert_eq!(s.slowest[0].tick, 7);
        assert!((s.slowest[0].total_us - 3050.0).abs() < 1e-9);
        assert!((s.slowest[0].stages_us.iter().sum::<f64>() - s.slowest[0].total_us).abs() < 1e-9);
        assert!(
            (s.slowest[0].stages_us[2] - 3005.0).abs() < 1e-9,
            "the stall is in the hand-off to the planner: {:?}",
            s.slowest[0].stages_us
        );
        assert!(s.slowest.windows(2).all(|w| w[0].total_us >= w[1].total_us));
        let to_planner = &s.stages.iter().find(|(n, _)| n == "to_planner").unwrap().1;
        assert_eq!(to_planner.p50, 5.5);
        assert!((to_planner.max - 3005.0).abs() < 1e-9);
    }

    #[test]
    fn a_chain_with_a_missing_or_backward_stamp_is_counted_not_cut() {
        let mut p = ChainProfile::new();
        p.record(0, 1_000, &command([0, 3_000, 4_000], [2_500, 3_500], 4_500), 5_000);
        p.record(1, 1_000, &command([2_000, 1_500, 4_000], [2_500, 3_500], 4_500), 5_000);
        assert_eq!(p.summary().ticks, 0);
        assert_eq!(p.unstamped, 2);
    }
}
