//! A service's running counters, published on the Telemetry topic for the viewer.

use crate::{topics::Outbox, Ipc};
use anyhow::Result;
use iceoryx2::prelude::*;

/// A service's running counters, published as Telemetry every `every` ticks.
/// Every service publishes its counters once per this many handled ticks.
pub const TELEMETRY_EVERY_TICKS: u64 = 100;

pub struct TelemetryReporter {
    outbox: Outbox<quadvtc_shared::data::messages::Telemetry>,
    service: [u8; 16],
    every: u64,
    ticks: u64,
    compute_ns_total: u64,
}

impl TelemetryReporter {
    pub fn open(node: &Node<Ipc>, service: &str, every: u64) -> Result<Self> {
        Ok(TelemetryReporter {
            outbox: Outbox::open(node)?,
            service: quadvtc_shared::data::messages::Telemetry::service_name(service),
            every: every.max(1),
            ticks: 0,
            compute_ns_total: 0,
        })
    }

    /// Count one handled tick that took `compute_ns`; every `every` ticks, publish the counters.
    pub fn tick(&mut self, tick: u64, sim_time: f64, compute_ns: u64, counters: TelemetryCounters) -> Result<()> {
        self.ticks += 1;
        self.compute_ns_total += compute_ns;
        if self.ticks.is_multiple_of(self.every) {
            let t = quadvtc_shared::data::messages::Telemetry {
                service: self.service,
                compute_ns: self.compute_ns_total / self.ticks,
                samples_received: counters.received,
                late_ticks: counters.late,
                missed_ticks: counters.missed,
                seq_gaps: counters.seq_gaps,
                safe_ticks: counters.safe,
                ..Default::default()
            };
            self.outbox.send(t, tick, sim_time)?;
        }
        Ok(())
    }

    /// Mean compute time per handled tick so far, µs.
    pub fn mean_compute_us(&self) -> f64 {
        self.compute_ns_total as f64 / 1e3 / self.ticks.max(1) as f64
    }
}

/// The counters a Telemetry sample carries.
#[derive(Debug, Clone, Copy, Default)]
pub struct TelemetryCounters {
    pub received: u64,
    pub late: u64,
    pub missed: u64,
    pub seq_gaps: u64,
    pub safe: u64,
}
