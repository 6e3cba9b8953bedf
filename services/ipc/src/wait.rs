//! One wait on a WaitSet, and how it ended: a notification, the timeout, or a stop request. The
//! layer under the precise timer ([`crate::timer`]) and a service's loop ([`crate::serve`]).

use crate::stop_signals::stop_requested;
use crate::Ipc;
use anyhow::{anyhow, Result};
use iceoryx2::prelude::*;
use std::time::Duration;

/// How a wait ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// A notification arrived (inputs may be waiting).
    Notified,
    /// Nothing arrived within the timeout.
    Timeout,
    /// SIGINT or SIGTERM: finish up and exit.
    Terminate,
}

/// One wait on `waitset`, at most `timeout`.
pub fn wait_once(waitset: &WaitSet<Ipc>, timeout: Duration) -> Result<Wake> {
    if stop_requested() {
        return Ok(Wake::Terminate);
    }
    let mut notified = false;
    let result = waitset
        .wait_and_process_once_with_timeout(
            |_| {
                notified = true;
                CallbackProgression::Continue
            },
            timeout,
        )
        .map_err(|e| anyhow!("waitset: {e:?}"))?;
    if stop_requested() {
        return Ok(Wake::Terminate);
    }
    Ok(match result {
        iceoryx2::waitset::WaitSetRunResult::TerminationRequest => Wake::Terminate,
        // Another signal cut the wait short (SIGCONT after a pause, for one): wait again.
        iceoryx2::waitset::WaitSetRunResult::Interrupt if !notified => Wake::Timeout,
        _ if notified => Wake::Notified,
        _ => Wake::Timeout,
    })
}

/// A WaitSet for this process (termination requests end a wait).
pub fn new_waitset() -> Result<WaitSet<Ipc>> {
    WaitSetBuilder::new().create::<Ipc>().map_err(|e| anyhow!("cannot create a waitset: {e:?}"))
}
