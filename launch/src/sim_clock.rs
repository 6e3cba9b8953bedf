//! The simulation's clock as the launcher sees it, for timing pause faults: a pause's `from_s`
//! is simulation time, as every other fault's window is (physics applies those itself).
//!
//! The launcher reads physics's telemetry (one sample every [`TELEMETRY_EVERY_TICKS`] ticks,
//! carrying the tick's simulation time and its send time). In real time it carries the clock on
//! from the last sample by the monotonic time since it was sent, for at most one telemetry
//! period: a physics that stopped (a stall, its own pause) stops the clock too, rather than
//! letting the wall clock run ahead of the simulated world. In lockstep the simulation runs at
//! its own pace, so the clock moves by whole telemetry periods only.
//!
//! Timing pauses on the wall clock from "services ready" put them anywhere in the first second
//! of a busy host's run (docs/reliability.md).

use anyhow::Result;
use quadvtc_ipc::{monotonic_ns, open_node, Inbox, Ipc, TELEMETRY_EVERY_TICKS};
use quadvtc_shared::data::messages::Telemetry;
use quadvtc_shared::run::options::Clock;

/// Physics's simulation time, followed through its telemetry.
pub struct SimClock {
    // The inbox's port belongs to the node: dropped first.
    inbox: Inbox<Telemetry>,
    _node: iceoryx2::node::Node<Ipc>,
    clock: Clock,
    /// One telemetry period, s.
    period_s: f64,
    /// The latest physics sample: (simulation time s, send time ns).
    last: Option<(f64, u64)>,
    samples: Vec<Telemetry>,
}

impl SimClock {
    /// Join run `run_id` as a node of its own; `dt` is the control period, s.
    pub fn join(run_id: &str, clock: Clock, dt: f64) -> Result<Self> {
        let node = open_node(run_id, "launcher-clock")?;
        let inbox = Inbox::<Telemetry>::open_polled(&node)?;
        Ok(SimClock {
            inbox,
            _node: node,
            clock,
            period_s: TELEMETRY_EVERY_TICKS as f64 * dt,
            last: None,
            samples: Vec::with_capacity(64),
        })
    }

    /// The simulation time now, s (`None` before physics's first telemetry).
    pub fn now_s(&mut self) -> Result<Option<f64>> {
        self.samples.clear();
        self.inbox.receive_all(&mut self.samples)?;
        let physics = Telemetry::service_name("physics");
        if let Some(t) = self.samples.iter().rev().find(|t| t.service == physics) {
            self.last = Some((t.header.sim_time, t.header.send_time_ns));
        }
        Ok(self.last.map(|(sim_time, sent_ns)| sim_time + self.carried_on_s(monotonic_ns().saturating_sub(sent_ns))))
    }

    /// How far the clock has moved since the latest sample, `since_ns` ago, s.
    fn carried_on_s(&self, since_ns: u64) -> f64 {
        match self.clock {
            Clock::Realtime => (since_ns as f64 * 1e-9).min(self.period_s),
            Clock::Lockstep => 0.0,
        }
    }
}
