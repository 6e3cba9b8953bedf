//! The stack's nodes as plain structs: everything a service does per tick, with no IPC.
//!
//! A node takes the samples that arrived, is stepped with the time, and returns what to send. A
//! service binary is the adapter around it (iceoryx2 ports, the WaitSet loop, faults, logging,
//! stats file); the same node can be stepped in a test or in one process.

pub mod controller;
pub mod drives;
pub mod estimator;
pub mod planner;

pub use crate::run::options::{Clock, ControllerKind};
pub use controller::{ControllerAnswer, ControllerEvent, ControllerNode, ControllerStats};
pub use drives::{Drives, DrivesEvent, DrivesStats};
pub use estimator::{EstimatorAnswer, EstimatorEvent, EstimatorNode, EstimatorStats};
pub use planner::{PlannerAnswer, PlannerEvent, PlannerNode, PlannerStats};

/// A node's answer to one tick's input: the sample to send, and which tick it answers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Answer<T> {
    pub sample: T,
    /// The input's tick and simulation time (s).
    pub tick: u64,
    pub sim_time: f64,
    /// The answer to a tick answered before (a re-sent input), from the cache.
    pub repeat: bool,
    /// Time spent computing it, ns (0 for a repeat).
    pub compute_ns: u64,
}

/// A real-time run's first ticks run as lockstep ones do: physics waits for each Command and the
/// controller for each tick's own set-point, with no deadline and no watchdog; the real-time
/// schedule starts at this tick. Every process's first ticks are slow, over more than one tick
/// (first touches of shared memory and code, cold caches), and a control loop that has not yet
/// run warm has no schedule worth keeping. 10 ms at 1 kHz.
pub const REALTIME_WARMUP_TICKS: u64 = 10;

/// The node's live parameters ([`crate::run::params::Tunable`]) through its `params` field.
macro_rules! tunable {
    ($node:ty, $owner:ident) => {
        impl crate::run::params::Tunable for $node {
            fn owner(&self) -> crate::run::params::Owner {
                crate::run::params::Owner::$owner
            }
            fn config(&self) -> &crate::config::Config {
                self.params.config()
            }
            fn set_param(
                &mut self,
                key: &str,
                value: &str,
            ) -> Result<(String, String), crate::run::params::ParamError> {
                self.params.set(key, value)
            }
            fn take_param_changes(&mut self) -> Vec<crate::run::params::ParamChange> {
                self.params.drain_applied().collect()
            }
            fn resume_params(
                &mut self,
                log: &[crate::run::params::ParamChange],
            ) -> Result<(), crate::run::params::ParamError> {
                self.params.resume(log)
            }
        }
    };
}
pub(crate) use tunable;

/// The last tick a node answered and its answer, so that a repeated tick is answered from the
/// cache — never with a second filter or planner step — and a lockstep run stays deterministic.
#[derive(Debug, Clone, Copy, Default)]
pub struct LastAnswer<T: Copy> {
    last: Option<(u64, T)>,
}

/// What a tick is to a node that has answered up to some tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Seen<T> {
    /// The tick last answered, again (a re-sent sample): this was the answer.
    Repeat(T),
    /// Older than the last answered tick: nothing to do.
    Old,
    /// A tick not answered yet.
    New,
}

impl<T: Copy> LastAnswer<T> {
    pub fn check(&self, tick: u64) -> Seen<T> {
        match self.last {
            Some((last, answer)) if tick == last => Seen::Repeat(answer),
            Some((last, _)) if tick < last => Seen::Old,
            _ => Seen::New,
        }
    }

    pub fn record(&mut self, tick: u64, answer: T) {
        self.last = Some((tick, answer));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn repeated_ticks_are_answered_from_the_cache() {
        let mut cache = LastAnswer::<u32>::default();
        assert_eq!(cache.check(0), Seen::New);
        cache.record(0, 10);
        assert_eq!(cache.check(0), Seen::Repeat(10));
        assert_eq!(cache.check(1), Seen::New);
        cache.record(5, 50);
        assert_eq!(cache.check(4), Seen::Old);
        assert_eq!(cache.check(5), Seen::Repeat(50));
    }

    #[test]
    fn clocks_read_and_print_by_name() {
        assert_eq!("realtime".parse::<Clock>(), Ok(Clock::Realtime));
        assert_eq!(Clock::Lockstep.to_string(), "lockstep");
        assert_eq!("wall".parse::<Clock>().unwrap_err(), "'wall' is not one of lockstep, realtime");
    }
}
