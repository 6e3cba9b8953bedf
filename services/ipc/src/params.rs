//! Live parameters over iceoryx2: each tunable node serves `quadvtc/param/<node>`
//! (request-response) for `quadvtc param`, and reports each change it applied — a line of
//! `RUN_DIR/params.log` and a sample on `quadvtc/param_change` for the viewer.
//!
//! A server cannot be attached to a WaitSet, so the service looks for requests when it wakes
//! anyway (every [`POLL_EVERY`] wake-ups: a few ms in lockstep, 10 ms in real time); a client
//! waits for its answer ([`ask`]).

use crate::{Ipc, Outbox};
use anyhow::{anyhow, Context, Result};
use iceoryx2::port::client::Client;
use iceoryx2::port::server::Server;
use iceoryx2::prelude::*;
use quadvtc_shared::data::messages::{services, text_of, ParamChangeEvent, ParamOp, ParamRequest, ParamResponse};
use quadvtc_shared::run::params::{self, Owner, Tunable, LIVE_KEYS};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// The service looks for parameter requests on every this many wake-ups.
pub const POLL_EVERY: u64 = 10;

type ParamService =
    iceoryx2::service::port_factory::request_response::PortFactory<Ipc, ParamRequest, (), ParamResponse, ()>;

/// The request-response service of `owner`'s parameters (opened the same way by both ends).
fn param_service(node: &Node<Ipc>, owner: Owner, create: bool) -> Result<ParamService> {
    let name = format!("{}{}", services::PARAM_SERVICE_PREFIX, owner.name());
    let service_name = ServiceName::new(&name).map_err(|e| anyhow!("service name {name}: {e:?}"))?;
    let builder = node
        .service_builder(&service_name)
        .request_response::<ParamRequest, ParamResponse>()
        .max_servers(1)
        .max_clients(4)
        .max_nodes(services::MAX_NODES)
        .max_active_requests_per_client(2)
        .max_response_buffer_size(2);
    if create {
        builder.open_or_create().map_err(|e| anyhow!("cannot open the request-response service {name}: {e:?}"))
    } else {
        builder.open().map_err(|e| anyhow!("no parameter service {name} in this run ({e:?}): is its {owner} running?"))
    }
}

/// The request-response server of a node's live parameters.
type ParamServer = Server<Ipc, ParamRequest, (), ParamResponse, ()>;

/// A node's side: its server, the change topic and `params.log`.
pub struct ParamPort {
    owner: Owner,
    /// None when it could not be made (the node runs on without live parameters).
    server: Option<(ParamServer, ParamService)>,
    changes: Outbox<ParamChangeEvent>,
    log: PathBuf,
    wakes: u64,
}

impl ParamPort {
    /// A restarted node (`restarted`) first carries on with the changes in the run's
    /// `params.log`. Live parameters are not part of the control loop: a server that cannot be
    /// made (a dead predecessor's not yet cleaned up) is a warning, and the node runs without.
    pub fn open(
        node: &Node<Ipc>,
        tunable: &mut impl Tunable,
        run_dir: &std::path::Path,
        restarted: bool,
    ) -> Result<Self> {
        let owner = tunable.owner();
        let log = run_dir.join("params.log");
        if restarted {
            let changes = params::read_log(&log).map_err(|e| anyhow!(e))?;
            tunable.resume_params(&changes).map_err(|e| anyhow!("{}: {e}", log.display()))?;
        }
        let server = param_service(node, owner, true).and_then(|service| {
            let server =
                service.server_builder().create().map_err(|e| anyhow!("parameter server of the {owner}: {e:?}"))?;
            Ok((server, service))
        });
        let server = server.map_err(|e| tracing::warn!("no live parameters in this process: {e:#}")).ok();
        Ok(ParamPort { owner, server, changes: Outbox::open(node)?, log, wakes: 0 })
    }

    /// At a wake-up: answer the requests waiting (every [`POLL_EVERY`] wake-ups), then log and
    /// publish the changes `node` applied since the last call.
    pub fn tend(&mut self, node: &mut impl Tunable) -> Result<()> {
        self.wakes += 1;
        if self.wakes.is_multiple_of(POLL_EVERY) {
            self.answer(node)?;
        }
        self.report(node)
    }

    fn answer(&mut self, node: &mut impl Tunable) -> Result<()> {
        let Some((server, _)) = &self.server else { return Ok(()) };
        while let Some(request) =
            server.receive().map_err(|e| anyhow!("parameter requests of the {}: {e:?}", self.owner))?
        {
            let (key, value) = (text_of(&request.key), text_of(&request.value));
            let response = match request.op() {
                ParamOp::List => {
                    let lines: Vec<String> = LIVE_KEYS
                        .iter()
                        .filter(|(_, o)| *o == self.owner)
                        .map(|(k, _)| {
                            format!("{k} = {}", params::get(node.config(), k).unwrap_or_else(|e| e.to_string()))
                        })
                        .collect();
                    ParamResponse::new(true, &lines.join("\n"))
                }
                ParamOp::Get => match params::get(node.config(), &key) {
                    Ok(v) => ParamResponse::new(true, &v),
                    Err(e) => ParamResponse::new(false, &e.to_string()),
                },
                ParamOp::Set => match node.set_param(&key, &value) {
                    Ok((old, new)) => {
                        tracing::info!("parameter {key}: {old} → {new} (live; from the next tick)");
                        ParamResponse::new(true, &format!("{key}: {old} → {new} ({}, from its next tick)", self.owner))
                    }
                    Err(e) => ParamResponse::new(false, &e.to_string()),
                },
            };
            // A client that gave up has gone: nothing to answer.
            let _ = request.send_copy(response);
        }
        Ok(())
    }

    fn report(&mut self, node: &mut impl Tunable) -> Result<()> {
        let changes = node.take_param_changes();
        if changes.is_empty() {
            return Ok(());
        }
        params::append_log(&self.log, &changes).with_context(|| format!("cannot write {}", self.log.display()))?;
        for c in &changes {
            let source = if c.source == params::ChangeSource::Script { "scripted" } else { "live" };
            tracing::info!("tick {}: parameter {} = {} (was {}, {source})", c.tick, c.key, c.new, c.old);
            self.changes.send(ParamChangeEvent::from_change(c), c.tick, c.time_s)?;
        }
        Ok(())
    }
}

/// A tool's side: ask `owner` of run `run_id` through `node`, and wait up to `timeout` for the
/// answer.
pub fn ask(node: &Node<Ipc>, owner: Owner, request: ParamRequest, timeout: Duration) -> Result<ParamResponse> {
    let service = param_service(node, owner, false)?;
    let client: Client<Ipc, ParamRequest, (), ParamResponse, ()> =
        service.client_builder().create().map_err(|e| anyhow!("parameter client for the {owner}: {e:?}"))?;
    let start = Instant::now();
    // The server sees a client once it looks again: give it that long before asking.
    while service.dynamic_config().number_of_servers() == 0 {
        if start.elapsed() > timeout {
            anyhow::bail!("the {owner} serves no parameters (is the stack running?)");
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let pending = client.send_copy(request).map_err(|e| anyhow!("cannot ask the {owner}: {e:?}"))?;
    loop {
        if let Some(response) = pending.receive().map_err(|e| anyhow!("the {owner}'s answer: {e:?}"))? {
            return Ok(*response.payload());
        }
        if start.elapsed() > timeout {
            anyhow::bail!("no answer from the {owner} within {:.1} s (a lockstep run answers while it steps; a finished one not at all)", timeout.as_secs_f64());
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}
