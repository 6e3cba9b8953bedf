//! What every quadvtc service shares, once: the command line the launcher passes, the run's
//! isolated iceoryx2 configuration, topics (a publish-subscribe service plus an event service of
//! the same name that wakes the subscribers), and watching peers.
//!
//! A service's `main` reads: parse [`ServiceArgs`], [`open_node`], open its [`Outbox`]es and
//! [`Inbox`]es, then loop: wait on a WaitSet over its inboxes' listeners, take the inputs of the
//! tick, step the library code, send.

pub mod faults;
pub mod timer;

use anyhow::{anyhow, Context, Result};
use iceoryx2::node::NodeView;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use quadvtc_shared::messages::{services, Stamped};
use std::cell::Cell;
use std::path::PathBuf;
use std::time::Duration;

pub use timer::{wait_precisely, PreciseTimer};

/// The iceoryx2 service kind: inter-process, shared memory.
pub type Ipc = ipc::Service;

pub use quadvtc_shared::nodes::{Clock, LastAnswer, Seen};

/// Which controller a run uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ControllerKind {
    Vtc,
    Olc,
}

impl ControllerKind {
    pub fn mode(self) -> quadvtc_shared::planner::ControlMode {
        match self {
            ControllerKind::Vtc => quadvtc_shared::planner::ControlMode::Vtc,
            ControllerKind::Olc => quadvtc_shared::planner::ControlMode::Olc,
        }
    }
}

/// The command line every service takes from the launcher.
#[derive(Debug, Clone, clap::Args)]
pub struct ServiceArgs {
    /// Run configuration (assets/quadvtc.toml)
    #[arg(long)]
    pub config: PathBuf,
    /// Run identifier: isolates this run's iceoryx2 resources from every other run
    #[arg(long)]
    pub run_id: String,
    /// Directory for this service's outputs (CSV, stats)
    #[arg(long)]
    pub run_dir: PathBuf,
    /// lockstep or realtime
    #[arg(long, default_value_t = Clock::Lockstep)]
    pub clock: Clock,
    #[arg(long, value_enum, default_value_t = ControllerKind::Vtc)]
    pub controller: ControllerKind,
    /// Run length, s [default: the config's gait.duration_s]
    #[arg(long)]
    pub duration: Option<f64>,
    /// How long a service waits for a missing peer before giving up, s
    #[arg(long, default_value_t = 10.0)]
    pub peer_timeout: f64,
    /// Viewer processes in the run: physics waits for them to subscribe to Truth before tick 0
    #[arg(long, default_value_t = 0)]
    pub expect_viewers: usize,
    /// Faults to inject (JSON written by the launcher from the launch file's [[fault]] tables)
    #[arg(long)]
    pub faults: Option<PathBuf>,
    /// This process replaces one that died (`restart = "on-failure"`): append to the run's
    /// files rather than start them afresh
    #[arg(long)]
    pub restarted: bool,
}

impl ServiceArgs {
    /// The faults addressed to `process`.
    pub fn faults_for(&self, process: &str) -> Result<faults::Faults> {
        faults::Faults::load(self.faults.as_deref(), process)
    }
}

/// Where a run's iceoryx2 files live: short, as iceoryx2 wants (< ~64 characters).
pub fn run_root(run_id: &str) -> PathBuf {
    PathBuf::from(format!("/tmp/quadvtc-iox2/{run_id}"))
}

/// The prefix of a run's shared-memory files in /dev/shm.
pub fn run_prefix(run_id: &str) -> String {
    format!("qv{run_id}_")
}

/// Remove every iceoryx2 file of the run (its root directory and its /dev/shm segments);
/// returns how many remained to be removed.
pub fn remove_run_resources(run_id: &str) -> usize {
    let mut removed = 0;
    let root = run_root(run_id);
    if root.exists() {
        removed += count_files(&root);
        let _ = std::fs::remove_dir_all(&root);
    }
    let prefix = run_prefix(run_id);
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for entry in entries.flatten() {
            if entry.file_name().to_string_lossy().starts_with(&prefix) {
                removed += 1;
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
    // The launcher's claim on the run goes with it (not counted: it is not iceoryx2's).
    let _ = std::fs::remove_file(run_owner_file(run_id));
    removed
}

fn count_files(dir: &std::path::Path) -> usize {
    std::fs::read_dir(dir)
        .map(|entries| entries.flatten().map(|e| if e.path().is_dir() { count_files(&e.path()) } else { 1 }).sum())
        .unwrap_or(0)
}

fn list_files(dir: &std::path::Path, out: &mut Vec<String>) {
    for entry in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        if entry.path().is_dir() {
            list_files(&entry.path(), out);
        } else {
            out.push(entry.path().display().to_string());
        }
    }
}

/// Every iceoryx2 file of the run still present (for tests and the summary).
pub fn run_resources_left(run_id: &str) -> Vec<String> {
    let mut left = Vec::new();
    let root = run_root(run_id);
    list_files(&root, &mut left);
    if root.exists() && left.is_empty() {
        left.push(root.display().to_string());
    }
    let prefix = run_prefix(run_id);
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            if name.starts_with(&prefix) {
                left.push(format!("/dev/shm/{name}"));
            }
        }
    }
    left
}

/// The iceoryx2 configuration of one run: its own root directory and file prefix, so that two
/// stacks on one machine never see each other's samples.
pub fn iceoryx_config(run_id: &str) -> Result<Config> {
    if run_id.is_empty() || run_id.len() > 24 || !run_id.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-') {
        return Err(anyhow!("run id '{run_id}' must be 1 to 24 characters of [A-Za-z0-9-]"));
    }
    let mut config = Config::default();
    let root = run_root(run_id);
    let root_text = format!("{}/", root.display());
    config
        .global
        .set_root_path(&Path::new(root_text.as_bytes()).map_err(|e| anyhow!("iceoryx2 root path {root_text}: {e:?}"))?);
    let prefix = run_prefix(run_id);
    config.global.prefix = FileName::new(prefix.as_bytes()).map_err(|e| anyhow!("iceoryx2 prefix {prefix}: {e:?}"))?;
    Ok(config)
}

/// This process's node in the run.
pub fn open_node(run_id: &str, name: &str) -> Result<Node<Ipc>> {
    watch_stop_signals();
    let config = iceoryx_config(run_id)?;
    let node_name = NodeName::new(name).map_err(|e| anyhow!("node name {name}: {e:?}"))?;
    NodeBuilder::new()
        .name(&node_name)
        .config(&config)
        .create::<Ipc>()
        .map_err(|e| anyhow!("cannot create the iceoryx2 node '{name}' of run {run_id}: {e:?}"))
}

fn service_name(topic: &str) -> Result<ServiceName> {
    ServiceName::new(topic).map_err(|e| anyhow!("service name {topic}: {e:?}"))
}

fn event_service(node: &Node<Ipc>, topic: &str) -> Result<iceoryx2::service::port_factory::event::PortFactory<Ipc>> {
    node.service_builder(&service_name(topic)?)
        .event()
        .max_notifiers(services::MAX_TELEMETRY_PUBLISHERS)
        .max_listeners(services::MAX_SUBSCRIBERS)
        .max_nodes(services::MAX_NODES)
        .open_or_create()
        .map_err(|e| anyhow!("cannot open the event service {topic}: {e:?}"))
}

fn pubsub_service<T: Stamped>(node: &Node<Ipc>) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, ()>> {
    let max_publishers = if T::TOPIC == services::TELEMETRY { services::MAX_TELEMETRY_PUBLISHERS } else { services::MAX_PUBLISHERS };
    node.service_builder(&service_name(T::TOPIC)?)
        .publish_subscribe::<T>()
        .history_size(services::HISTORY_SIZE)
        .subscriber_max_buffer_size(services::SUBSCRIBER_MAX_BUFFER_SIZE)
        .enable_safe_overflow(true)
        .max_publishers(max_publishers)
        .max_subscribers(services::MAX_SUBSCRIBERS)
        .max_nodes(services::MAX_NODES)
        .open_or_create()
        .map_err(|e| anyhow!("cannot open the publish-subscribe service {}: {e:?}", T::TOPIC))
}

/// Monotonic clock (CLOCK_MONOTONIC), ns: comparable across processes on one machine.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes into the timespec we own; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// The sending end of a topic: publisher plus the notifier that wakes its subscribers.
pub struct Outbox<T: Stamped> {
    publisher: Publisher<Ipc, T, ()>,
    notifier: Notifier<Ipc>,
    pubsub: iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, ()>,
    next_seq: u64,
}

impl<T: Stamped> Outbox<T> {
    pub fn open(node: &Node<Ipc>) -> Result<Self> {
        let pubsub = pubsub_service::<T>(node)?;
        let publisher = pubsub.publisher_builder().create().map_err(|e| anyhow!("publisher on {}: {e:?}", T::TOPIC))?;
        let notifier = event_service(node, T::TOPIC)?.notifier_builder().create().map_err(|e| anyhow!("notifier on {}: {e:?}", T::TOPIC))?;
        Ok(Outbox { publisher, notifier, pubsub, next_seq: 0 })
    }

    /// Stamp `value` (sequence number, tick, sim time, send time), publish it and wake the subscribers.
    pub fn send(&mut self, mut value: T, tick: u64, sim_time: f64) -> Result<()> {
        let header = value.header_mut();
        header.seq = self.next_seq;
        header.tick = tick;
        header.sim_time = sim_time;
        header.send_time_ns = monotonic_ns();
        self.next_seq += 1;
        let sample = self.publisher.loan_uninit().map_err(|e| anyhow!("loan on {}: {e:?}", T::TOPIC))?;
        sample.write_payload(value).send().map_err(|e| anyhow!("send on {}: {e:?}", T::TOPIC))?;
        self.notifier.notify().map_err(|e| anyhow!("notify on {}: {e:?}", T::TOPIC))?;
        Ok(())
    }

    /// [`Outbox::send`], unless a drop fault takes this sample: then it is lost — its sequence
    /// number is used and nothing is sent, so the receivers see a gap as after a real loss.
    /// Returns whether it was sent.
    pub fn send_unless_dropped(&mut self, value: T, tick: u64, sim_time: f64, faults: &mut faults::Faults) -> Result<bool> {
        if faults.drop_now(sim_time) {
            self.next_seq += 1;
            return Ok(false);
        }
        self.send(value, tick, sim_time)?;
        Ok(true)
    }

    /// Subscribers currently connected to this topic.
    pub fn subscribers(&self) -> usize {
        self.pubsub.dynamic_config().number_of_subscribers()
    }
}

/// The receiving end of a topic: subscriber plus the listener a WaitSet waits on; counts what
/// arrives and the gaps in the sequence numbers.
pub struct Inbox<T: Stamped> {
    // The listener is created before the subscriber: once a publisher sees the subscriber,
    // its notifications reach the listener too.
    listener: Listener<Ipc>,
    subscriber: Subscriber<Ipc, T, ()>,
    pubsub: iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, ()>,
    // Cells: a WaitSet guard holds `&self.listener` for the whole loop, so receiving works on `&self`.
    last_seq: Cell<Option<u64>>,
    first_seq: Cell<Option<u64>>,
    received: Cell<u64>,
    seq_gaps: Cell<u64>,
}

impl<T: Stamped> Inbox<T> {
    pub fn open(node: &Node<Ipc>) -> Result<Self> {
        let listener = event_service(node, T::TOPIC)?.listener_builder().create().map_err(|e| anyhow!("listener on {}: {e:?}", T::TOPIC))?;
        let pubsub = pubsub_service::<T>(node)?;
        let subscriber = pubsub.subscriber_builder().create().map_err(|e| anyhow!("subscriber on {}: {e:?}", T::TOPIC))?;
        Ok(Inbox { listener, subscriber, pubsub, last_seq: Cell::new(None), first_seq: Cell::new(None), received: Cell::new(0), seq_gaps: Cell::new(0) })
    }

    pub fn listener(&self) -> &Listener<Ipc> {
        &self.listener
    }

    /// Consume the wake-ups and every waiting sample; return them in order.
    pub fn receive_all(&self, out: &mut Vec<T>) -> Result<()> {
        self.listener.try_wait(|_| {}).map_err(|e| anyhow!("listener on {}: {e:?}", T::TOPIC))?;
        while let Some(sample) = self.subscriber.receive().map_err(|e| anyhow!("receive on {}: {e:?}", T::TOPIC))? {
            let value = *sample;
            let seq = value.header().seq;
            if let Some(last) = self.last_seq.get() {
                if seq > last + 1 {
                    self.seq_gaps.set(self.seq_gaps.get() + seq - last - 1);
                }
            }
            if self.first_seq.get().is_none() {
                self.first_seq.set(Some(seq));
            }
            self.last_seq.set(Some(seq));
            self.received.set(self.received.get() + 1);
            out.push(value);
        }
        Ok(())
    }

    /// Samples received so far.
    pub fn received(&self) -> u64 {
        self.received.get()
    }

    /// Samples missing from the sequence so far (between the first received and the last).
    pub fn seq_gaps(&self) -> u64 {
        self.seq_gaps.get()
    }

    /// Samples published before the first one this inbox received (sequence numbers start at 0):
    /// lost to a subscriber that was slow to start reading, or skipped by one that joined late.
    pub fn missed_before_first(&self) -> u64 {
        self.first_seq.get().unwrap_or(0)
    }

    /// Publishers currently connected to this topic.
    pub fn publishers(&self) -> usize {
        self.pubsub.dynamic_config().number_of_publishers()
    }
}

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

/// The file in which a launcher claims its run: its pid, so that a later launcher can tell a
/// run whose launcher died from one still going.
pub fn run_owner_file(run_id: &str) -> PathBuf {
    PathBuf::from(format!("/tmp/quadvtc-iox2/{run_id}.owner"))
}

/// Claim a run for this process (see [`run_owner_file`]).
///
/// The run's iceoryx2 root is created here, owner-only (0700), before any node: nothing of the
/// run is reachable by another user. The shared parent is world-writable with the sticky bit,
/// like /tmp, so that every user's runs can live in it.
pub fn claim_run(run_id: &str) -> Result<()> {
    use std::os::unix::fs::{DirBuilderExt, PermissionsExt};
    let parent = std::path::Path::new("/tmp/quadvtc-iox2");
    if !parent.exists() {
        std::fs::DirBuilder::new().recursive(true).create(parent).context("cannot create /tmp/quadvtc-iox2")?;
        let _ = std::fs::set_permissions(parent, std::fs::Permissions::from_mode(0o1777));
    }
    let root = run_root(run_id);
    std::fs::DirBuilder::new().mode(0o700).create(&root).with_context(|| format!("cannot create the run's iceoryx2 root {}", root.display()))?;
    std::fs::set_permissions(&root, std::fs::Permissions::from_mode(0o700)).with_context(|| format!("cannot make {} owner-only", root.display()))?;
    let path = run_owner_file(run_id);
    std::fs::write(&path, std::process::id().to_string()).with_context(|| format!("cannot write {}", path.display()))?;
    // iceoryx2 makes its global management segment world-writable (for nodes of other users);
    // a run of ours has one user. A node created and dropped here brings the segment into being
    // before any service, and it is narrowed to 0600 (it outlives the node).
    drop(open_node(run_id, "launcher")?);
    let prefix = run_prefix(run_id);
    for entry in std::fs::read_dir("/dev/shm").into_iter().flatten().flatten() {
        if entry.file_name().to_string_lossy().starts_with(&prefix) {
            std::fs::set_permissions(entry.path(), std::fs::Permissions::from_mode(0o600))
                .with_context(|| format!("cannot make {} owner-only", entry.path().display()))?;
        }
    }
    Ok(())
}

fn process_alive(pid: i32) -> bool {
    // SAFETY: signal 0 only checks that the process exists.
    pid > 0 && (unsafe { libc::kill(pid, 0) } == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM))
}

/// Remove what runs whose launcher died left behind (a `kill -9` of the launcher): their dead
/// iceoryx2 nodes are cleaned by iceoryx2 itself, then their root and segments removed. A run
/// whose owner is alive, or one without an owner file (a tool's) that still has live nodes or
/// is younger than a minute, is left alone. Returns the run ids cleaned.
pub fn sweep_stale_runs() -> Vec<String> {
    let mut cleaned = Vec::new();
    let Ok(entries) = std::fs::read_dir("/tmp/quadvtc-iox2") else { return cleaned };
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let (run_id, is_owner_file) = match name.strip_suffix(".owner") {
            Some(id) => (id.to_string(), true),
            None => (name.clone(), false),
        };
        if iceoryx_config(&run_id).is_err() || cleaned.contains(&run_id) {
            continue;
        }
        let owner = std::fs::read_to_string(run_owner_file(&run_id)).ok().and_then(|t| t.trim().parse::<i32>().ok());
        let stale = match owner {
            Some(pid) => !process_alive(pid),
            None if is_owner_file => true,
            None => {
                let old = entry.metadata().and_then(|m| m.modified()).ok().and_then(|m| m.elapsed().ok()).is_some_and(|age| age > Duration::from_secs(60));
                old && alive_node_names(&run_id).map(|n| n.is_empty()).unwrap_or(false)
            }
        };
        if !stale {
            continue;
        }
        let _ = remove_dead_nodes(&run_id);
        remove_run_resources(&run_id);
        cleaned.push(run_id);
    }
    cleaned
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

/// Whether physics — the clock of the run — is still running: the run is over when it is not.
/// (A service whose direct upstream vanished may only be seeing that peer being restarted.)
pub fn physics_running(run_id: &str) -> bool {
    alive_node_names(run_id).map(|names| names.iter().any(|n| n == "physics")).unwrap_or(false)
}

/// Wait (in steps of `poll`) until `ready()` holds, at most `timeout`; a dead peer or the
/// timeout is an error naming what was awaited.
pub fn wait_until(run_id: &str, what: &str, timeout: Duration, ready: impl FnMut() -> bool) -> Result<()> {
    match wait_for(run_id, what, timeout, None, ready)? {
        true => Ok(()),
        false => Err(anyhow!("gave up after {:.1} s waiting for {what}", timeout.as_secs_f64())),
    }
}

/// Like [`wait_until`], for a peer the run can do without (the viewer): if that peer dies or the
/// wait times out, the wait ends with `Ok(false)` instead of an error, and the caller goes on
/// without it. The death of any other peer is still an error.
pub fn wait_for_optional_peer(run_id: &str, peer: &str, what: &str, timeout: Duration, ready: impl FnMut() -> bool) -> Result<bool> {
    wait_for(run_id, what, timeout, Some(peer), ready)
}

/// Poll `ready` until it holds (`true`), the timeout passes or `optional_peer` dies (`false`);
/// the death of any other peer is an error.
fn wait_for(run_id: &str, what: &str, timeout: Duration, optional_peer: Option<&str>, mut ready: impl FnMut() -> bool) -> Result<bool> {
    let start = std::time::Instant::now();
    while !ready() {
        if stop_requested() {
            return Err(anyhow!("stopped by a signal while waiting for {what}"));
        }
        if start.elapsed() > timeout {
            return Ok(false);
        }
        let dead = dead_peers(run_id)?;
        if optional_peer.is_some_and(|peer| dead.iter().any(|name| name == peer)) {
            return Ok(false);
        }
        if !dead.is_empty() {
            return Err(anyhow!("while waiting for {what}: peer(s) died: {}", dead.join(", ")));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    Ok(true)
}

/// File `k` (1-based) of a recording the viewer writes in segments: `first` itself, then
/// `<stem>-<k>.<ext>` beside it (run.rrd, run-2.rrd, run-3.rrd, ...).
pub fn recording_file(first: &std::path::Path, k: u32) -> PathBuf {
    if k <= 1 {
        return first.to_path_buf();
    }
    let stem = first.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "run".into());
    let ext = first.extension().map(|e| e.to_string_lossy().into_owned()).unwrap_or_else(|| "rrd".into());
    first.with_file_name(format!("{stem}-{k}.{ext}"))
}

/// Write `value` as pretty JSON to `dir/name`.
pub fn write_json(dir: &std::path::Path, name: &str, value: &serde_json::Value) -> Result<()> {
    let path = dir.join(name);
    std::fs::write(&path, serde_json::to_string_pretty(value)? + "\n").with_context(|| format!("cannot write {}", path.display()))
}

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

/// Set, once and for good, by SIGTERM or SIGINT (see [`watch_stop_signals`]).
static STOP_REQUESTED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

extern "C" fn on_stop_signal(_: libc::c_int) {
    STOP_REQUESTED.store(true, std::sync::atomic::Ordering::SeqCst);
}

/// Whether this process was asked to stop (SIGTERM or SIGINT).
pub fn stop_requested() -> bool {
    STOP_REQUESTED.load(std::sync::atomic::Ordering::SeqCst)
}

/// Makes SIGTERM and SIGINT stick: iceoryx2 0.10 keeps only the newest signal a process got and
/// clears it when read, so a SIGCONT (or any other signal it catches) that comes after a SIGTERM,
/// before the process looks, erases the request, and the service runs on until it is killed,
/// without writing its stats. Our own handler (async-signal-safe: one atomic store) replaces
/// iceoryx2's for these two signals; it is installed after iceoryx2's handler table exists, so
/// iceoryx2 does not install its own over it later. A WaitSet's wait still ends at once: the
/// signal interrupts it (no `SA_RESTART`). Idempotent.
pub fn watch_stop_signals() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // iceoryx2 builds its handler table (installing its own handlers) on first use.
        let _ = iceoryx2_bb_posix::signal::SignalHandler::termination_requested();
        for signal in [libc::SIGTERM, libc::SIGINT] {
            // SAFETY: a zeroed sigaction with an empty mask and a handler that only stores to an
            // atomic is a valid, async-signal-safe disposition.
            unsafe {
                let mut action: libc::sigaction = std::mem::zeroed();
                action.sa_sigaction = on_stop_signal as *const () as libc::sighandler_t;
                libc::sigemptyset(&mut action.sa_mask);
                action.sa_flags = 0;
                libc::sigaction(signal, &action, std::ptr::null_mut());
            }
        }
    });
}

/// A WaitSet for this process (termination requests end a wait).
pub fn new_waitset() -> Result<WaitSet<Ipc>> {
    WaitSetBuilder::new().create::<Ipc>().map_err(|e| anyhow!("cannot create a waitset: {e:?}"))
}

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

/// The loop of a downstream service: wait on `waitset` (never busy), call `on_wake` after each
/// wake-up (it takes what arrived and says whether it got anything, and by when it must be woken
/// again: to the µs, see [`timer`]), and end when the upstream publisher has gone after sending
/// (`upstream_connected` false), on a termination request, or with an error when a peer died or
/// nothing came for `peer_timeout`.
pub fn serve<H: Into<Handled>>(
    run_id: &str,
    waitset: &WaitSet<Ipc>,
    poll: Duration,
    peer_timeout: Duration,
    upstream_connected: impl Fn() -> bool,
    mut on_wake: impl FnMut() -> Result<H>,
) -> Result<Ended> {
    let timer = PreciseTimer::new()?;
    let _timer_guard = waitset.attach_notification(&timer).map_err(|e| anyhow!("waitset: {e:?}"))?;
    let mut seen_input = false;
    let mut last_input = std::time::Instant::now();
    let mut wake_by: Option<std::time::Instant> = None;
    loop {
        let poll_until = std::time::Instant::now() + poll;
        let wake = match wake_by {
            Some(at) if at < poll_until => match wait_precisely(waitset, &timer, at)? {
                // The instant asked for, not the poll: no sign of a silent peer.
                Wake::Timeout => Wake::Notified,
                wake => wake,
            },
            _ => wait_once(waitset, poll)?,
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
        if wake == Wake::Timeout {
            if seen_input && !upstream_connected() {
                return Ok(Ended::UpstreamDone);
            }
            if last_input.elapsed() > peer_timeout {
                let dead = dead_peers(run_id)?;
                if !dead.is_empty() {
                    return Err(anyhow!("no input for {:.1} s; peer(s) died: {}", peer_timeout.as_secs_f64(), dead.join(", ")));
                }
                return Err(anyhow!("no input for {:.1} s from a live upstream", peer_timeout.as_secs_f64()));
            }
        }
    }
}

/// A service's running counters, published as Telemetry every `every` ticks.
pub struct TelemetryReporter {
    outbox: Outbox<quadvtc_shared::messages::Telemetry>,
    service: [u8; 16],
    every: u64,
    ticks: u64,
    compute_ns_total: u64,
}

impl TelemetryReporter {
    pub fn open(node: &Node<Ipc>, service: &str, every: u64) -> Result<Self> {
        Ok(TelemetryReporter {
            outbox: Outbox::open(node)?,
            service: quadvtc_shared::messages::Telemetry::service_name(service),
            every: every.max(1),
            ticks: 0,
            compute_ns_total: 0,
        })
    }

    /// Count one handled tick that took `compute_ns`; every `every` ticks, publish the counters.
    pub fn tick(&mut self, tick: u64, sim_time: f64, compute_ns: u64, counters: TelemetryCounters) -> Result<()> {
        self.ticks += 1;
        self.compute_ns_total += compute_ns;
        if self.ticks.is_multiple_of(self.every) {
            let t = quadvtc_shared::messages::Telemetry {
                service: self.service,
                compute_ns: self.compute_ns_total / self.ticks,
                samples_received: counters.received,
                late_ticks: counters.late,
                missed_ticks: counters.missed,
                seq_gaps: counters.seq_gaps,
                safe_ticks: counters.safe,
                ..Default::default()
            };
            self.outbox.send(t, tick, sim_time)?;
        }
        Ok(())
    }

    /// Mean compute time per handled tick so far, µs.
    pub fn mean_compute_us(&self) -> f64 {
        self.compute_ns_total as f64 / 1e3 / self.ticks.max(1) as f64
    }
}

/// The counters a Telemetry sample carries.
#[derive(Debug, Clone, Copy, Default)]
pub struct TelemetryCounters {
    pub received: u64,
    pub late: u64,
    pub missed: u64,
    pub seq_gaps: u64,
    pub safe: u64,
}

/// This process's resident memory from /proc/self/status: (peak VmHWM, current VmRSS), KiB.
pub fn memory_kib() -> (u64, u64) {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let field = |name: &str| {
        status
            .lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|v| v.parse().ok())
            .unwrap_or(0)
    };
    (field("VmHWM:"), field("VmRSS:"))
}

/// Write a node's stats file: the node's own counters (its typed stats) beside the service's
/// (`ports`: what its ports received and lost, its faults, timing), as one JSON object.
pub fn write_node_stats(dir: &std::path::Path, name: &str, mut ports: serde_json::Value, node: &impl serde::Serialize) -> Result<()> {
    if let (Some(all), serde_json::Value::Object(node)) = (ports.as_object_mut(), serde_json::to_value(node)?) {
        all.extend(node);
    }
    write_stats(dir, name, ports)
}

/// Write `value` (an object) to `dir/name` with this process's memory figures added.
pub fn write_stats(dir: &std::path::Path, name: &str, mut value: serde_json::Value) -> Result<()> {
    let (peak, current) = memory_kib();
    if let Some(object) = value.as_object_mut() {
        object.insert("rss_peak_kib".into(), serde_json::json!(peak));
        object.insert("rss_final_kib".into(), serde_json::json!(current));
    }
    write_json(dir, name, &value)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_lost_before_the_first_read_and_between_reads_are_counted() {
        use quadvtc_shared::messages::Estimate;
        let run_id = format!("unit{}", std::process::id());
        {
            let node = open_node(&run_id, "counting").unwrap();
            let mut outbox = Outbox::<Estimate>::open(&node).unwrap();
            let inbox = Inbox::<Estimate>::open(&node).unwrap();
            let extra = 4;
            let sent = services::SUBSCRIBER_MAX_BUFFER_SIZE as u64 + extra;
            for tick in 0..sent {
                outbox.send(Estimate::default(), tick, tick as f64 * 1e-3).unwrap();
            }
            let mut got = Vec::new();
            inbox.receive_all(&mut got).unwrap();
            // Safe overflow kept the newest samples: the oldest `extra` never arrived.
            assert_eq!(got.len() as u64, services::SUBSCRIBER_MAX_BUFFER_SIZE as u64);
            assert_eq!(inbox.missed_before_first(), extra);
            assert_eq!(inbox.seq_gaps(), 0);
            for tick in sent..sent + 20 {
                outbox.send(Estimate::default(), tick, 0.0).unwrap();
            }
            got.clear();
            inbox.receive_all(&mut got).unwrap();
            assert_eq!(inbox.seq_gaps(), 4, "20 sent into a buffer of 16");
            assert_eq!(inbox.missed_before_first() + inbox.seq_gaps() + inbox.received(), sent + 20);
        }
        assert!(remove_run_resources(&run_id) > 0);
        assert_eq!(run_resources_left(&run_id), Vec::<String>::new());
    }

    #[test]
    fn run_ids_are_checked_and_isolate_roots() {
        assert!(iceoryx_config("abc-123").is_ok());
        assert!(iceoryx_config("").is_err());
        assert!(iceoryx_config("../etc").is_err());
        assert_ne!(run_root("a"), run_root("b"));
        assert_ne!(run_prefix("a"), run_prefix("b"));
    }
}
