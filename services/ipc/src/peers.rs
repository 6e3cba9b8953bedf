//! Watching the run's other processes: which nodes are alive or dead, and waiting for a peer.

use crate::{run_space::iceoryx_config, stop_signals::stop_requested, Ipc};
use anyhow::{anyhow, Result};
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use std::time::Duration;

/// Visit every node of the run (alive, dead, or not yet readable).
fn for_each_node(run_id: &str, mut visit: impl FnMut(NodeState<Ipc>)) -> Result<()> {
    let config = iceoryx_config(run_id)?;
    Node::<Ipc>::list(&config, |state| {
        visit(state);
        CallbackProgression::Continue
    })
    .map_err(|e| anyhow!("cannot list the run's iceoryx2 nodes: {e:?}"))
}

fn node_name(details: &Option<iceoryx2::node::NodeDetails>) -> String {
    details.as_ref().map(|d| d.name().as_str().to_string()).unwrap_or_else(|| "unnamed".into())
}

/// Names of the run's nodes that have died (their process is gone without cleaning up).
pub fn dead_peers(run_id: &str) -> Result<Vec<String>> {
    let mut dead = Vec::new();
    for_each_node(run_id, |state| {
        if let NodeState::Dead(view) = state {
            dead.push(node_name(view.details()));
        }
    })?;
    Ok(dead)
}

/// Let iceoryx2 remove the stale resources of the run's dead nodes; returns their names.
pub fn remove_dead_nodes(run_id: &str) -> Result<Vec<String>> {
    let mut removed = Vec::new();
    for_each_node(run_id, |state| {
        if let NodeState::Dead(view) = state {
            let name = node_name(view.details());
            if view.try_remove_stale_resources().is_ok() {
                removed.push(name);
            }
        }
    })?;
    Ok(removed)
}

/// Names of the run's nodes that are alive.
pub fn alive_node_names(run_id: &str) -> Result<Vec<String>> {
    let mut names = Vec::new();
    for_each_node(run_id, |state| {
        if let NodeState::Alive(view) = state {
            if let Some(d) = view.details() {
                names.push(d.name().as_str().to_string());
            }
        }
    })?;
    Ok(names)
}

/// The ids of the run's live nodes named `name`.
pub fn node_ids_named(run_id: &str, name: &str) -> Result<Vec<iceoryx2::identifiers::UniqueNodeId>> {
    let mut ids = Vec::new();
    for_each_node(run_id, |state| {
        if let NodeState::Alive(view) = state {
            if view.details().as_ref().is_some_and(|d| d.name().as_str() == name) {
                ids.push(*view.id());
            }
        }
    })?;
    Ok(ids)
}

/// Whether physics — the clock of the run — is still running: the run is over when it is not.
/// (A service whose direct upstream vanished may only be seeing that peer being restarted.)
pub fn physics_running(run_id: &str) -> bool {
    alive_node_names(run_id).map(|names| names.iter().any(|n| n == "physics")).unwrap_or(false)
}

/// Wait (in steps of `poll`) until `ready()` holds, at most `timeout`; a dead peer or the
/// timeout is an error naming what was awaited.
pub fn wait_until(run_id: &str, what: &str, timeout: Duration, ready: impl FnMut() -> bool) -> Result<()> {
    match wait_for(run_id, what, timeout, &[], ready)? {
        true => Ok(()),
        false => Err(anyhow!("gave up after {:.1} s waiting for {what}", timeout.as_secs_f64())),
    }
}

/// Like [`wait_until`], for a peer the run can do without (the viewer): if that peer dies or the
/// wait times out, the wait ends with `Ok(false)` instead of an error, and the caller goes on
/// without it. The death of any other peer is still an error.
pub fn wait_for_optional_peers(
    run_id: &str,
    peers: &[&str],
    what: &str,
    timeout: Duration,
    ready: impl FnMut() -> bool,
) -> Result<bool> {
    wait_for(run_id, what, timeout, peers, ready)
}

/// Poll `ready` until it holds (`true`), the timeout passes or one of `optional_peers` dies
/// (`false`); the death of any other peer is an error.
fn wait_for(
    run_id: &str,
    what: &str,
    timeout: Duration,
    optional_peers: &[&str],
    mut ready: impl FnMut() -> bool,
) -> Result<bool> {
    let start = std::time::Instant::now();
    while !ready() {
        if stop_requested() {
            return Err(anyhow!("stopped by a signal while waiting for {what}"));
        }
        if start.elapsed() > timeout {
            return Ok(false);
        }
        let dead = dead_peers(run_id)?;
        if dead.iter().any(|name| optional_peers.contains(&name.as_str())) {
            return Ok(false);
        }
        if !dead.is_empty() {
            return Err(anyhow!("while waiting for {what}: peer(s) died: {}", dead.join(", ")));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    Ok(true)
}
