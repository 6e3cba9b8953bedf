//! quadvtc-bridge: the stack on the network, through zenoh. Estimate, Setpoint and Truth go out
//! decimated to `--rate-hz` (Telemetry as it comes, 10 Hz per service) under
//! `quadvtc/<run id>/<topic>`; velocity commands come in on
//! `quadvtc/<run id>/velocity_command/<peer>`, are checked at the edge, and go to the planner on
//! iceoryx2 like a local teleop's. Who may connect, read and steer: `--security FILE`
//! (docs/security.md).
//!
//! It is never on the control path: it reads its topics on a timer without being woken, and
//! hands the network side (another thread, zenoh's own threads behind it) a bounded queue that
//! drops, counted, rather than waits. Not critical: killed, the control loop runs on.

use anyhow::{bail, Result};
use quadvtc_bridge::denials::Denials;
use quadvtc_bridge::edge::CommandGate;
use quadvtc_bridge::security::{bridge_config, check_listen, BridgeSecurity, CommandLimits};
use quadvtc_bridge::{command_key, command_peer, key, open_session, TOPICS};
use quadvtc_ipc::service::{self, memory, Service};
use quadvtc_ipc::{new_waitset, physics_running, Handled, Inbox, Outbox};
use quadvtc_shared::data::messages::{Estimate, Setpoint, Telemetry, Truth, VelocityCommand};
use quadvtc_shared::data::stats::{AclDenied, BridgeStats};
use quadvtc_shared::paper::posture::NominalStance;
use quadvtc_shared::run::options::Role;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use zenoh::Wait;

/// How often the bridge reads its topics: twice per sample it puts out, from 0.5 to 10 ms (its
/// polled subscriptions hold 128 samples). Each wake-up on the other core shows in the control
/// chain's real-time p99 (docs/benchmarks.md).
fn poll_period(rate_hz: f64) -> std::time::Duration {
    std::time::Duration::from_secs_f64((0.5 / rate_hz).clamp(0.5e-3, 10e-3))
}
/// Samples waiting for the network side, at most (about 1 s at the default rate).
const QUEUE: usize = 256;

/// The bridge's own arguments.
#[derive(Debug, Clone, clap::Args)]
struct BridgeArgs {
    /// A zenoh endpoint to listen on, e.g. tcp/127.0.0.1:7447 (more than once for several)
    #[arg(long, value_name = "ENDPOINT")]
    listen: Vec<String>,
    /// A zenoh endpoint to connect to (a router, or another host's bridge)
    #[arg(long, value_name = "ENDPOINT")]
    connect: Vec<String>,
    /// Samples a second put on the network of each 1-kHz topic (Estimate, Setpoint, Truth)
    #[arg(long, default_value_t = 50.0)]
    rate_hz: f64,
    /// The bridge's security: TLS certificate, how peers authenticate, who may read and steer
    /// (made by `quadvtc bridge keys`)
    #[arg(long, value_name = "FILE")]
    security: Option<std::path::PathBuf>,
    /// Allow plain TCP beyond loopback (no encryption, no authentication): anyone who reaches the
    /// port may read and steer
    #[arg(long)]
    insecure: bool,
}

fn main() {
    let denials = Denials::default();
    let layer: service::ExtraLayer = Box::new(denials.layer());
    // The zenoh session opens before the service's node: a port that is taken fails the process
    // before the stack counts it as up.
    service::run_with_setup(
        Role::Bridge,
        "quadvtc's network bridge over zenoh (started by `quadvtc run --bridge ENDPOINT`)",
        Some(layer),
        |_, a| connect(a),
        |s, a, network| run(s, a, network, denials),
    );
}

/// The bridge's side of the network: its zenoh session and the security it was opened with.
struct Network {
    session: zenoh::Session,
    security: Option<BridgeSecurity>,
    /// How peers authenticate, for the log.
    described: String,
}

fn connect(a: &BridgeArgs) -> Result<Network> {
    if a.listen.is_empty() && a.connect.is_empty() {
        bail!("no endpoint: give --listen tcp/HOST:PORT (or --connect)");
    }
    let security = a.security.as_deref().map(BridgeSecurity::load).transpose()?;
    for endpoint in &a.listen {
        check_listen(endpoint, security.as_ref(), a.insecure)?;
    }
    let described = match (&security, a.insecure) {
        (Some(s), _) => s.describe(),
        (None, true) => "none (--insecure)".to_string(),
        (None, false) => "none (loopback)".to_string(),
    };
    if a.insecure {
        tracing::warn!(
            "--insecure: {}anyone who reaches {:?} may read every topic and steer the robot",
            if security.is_some() { "" } else { "no authentication and no encryption; " },
            a.listen
        );
    }
    let session = open_session(
        bridge_config(&a.listen, &a.connect, security.as_ref())?,
        &format!("listen {:?}, connect {:?}", a.listen, a.connect),
    )?;
    Ok(Network { session, security, described })
}

fn run(s: Service, a: BridgeArgs, network: Network, denials: Denials) -> Result<()> {
    let Network { session, security, described } = network;
    if !(a.rate_hz.is_finite() && a.rate_hz > 0.0 && a.rate_hz <= s.config.control_rate) {
        bail!("--rate-hz {}: outside the allowed range (0, {}] (the control rate)", a.rate_hz, s.config.control_rate);
    }
    let run_id = s.args.run_id.clone();
    let peers: Vec<String> = security
        .iter()
        .flat_map(|s| &s.peers)
        .map(|p| format!("{}: {}", p.name, p.rights.iter().map(|r| r.name()).collect::<Vec<_>>().join("+")))
        .collect();
    tracing::info!("zenoh session up: listening on {:?}, connecting to {:?}; peers authenticate by {described}{}; keys quadvtc/{run_id}/{{{}}}, commands on {}", a.listen, a.connect, if peers.is_empty() { String::new() } else { format!(" ({})", peers.join(", ")) }, TOPICS.join(","), command_key(&run_id, "<peer>"));
    let limits = security.as_ref().map_or(CommandLimits::default(), |s| s.commands);
    let reach = quadvtc_shared::nodes::planner::step_limits(
        &s.config,
        &s.robot,
        &NominalStance::below_hips(&s.robot, s.config.body_height),
    );
    let mut gate = CommandGate::new(limits, reach);
    let clock = std::time::Instant::now();

    // The network side: puts from a bounded queue, on a thread of its own.
    let (queue, from_queue) = std::sync::mpsc::sync_channel::<(usize, Vec<u8>)>(QUEUE);
    let put_errors = Arc::new(AtomicU64::new(0));
    let putter = {
        let (session, errors) = (session.clone(), put_errors.clone());
        let keys: Vec<String> = TOPICS.iter().map(|t| key(&run_id, t)).collect();
        std::thread::Builder::new().name("zenoh-put".into()).spawn(move || {
            for (topic, bytes) in from_queue {
                if session.put(&keys[topic], bytes).wait().is_err() {
                    errors.fetch_add(1, Ordering::Relaxed);
                }
            }
        })?
    };
    let commands_in = session
        .declare_subscriber(command_key(&run_id, "*"))
        .wait()
        .map_err(|e| anyhow::anyhow!("cannot subscribe to velocity commands: {e}"))?;
    let mut command_out = Outbox::<VelocityCommand>::open(&s.node)?;

    let estimate_in = Inbox::<Estimate>::open_polled(&s.node)?;
    let setpoint_in = Inbox::<Setpoint>::open_polled(&s.node)?;
    let telemetry_in = Inbox::<Telemetry>::open_polled(&s.node)?;
    let truth_in = Inbox::<Truth>::open_polled(&s.node)?;
    let waitset = new_waitset()?;
    let every = ((s.config.control_rate / a.rate_hz).round() as u64).max(1);
    let poll = poll_period(a.rate_hz);

    let (mut estimates, mut setpoints, mut telemetry, mut truths) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut published = [0u64; 4];
    let mut dropped = 0u64;
    let mut offer = |topic: usize, bytes: serde_json::Result<Vec<u8>>| {
        let Ok(bytes) = bytes else { return };
        match queue.try_send((topic, bytes)) {
            Ok(()) => published[topic] += 1,
            Err(_) => dropped += 1,
        }
    };
    let ended = s.serve(&waitset, || truth_in.publishers() > 0 || physics_running(&run_id), || {
        estimate_in.receive_all(&mut estimates)?;
        setpoint_in.receive_all(&mut setpoints)?;
        telemetry_in.receive_all(&mut telemetry)?;
        truth_in.receive_all(&mut truths)?;
        let got = !truths.is_empty();
        for e in estimates.drain(..).filter(|e| e.header.tick % every == 0) {
            offer(0, serde_json::to_vec(&e));
        }
        for p in setpoints.drain(..).filter(|p| p.header.tick % every == 0) {
            offer(1, serde_json::to_vec(&p));
        }
        for t in telemetry.drain(..) {
            offer(2, serde_json::to_vec(&t));
        }
        for t in truths.drain(..).filter(|t| t.header.tick % every == 0) {
            offer(3, serde_json::to_vec(&t));
        }
        while let Ok(Some(sample)) = commands_in.try_recv() {
            let peer = command_peer(sample.key_expr().as_str()).unwrap_or("?").to_string();
            match gate.check(&peer, &sample.payload().to_bytes(), clock.elapsed().as_secs_f64()) {
                Ok(c) => drop(command_out.send(c, 0, 0.0)?),
                Err((refusal, why)) => {
                    if gate.first_of_its_kind(&peer, refusal) {
                        tracing::warn!("a velocity command from peer '{peer}' refused ({}): {why}; the rest of its kind are counted in bridge.stats.json", refusal.name());
                    }
                }
            }
        }
        for zid in denials.newly_unlisted() {
            tracing::warn!("a session (zenoh id {zid}) authenticated but is no [[peer]] of the bridge config: zenoh denies it everything");
        }
        for (peer, d) in denials.newly_denied() {
            tracing::warn!("zenoh's access control dropped a put on {} from peer '{peer}' ({}): it may not steer there; the rest are counted in bridge.stats.json", d.first_key, d.who);
        }
        Ok(Handled { progressed: got, wake_by: Some(std::time::Instant::now() + poll) })
    })?;
    drop(queue);
    let _ = putter.join();
    let _ = session.close().wait();
    let acl: Vec<AclDenied> = denials
        .snapshot()
        .into_iter()
        .map(|(peer, d)| AclDenied { peer, who: d.who, first_key: d.first_key, puts: d.puts })
        .collect();
    s.write_stats(&BridgeStats {
        ended: format!("{ended:?}"),
        listen: a.listen,
        connect: a.connect,
        rate_hz: a.rate_hz,
        published: TOPICS.iter().zip(published).map(|(t, n)| (t.to_string(), n)).collect(),
        dropped_queue_full: dropped,
        put_errors: put_errors.load(Ordering::Relaxed),
        commands_relayed: gate.relayed_total(),
        commands_refused: gate.refused_total(),
        security: described,
        insecure: a.insecure,
        peers,
        commands_by_peer: gate
            .peers
            .iter()
            .map(|(name, c)| {
                (name.clone(), std::iter::once(("relayed".to_string(), c.relayed)).chain(c.refused.clone()).collect())
            })
            .collect(),
        acl_denied_puts: acl.iter().map(|d| d.puts).sum(),
        acl_unlisted_sessions: denials.unlisted() as u64,
        acl_denied: acl,
        memory: memory(),
    })
}
