//! `quadvtc remote --connect ENDPOINT [--identity DIR]`: a stack on another host (or this one),
//! reached only through its network bridge (`quadvtc run --bridge ENDPOINT`) over zenoh, as the
//! peer the identity names (docs/security.md). `echo TOPIC` prints its samples, one JSON object
//! a line; `send` steers it; `quadvtc teleop --connect` drives it.

use crate::steer::TeleopLink;
use anyhow::{anyhow, bail, Result};
use quadvtc_bridge::security::{peer_config, Identity};
use quadvtc_bridge::{command_key, decode, key, open_session, parse_key, TOPICS};
use quadvtc_shared::control::command::Request;
use quadvtc_shared::data::messages::{Estimate, Setpoint, VelocityCommand};
use std::io::Write;
use std::time::{Duration, Instant};
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Subscriber;
use zenoh::sample::Sample;
use zenoh::Wait;

/// How long to wait for a bridge's first sample.
const FIRST_SAMPLE_TIMEOUT: Duration = Duration::from_secs(10);

/// A session connected to a bridge, and the run it serves.
pub struct Remote {
    session: zenoh::Session,
    endpoint: String,
    run: String,
    /// The key this peer steers on.
    commands: String,
}

impl Remote {
    /// Connect to the bridge at `endpoint` as `identity` and find its run: `run` if given, else
    /// the first run it hears of (from its estimates, which every peer allowed to read gets).
    pub fn connect(endpoint: &str, run: Option<&str>, identity: &Identity) -> Result<Remote> {
        let session = open_session(peer_config(endpoint, identity)?, &format!("connect {endpoint}"))?;
        let probe = session
            .declare_subscriber(key(run.unwrap_or("*"), "estimate"))
            .wait()
            .map_err(|e| anyhow!("subscribe: {e}"))?;
        let sample = next_sample(&probe, FIRST_SAMPLE_TIMEOUT).ok_or_else(|| {
            anyhow!(
                "nothing from a quadvtc bridge at {endpoint} within {} s{}: is a stack running with `--bridge {endpoint}`, and may peer '{}' read it (its identity, the bridge's [[peer]] list; the bridge's log names refused peers)?",
                FIRST_SAMPLE_TIMEOUT.as_secs(),
                run.map(|r| format!(" for run {r}")).unwrap_or_default(),
                identity.name
            )
        })?;
        let run = parse_key(sample.key_expr().as_str())
            .map(|(r, _)| r.to_string())
            .ok_or_else(|| anyhow!("a sample under an unexpected key {}", sample.key_expr()))?;
        let commands = command_key(&run, &identity.name);
        Ok(Remote { session, endpoint: endpoint.to_string(), run, commands })
    }

    pub fn run(&self) -> &str {
        &self.run
    }

    pub fn subscribe(&self, topic: &str) -> Result<Subscriber<FifoChannelHandler<Sample>>> {
        self.session.declare_subscriber(key(&self.run, topic)).wait().map_err(|e| anyhow!("subscribe to {topic}: {e}"))
    }

    pub fn send(&self, request: Request) -> Result<()> {
        let command = VelocityCommand::from_request(request);
        let payload = serde_json::to_vec(&command)?;
        self.session.put(&self.commands, payload).wait().map_err(|e| anyhow!("send to {}: {e}", self.endpoint))
    }
}

fn next_sample(subscriber: &Subscriber<FifoChannelHandler<Sample>>, timeout: Duration) -> Option<Sample> {
    subscriber.recv_timeout(timeout).ok().flatten()
}

/// `quadvtc remote echo`: `count` samples of `topic` (or until the stack ends), one JSON line each.
pub fn echo(endpoint: &str, run: Option<&str>, identity: &Identity, topic: &str, count: Option<u64>) -> Result<()> {
    if !TOPICS.contains(&topic) {
        bail!("topic '{topic}' is not one of {}", TOPICS.join(", "));
    }
    let remote = Remote::connect(endpoint, run, identity)?;
    let subscriber = remote.subscribe(topic)?;
    let mut out = std::io::stdout().lock();
    let mut printed = 0u64;
    while count.is_none_or(|n| printed < n) {
        let Some(sample) = next_sample(&subscriber, Duration::from_secs(5)) else {
            if printed == 0 {
                bail!("no {topic} sample from run {} within 5 s", remote.run);
            }
            break; // the stack ended
        };
        out.write_all(&sample.payload().to_bytes())?;
        out.write_all(b"\n")?;
        printed += 1;
    }
    out.flush()?;
    eprintln!("quadvtc remote: {printed} {topic} sample(s) of run {} from {endpoint}", remote.run);
    Ok(())
}

/// `quadvtc remote send`: [`crate::steer::hold`] `request` on the stack through its bridge.
pub fn send(
    endpoint: &str,
    run: Option<&str>,
    identity: &Identity,
    request: Request,
    for_s: f64,
    rate_hz: f64,
) -> Result<()> {
    let remote = Remote::connect(endpoint, run, identity)?;
    let (sent, took) = crate::steer::hold(request, for_s, rate_hz, |r| remote.send(r))?;
    // Let zenoh's threads put the last one on the wire before the session closes.
    std::thread::sleep(Duration::from_millis(100));
    eprintln!(
        "quadvtc remote: {sent} command(s) to run {} through {endpoint} as peer '{}' over {took:.1} s",
        remote.run, identity.name
    );
    Ok(())
}

/// A teleop's link to a stack through its bridge.
pub struct RemoteLink {
    remote: Remote,
    estimates: Subscriber<FifoChannelHandler<Sample>>,
    setpoints: Subscriber<FifoChannelHandler<Sample>>,
    last_sample: Option<Instant>,
}

impl RemoteLink {
    pub fn connect(endpoint: &str, run: Option<&str>, identity: &Identity) -> Result<Self> {
        let remote = Remote::connect(endpoint, run, identity)?;
        let (estimates, setpoints) = (remote.subscribe("estimate")?, remote.subscribe("setpoint")?);
        Ok(RemoteLink { remote, estimates, setpoints, last_sample: None })
    }

    fn newest<T: serde::de::DeserializeOwned>(subscriber: &Subscriber<FifoChannelHandler<Sample>>) -> Option<T> {
        let mut newest = None;
        while let Ok(Some(sample)) = subscriber.try_recv() {
            newest = decode(&sample.payload().to_bytes()).ok().or(newest);
        }
        newest
    }
}

impl TeleopLink for RemoteLink {
    fn run_id(&self) -> &str {
        self.remote.run()
    }

    fn send(&mut self, request: Request) -> Result<()> {
        self.remote.send(request)
    }

    fn poll(&mut self) -> Result<(Option<Estimate>, Option<Setpoint>)> {
        let (e, p) = (Self::newest::<Estimate>(&self.estimates), Self::newest::<Setpoint>(&self.setpoints));
        if e.is_some() {
            self.last_sample = Some(Instant::now());
        }
        Ok((e, p))
    }

    fn stack_gone(&self) -> bool {
        self.last_sample.is_some_and(|t| t.elapsed() > Duration::from_secs(5))
    }
}

/// The identity `--identity PATH` names, or none (a loopback or `--insecure` bridge).
pub fn identity(path: Option<&std::path::Path>) -> Result<Identity> {
    path.map_or_else(|| Ok(Identity::anonymous()), Identity::load)
}
