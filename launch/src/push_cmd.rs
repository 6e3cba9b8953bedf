//! `quadvtc push`: join a running stack's iceoryx2 as one more node and publish one
//! [`PushRequest`] on `quadvtc/push`; physics applies it at the next tick it steps and writes it
//! to the run's `pushes.csv`. The scheduled pushes of a run are its config's (`[[push]]`,
//! `[pushes]`), applied in lockstep; a live push, like a live command, lands when it lands.

use crate::steer::find_run;
use anyhow::{bail, Result};
use quadvtc_ipc::{open_node, Outbox};
use quadvtc_shared::data::messages::PushRequest;
use std::time::{Duration, Instant};

/// How long to wait for physics to subscribe to the push topic.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(5);

#[derive(clap::Args, Debug)]
pub struct PushArgs {
    /// The run to push [default: the newest running one]
    #[arg(long, value_name = "ID")]
    pub run: Option<String>,
    /// Velocity change along x (forward in the heading frame), m/s
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub vx_mps: f64,
    /// Velocity change along y (to the left in the heading frame), m/s
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub vy_mps: f64,
    /// Velocity change along z (up), m/s
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub vz_mps: f64,
    /// The frame of the velocity change: heading (x along the body's yaw) or world
    #[arg(long, default_value = "heading", value_parser = ["heading", "world"])]
    pub frame: String,
}

pub fn push(args: &PushArgs) -> Result<()> {
    let dv = [args.vx_mps, args.vy_mps, args.vz_mps];
    if let Some((axis, v)) = ["x", "y", "z"].iter().zip(dv).find(|(_, v)| !(v.is_finite() && v.abs() <= 100.0)) {
        bail!("--v{axis}-mps {v}: outside the allowed range [-100, 100] m/s");
    }
    let run = find_run(args.run.as_deref())?;
    let node = open_node(&run, "push")?;
    let mut outbox = Outbox::<PushRequest>::open(&node)?;
    let start = Instant::now();
    while outbox.subscribers() == 0 {
        if start.elapsed() > CONNECT_TIMEOUT {
            bail!("run {run}: physics did not subscribe to pushes within {CONNECT_TIMEOUT:?} (is it running?)");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let frame = if args.frame == "world" { 1 } else { 0 };
    outbox.send(PushRequest { dv, frame, ..Default::default() }, 0, 0.0)?;
    println!("pushed run {run}: Δv ({}, {}, {}) m/s in the {} frame", dv[0], dv[1], dv[2], args.frame);
    Ok(())
}
