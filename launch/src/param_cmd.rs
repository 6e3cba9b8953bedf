//! `quadvtc param list|get|set`: a running stack's live parameters, through each node's
//! request-response service (`quadvtc_ipc::params`). A key is checked here first (known, live,
//! whose), then by the node that owns it against the config file's rules.

use crate::steer::find_run;
use anyhow::{bail, Result};
use quadvtc_ipc::open_node;
use quadvtc_ipc::params::ask;
use quadvtc_shared::data::messages::{text_of, ParamOp, ParamRequest};
use quadvtc_shared::run::params::{owner_of, Owner};
use std::time::Duration;

/// How long a node has to answer.
const TIMEOUT: Duration = Duration::from_secs(3);

fn node(run: Option<&str>) -> Result<(String, iceoryx2::node::Node<quadvtc_ipc::Ipc>)> {
    let run_id = find_run(run)?;
    let node = open_node(&run_id, "param")?;
    Ok((run_id, node))
}

pub fn list(run: Option<&str>) -> Result<()> {
    let (run_id, node) = node(run)?;
    println!("# run {run_id}: live parameters (config-file keys and units)");
    for owner in Owner::ALL {
        let answer = ask(&node, owner, ParamRequest::new(ParamOp::List, "", ""), TIMEOUT)?;
        for line in text_of(&answer.text).lines() {
            println!("{line}    # {owner}");
        }
    }
    Ok(())
}

pub fn get(run: Option<&str>, key: &str) -> Result<()> {
    let owner = owner_of(key)?;
    let (_, node) = node(run)?;
    let answer = ask(&node, owner, ParamRequest::new(ParamOp::Get, key, ""), TIMEOUT)?;
    if answer.ok == 0 {
        bail!("{}", text_of(&answer.text));
    }
    println!("{}", text_of(&answer.text));
    Ok(())
}

pub fn set(run: Option<&str>, key: &str, value: &str) -> Result<()> {
    let owner = owner_of(key)?;
    if key.len() > 63 || value.len() > 127 {
        bail!("{key} = {value}: too long (a key of at most 63 bytes, a value of at most 127)");
    }
    let (run_id, node) = node(run)?;
    let answer = ask(&node, owner, ParamRequest::new(ParamOp::Set, key, value), TIMEOUT)?;
    if answer.ok == 0 {
        bail!("{}", text_of(&answer.text));
    }
    println!("run {run_id}: {}", text_of(&answer.text));
    Ok(())
}
