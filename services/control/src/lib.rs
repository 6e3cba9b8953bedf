//! quadvtc-control: the loop's control nodes (estimator, planner, controller) run in one
//! process, alone or together, as the run's [`Grouping`](quadvtc_shared::run::graph::Grouping) says.
//!
//! Each node has a port ([`estimator`], [`planner`], [`controller`]): its iceoryx2 node, its
//! outputs, telemetry, live parameters, faults and stats file. The [`host`] steps the ports of
//! one process in the loop's order on each wake-up: a hand-off between two of its nodes is a
//! call, one from another process arrives on the topic's inbox. `quadvtc-estimator`,
//! `quadvtc-planner` and `quadvtc-controller` are the host with one node each (the four-process
//! stack), `quadvtc-control --nodes …` the host with several.

pub mod controller;
pub mod estimator;
pub mod host;
pub mod planner;

pub use host::{host, Chain, Inboxes};

/// A node's events, each a log line in the node's span (entered only when there is one).
fn log_in<E: std::fmt::Display>(span: &tracing::Span, events: impl ExactSizeIterator<Item = E>) {
    if events.len() > 0 {
        span.in_scope(|| quadvtc_ipc::service::log_events(events));
    }
}
