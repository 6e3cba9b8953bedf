//! The scaffold a service's `main` is written in: [`run`] parses the launcher's command line,
//! starts logging, loads the config and the robot, opens the run's iceoryx2 node and hands all of
//! it to the service as a [`Service`]; an error ends the process with code 1 and one log line.
//!
//! Logging goes through `tracing` to stderr, which the launcher sends to `RUN_DIR/<role>.log`:
//! one line per event, `info` and above unless `RUST_LOG` says otherwise (e.g.
//! `RUST_LOG=debug`, or `RUST_LOG=warn` for a quiet log).

use crate::args::ServiceArgs;
use crate::faults::Faults;
use crate::serve::{serve, Ended, Handled, Waiting};
use crate::{open_node, peers, Ipc};
use anyhow::{anyhow, Result};
use clap::{Args, FromArgMatches};
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use quadvtc_shared::config::Config;
use quadvtc_shared::data::stats::{Memory, StatsFile};
use quadvtc_shared::robot::RobotModel;
use quadvtc_shared::run::options::Role;
use std::time::Duration;

/// How often a silent loop looks for a dead peer or a departed upstream.
pub const POLL: Duration = Duration::from_millis(100);

/// Everything a service has before its loop starts.
pub struct Service {
    pub role: Role,
    pub args: ServiceArgs,
    pub config: Config,
    pub robot: RobotModel,
    /// This process's node in the run.
    pub node: Node<Ipc>,
    /// The faults the launch file addresses to this process.
    pub faults: Faults,
    /// How long to wait for a missing peer.
    pub peer_timeout: Duration,
}

/// No arguments beyond the common ones.
#[derive(Debug, Clone, clap::Args)]
pub struct NoExtraArgs {}

/// Run the service `role` (its `--help` says `about`): `body` gets the started [`Service`].
pub fn run(role: Role, about: &'static str, body: impl FnOnce(Service) -> Result<()>) {
    run_with::<NoExtraArgs>(role, about, |service, _| body(service))
}

/// [`run`] for a service with arguments of its own (`E`, parsed beside the common ones).
pub fn run_with<E: Args + FromArgMatches>(
    role: Role,
    about: &'static str,
    body: impl FnOnce(Service, E) -> Result<()>,
) {
    run_with_layer(role, about, None, body)
}

/// A tracing layer beside the log lines, with its own filter (the bridge counts zenoh's
/// access-control decisions with one).
pub type ExtraLayer = Box<dyn tracing_subscriber::Layer<tracing_subscriber::Registry> + Send + Sync>;

/// [`run_with`], with `extra` added to the process's tracing subscriber.
pub fn run_with_layer<E: Args + FromArgMatches>(
    role: Role,
    about: &'static str,
    layer: Option<ExtraLayer>,
    body: impl FnOnce(Service, E) -> Result<()>,
) {
    run_with_setup(role, about, layer, |_, _| Ok(()), |service, extra, ()| body(service, extra))
}

/// [`run_with_layer`], with `setup` run on the arguments before the service's node opens: what
/// can fail there (a network port that is taken) fails before the launcher and the loop count
/// the process as up, so that it is named as a process that died before the stack was ready, and
/// nobody waits on it.
pub fn run_with_setup<E: Args + FromArgMatches, T>(
    role: Role,
    about: &'static str,
    layer: Option<ExtraLayer>,
    setup: impl FnOnce(&ServiceArgs, &E) -> Result<T>,
    body: impl FnOnce(Service, E, T) -> Result<()>,
) {
    let (args, extra) = parse_args::<E>(binary_name(role), about);
    init_logging(layer);
    let _entered = span_of(role, false).entered();
    let started = setup(&args, &extra).and_then(|ready| Ok((Service::start(role, args)?, ready)));
    if let Err(e) = started.and_then(|(service, ready)| body(service, extra, ready)) {
        tracing::error!("{e:#}");
        std::process::exit(1);
    }
}

/// Run a process of the loop that hosts one or more control nodes (`--nodes`, else
/// `default_nodes`): `body` gets the [`Service`] of the first and the list. Its log lines are
/// the first node's, or `control`'s when it hosts several.
pub fn run_nodes(
    binary: &'static str,
    default_nodes: &'static [Role],
    about: &'static str,
    body: impl FnOnce(Service, Vec<Role>) -> Result<()>,
) {
    let (args, _) = parse_args::<NoExtraArgs>(binary, about);
    init_logging(None);
    let nodes = match args.hosted_nodes(default_nodes) {
        Ok(nodes) => nodes,
        Err(e) => {
            tracing::error!("{e:#}");
            std::process::exit(2);
        }
    };
    let _entered = span_of(nodes[0], nodes.len() > 1).entered();
    if let Err(e) = Service::start(nodes[0], args).and_then(|service| body(service, nodes)) {
        tracing::error!("{e:#}");
        std::process::exit(1);
    }
}

fn parse_args<E: Args + FromArgMatches>(binary: &'static str, about: &'static str) -> (ServiceArgs, E) {
    let command = E::augment_args(ServiceArgs::augment_args(clap::Command::new(binary).about(about)));
    let matches = command.get_matches();
    let parsed = ServiceArgs::from_arg_matches(&matches).and_then(|a| Ok((a, E::from_arg_matches(&matches)?)));
    parsed.unwrap_or_else(|e| e.exit())
}

/// The span every log line of the process starts with (span names are static: one per role).
pub fn span_of(role: Role, grouped: bool) -> tracing::Span {
    if grouped {
        return tracing::info_span!("control");
    }
    match role {
        Role::Physics => tracing::info_span!("physics"),
        Role::Estimator => tracing::info_span!("estimator"),
        Role::Planner => tracing::info_span!("planner"),
        Role::Controller => tracing::info_span!("controller"),
        Role::Viewer => tracing::info_span!("viewer"),
        Role::Bridge => tracing::info_span!("bridge"),
    }
}

/// Plain lines on stderr: time, level, message; `RUST_LOG` filters (default `info`).
fn init_logging(extra: Option<ExtraLayer>) {
    use tracing_subscriber::layer::SubscriberExt;
    use tracing_subscriber::util::SubscriberInitExt;
    use tracing_subscriber::Layer;
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let Some(extra) = extra else {
        // A global filter: callsites it disables cost nothing (the control services).
        let _ = tracing_subscriber::fmt()
            .with_env_filter(filter)
            .with_writer(std::io::stderr)
            .with_ansi(false)
            .with_target(false)
            .try_init();
        return;
    };
    let lines = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_ansi(false)
        .with_target(false)
        .with_filter(filter);
    let _ = tracing_subscriber::registry().with(extra).with(lines).try_init();
}

impl Service {
    fn start(role: Role, args: ServiceArgs) -> Result<Service> {
        let config = Config::load(&args.config)?;
        let robot = config.load_robot()?;
        let faults = args.faults_for(role.name())?;
        let node = open_node(&args.run_id, role.name())?;
        let peer_timeout = Duration::from_secs_f64(args.peer_timeout);
        Ok(Service { role, args, config, robot, node, faults, peer_timeout })
    }

    /// Wait until `ready()` holds (a peer subscribed, say), at most the peer timeout; a dead
    /// peer or the timeout is an error naming `what`.
    pub fn wait_for(&self, what: &str, ready: impl FnMut() -> bool) -> Result<()> {
        peers::wait_until(&self.args.run_id, what, self.peer_timeout, ready)
    }

    /// The service's loop over `waitset` (see [`crate::serve::serve`]), polling every [`POLL`].
    pub fn serve<H: Into<Handled>>(
        &self,
        waitset: &WaitSet<Ipc>,
        upstream_connected: impl Fn() -> bool,
        on_wake: impl FnMut() -> Result<H>,
    ) -> Result<Ended> {
        self.serve_on(Waiting::WaitSet(waitset), upstream_connected, on_wake)
    }

    /// [`Service::serve`], waiting as `waiting` says.
    pub fn serve_on<H: Into<Handled>>(
        &self,
        waiting: Waiting,
        upstream_connected: impl Fn() -> bool,
        on_wake: impl FnMut() -> Result<H>,
    ) -> Result<Ended> {
        serve(&self.args.run_id, waiting, POLL, self.peer_timeout, upstream_connected, on_wake)
    }

    /// Write the service's stats file into the run directory.
    pub fn write_stats<T: StatsFile>(&self, stats: &T) -> Result<()> {
        Ok(quadvtc_shared::data::stats::write(&self.args.run_dir, stats)?)
    }
}

/// A WaitSet that wakes on each of `listeners`; the guards keep them attached.
pub fn waitset_on<'w, 'a>(
    waitset: &'w WaitSet<Ipc>,
    listeners: &[&'a Listener<Ipc>],
) -> Result<Vec<WaitSetGuard<'w, 'a, Ipc>>> {
    listeners.iter().map(|l| waitset.attach_notification(*l).map_err(|e| anyhow!("waitset: {e:?}"))).collect()
}

/// Log each of a node's events as one line.
pub fn log_events<E: std::fmt::Display>(events: impl IntoIterator<Item = E>) {
    for event in events {
        tracing::info!("{event}");
    }
}

/// This process's resident memory from /proc/self/status (peak VmHWM, current VmRSS), KiB.
pub fn memory() -> Memory {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let field = |name: &str| {
        status
            .lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|v| v.parse().ok())
            .unwrap_or(0)
    };
    Memory { rss_peak_kib: field("VmHWM:"), rss_final_kib: field("VmRSS:") }
}

/// `quadvtc-<role>`, as the binaries are named.
fn binary_name(role: Role) -> &'static str {
    match role {
        Role::Physics => "quadvtc-physics",
        Role::Estimator => "quadvtc-estimator",
        Role::Planner => "quadvtc-planner",
        Role::Controller => "quadvtc-controller",
        Role::Viewer => "quadvtc-viewer",
        Role::Bridge => "quadvtc-bridge",
    }
}
