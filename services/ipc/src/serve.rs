//! A downstream service's loop: wait on a WaitSet or a lockstep doorbell (never busy), handle what
//! arrived, end when the upstream has gone, on a stop request, or with an error when a peer died
//! or went silent.

use crate::timer::{wait_precisely, PreciseTimer};
use crate::wait::{wait_once, Wake};
use crate::{peers::dead_peers, Ipc};
use anyhow::{anyhow, Result};
use iceoryx2::prelude::*;
use std::time::Duration;

/// Why a service's loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ended {
    /// Its upstream publisher left after sending: the run is over.
    UpstreamDone,
    /// SIGINT or SIGTERM.
    Terminated,
}

/// What one wake-up of a service's loop did: whether it got anything, and when it wants to be
/// woken next at the latest (an input it waits for has a deadline), if sooner than the poll.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Handled {
    pub progressed: bool,
    pub wake_by: Option<std::time::Instant>,
}

impl From<bool> for Handled {
    fn from(progressed: bool) -> Self {
        Handled { progressed, wake_by: None }
    }
}

/// What a service's loop waits on.
#[derive(Clone, Copy)]
pub enum Waiting<'a> {
    /// A WaitSet with its inputs' listeners (a timer is attached for the instants asked for).
    WaitSet(&'a WaitSet<Ipc>),
    /// One input's doorbell ([`crate::doorbell`]): the lockstep chain's next input, waited for
    /// at most the given time.
    Doorbell(&'a dyn Fn(Duration) -> Result<Wake>),
}

/// The loop of a downstream service: wait (never busy), call `on_wake` after each wake-up (it
/// takes what arrived and says whether it got anything, and by when it must be woken again: to
/// the µs, see [`timer`]), and end when the upstream publisher has gone after sending
/// (`upstream_connected` false), on a termination request, or with an error when a peer died or
/// nothing came for `peer_timeout`.
pub fn serve<H: Into<Handled>>(
    run_id: &str,
    waiting: Waiting,
    poll: Duration,
    peer_timeout: Duration,
    upstream_connected: impl Fn() -> bool,
    mut on_wake: impl FnMut() -> Result<H>,
) -> Result<Ended> {
    let timer = PreciseTimer::new()?;
    let _timer_guard = match waiting {
        Waiting::WaitSet(waitset) => Some(waitset.attach_notification(&timer).map_err(|e| anyhow!("waitset: {e:?}"))?),
        Waiting::Doorbell(_) => None,
    };
    let mut seen_input = false;
    let mut last_input = std::time::Instant::now();
    let mut wake_by: Option<std::time::Instant> = None;
    loop {
        let now = std::time::Instant::now();
        let poll_until = now + poll;
        let wake = match (wake_by, waiting) {
            (Some(at), Waiting::WaitSet(waitset)) if at < poll_until => match wait_precisely(waitset, &timer, at)? {
                // The instant asked for, not the poll: no sign of a silent peer.
                Wake::Timeout => Wake::Notified,
                wake => wake,
            },
            (Some(at), Waiting::Doorbell(wait)) if at < poll_until => match wait(at.saturating_duration_since(now))? {
                Wake::Timeout => Wake::Notified,
                wake => wake,
            },
            (_, Waiting::WaitSet(waitset)) => wait_once(waitset, poll)?,
            (_, Waiting::Doorbell(wait)) => wait(poll)?,
        };
        if wake == Wake::Terminate {
            return Ok(Ended::Terminated);
        }
        let handled: Handled = on_wake()?.into();
        wake_by = handled.wake_by;
        if handled.progressed {
            seen_input = true;
            last_input = std::time::Instant::now();
            continue;
        }
        // Nothing came: on a poll's timeout, or at an instant the loop asked for (a service that
        // reads on a timer never sees the poll's timeout).
        if seen_input && !upstream_connected() {
            return Ok(Ended::UpstreamDone);
        }
        if last_input.elapsed() > peer_timeout {
            let dead = dead_peers(run_id)?;
            if !dead.is_empty() {
                return Err(anyhow!(
                    "no input for {:.1} s; peer(s) died: {}",
                    peer_timeout.as_secs_f64(),
                    dead.join(", ")
                ));
            }
            return Err(anyhow!("no input for {:.1} s from a live upstream", peer_timeout.as_secs_f64()));
        }
    }
}
