//! IPC hop latency: iceoryx2 zero-copy publish-subscribe, woken by an event through a WaitSet (as
//! the services wait) or by the lockstep doorbell's semaphore event (as the lockstep chain waits),
//! against a Unix domain socket carrying the same bytes, between two processes.
//!
//! Ping-pong: this process sends a payload, the peer (`quadvtc ipc-peer`, another OS process)
//! answers with one of the same size; a hop is half the round trip. Both sides do what a real
//! producer and consumer would: the socket writes the bytes in and reads them out (two copies
//! through the kernel); iceoryx2 writes them once into a loaned shared-memory sample and the
//! receiver reads them in place.

use anyhow::{anyhow, bail, Context, Result};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetGuard;
use quadvtc_ipc::doorbell::DoorbellIpc;
use quadvtc_ipc::{iceoryx_config, monotonic_ns, Ipc};
use std::io::{Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

/// A payload of N bytes.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("quadvtc::BenchBlob")]
pub struct Blob<const N: usize> {
    pub data: [u8; N],
}

pub const SIZES: [usize; 4] = [64, 512, 4096, 65536];

struct IoxEnd<S: Service, const N: usize> {
    publisher: Publisher<S, Blob<N>, ()>,
    notifier: Notifier<S>,
    subscriber: Subscriber<S, Blob<N>, ()>,
    listener: Listener<S>,
}

/// How a receiver waits for the next notification.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Waiting {
    /// A WaitSet (epoll) on the listener's socket: how the services wait.
    WaitSet,
    /// On the listener alone: a semaphore event's `sem_timedwait` (the lockstep doorbell).
    Listener,
}

/// A service type the bench measures, and how its receiver waits.
trait BenchService: Service {
    const WAITING: Waiting;
    /// The listener on `waitset`, where the receiver waits on a WaitSet.
    fn attach<'w, 'a>(
        waitset: &'w WaitSet<Self>,
        listener: &'a Listener<Self>,
    ) -> Result<Option<WaitSetGuard<'w, 'a, Self>>>;
}

impl BenchService for Ipc {
    const WAITING: Waiting = Waiting::WaitSet;
    fn attach<'w, 'a>(
        waitset: &'w WaitSet<Self>,
        listener: &'a Listener<Self>,
    ) -> Result<Option<WaitSetGuard<'w, 'a, Self>>> {
        Ok(Some(waitset.attach_notification(listener).map_err(|e| anyhow!("{e:?}"))?))
    }
}

impl BenchService for DoorbellIpc {
    const WAITING: Waiting = Waiting::Listener;
    fn attach<'w, 'a>(_: &'w WaitSet<Self>, _: &'a Listener<Self>) -> Result<Option<WaitSetGuard<'w, 'a, Self>>> {
        Ok(None)
    }
}

fn iox_end<S: Service, const N: usize>(node: &Node<S>, out_topic: &str, in_topic: &str) -> Result<IoxEnd<S, N>> {
    let name = |t: &str| ServiceName::new(t).map_err(|e| anyhow!("{t}: {e:?}"));
    let pubsub = |t: &str| {
        node.service_builder(&name(t)?)
            .publish_subscribe::<Blob<N>>()
            .history_size(0)
            .subscriber_max_buffer_size(4)
            .open_or_create()
            .map_err(|e| anyhow!("{t}: {e:?}"))
    };
    let event = |t: &str| node.service_builder(&name(t)?).event().open_or_create().map_err(|e| anyhow!("{t}: {e:?}"));
    let listener = event(in_topic)?.listener_builder().create().map_err(|e| anyhow!("{e:?}"))?;
    let subscriber = pubsub(in_topic)?.subscriber_builder().create().map_err(|e| anyhow!("{e:?}"))?;
    let publisher = pubsub(out_topic)?.publisher_builder().create().map_err(|e| anyhow!("{e:?}"))?;
    let notifier = event(out_topic)?.notifier_builder().create().map_err(|e| anyhow!("{e:?}"))?;
    Ok(IoxEnd { publisher, notifier, subscriber, listener })
}

impl<S: Service, const N: usize> IoxEnd<S, N> {
    /// Write `bytes` straight into a loaned shared-memory sample (one copy, as a producer
    /// writing its data in place would) and publish it.
    fn send(&self, bytes: &[u8; N]) -> Result<()> {
        let mut sample = self.publisher.loan_uninit().map_err(|e| anyhow!("{e:?}"))?;
        // SAFETY: Blob<N> is exactly N bytes of u8 (repr(C)); all of them are written before
        // the sample is marked initialised.
        let sample = unsafe {
            std::ptr::copy_nonoverlapping(bytes.as_ptr(), sample.payload_mut().as_mut_ptr() as *mut u8, N);
            sample.assume_init()
        };
        sample.send().map_err(|e| anyhow!("{e:?}"))?;
        self.notifier.notify().map_err(|e| anyhow!("{e:?}"))?;
        Ok(())
    }

    /// Wait (never spinning: on `waitset` when given, else on the listener alone) for the next
    /// sample, at most `timeout`; the payload is read in place (its first byte), not copied out.
    fn receive(&self, waitset: Option<&WaitSet<S>>, timeout: Duration) -> Result<Option<u8>> {
        let start = std::time::Instant::now();
        loop {
            if waitset.is_some() {
                self.listener.try_wait(|_| {}).map_err(|e| anyhow!("{e:?}"))?;
            }
            if let Some(sample) = self.subscriber.receive().map_err(|e| anyhow!("{e:?}"))? {
                return Ok(Some(sample.payload().data[0]));
            }
            let left = timeout.saturating_sub(start.elapsed());
            if left.is_zero() {
                return Ok(None);
            }
            match waitset {
                Some(waitset) => {
                    waitset
                        .wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, left)
                        .map_err(|e| anyhow!("{e:?}"))?;
                }
                None => {
                    self.listener.timed_wait(|_| {}, left).map_err(|e| anyhow!("{e:?}"))?;
                }
            }
        }
    }
}

fn iox_node<S: Service>(run_id: &str, name: &str) -> Result<Node<S>> {
    let config = iceoryx_config(run_id)?;
    NodeBuilder::new()
        .name(&NodeName::new(name).map_err(|e| anyhow!("{e:?}"))?)
        .config(&config)
        .create::<S>()
        .map_err(|e| anyhow!("{e:?}"))
}

/// The peer: answer every ping with a pong of the same size until `count` are done, on CPU
/// `cpu` when given.
pub fn peer(transport: &str, size: usize, count: usize, run_id: &str, socket: &str, cpu: Option<usize>) -> Result<()> {
    if let Some(cpu) = cpu {
        crate::launch_file::pin_current_thread(&[cpu])?;
    }
    match (transport, size) {
        ("iox", 64) => iox_peer::<Ipc, 64>(count, run_id),
        ("iox", 512) => iox_peer::<Ipc, 512>(count, run_id),
        ("iox", 4096) => iox_peer::<Ipc, 4096>(count, run_id),
        ("iox", 65536) => iox_peer::<Ipc, 65536>(count, run_id),
        ("iox-sem", 64) => iox_peer::<DoorbellIpc, 64>(count, run_id),
        ("iox-sem", 512) => iox_peer::<DoorbellIpc, 512>(count, run_id),
        ("iox-sem", 4096) => iox_peer::<DoorbellIpc, 4096>(count, run_id),
        ("iox-sem", 65536) => iox_peer::<DoorbellIpc, 65536>(count, run_id),
        ("uds", _) => {
            let mut stream = UnixStream::connect(socket).with_context(|| format!("connect {socket}"))?;
            let mut buf = vec![0u8; size];
            for _ in 0..count {
                stream.read_exact(&mut buf)?;
                stream.write_all(&buf)?;
            }
            Ok(())
        }
        _ => bail!("unknown transport {transport} or size {size}"),
    }
}

fn iox_peer<S: BenchService, const N: usize>(count: usize, run_id: &str) -> Result<()> {
    let node = iox_node::<S>(run_id, "bench-peer")?;
    let end = iox_end::<S, N>(&node, &format!("bench/pong/{N}"), &format!("bench/ping/{N}"))?;
    let waitset = WaitSetBuilder::new().create::<S>().map_err(|e| anyhow!("{e:?}"))?;
    let _guard = S::attach(&waitset, &end.listener)?;
    let waitset = (S::WAITING == Waiting::WaitSet).then_some(&waitset);
    let reply = Box::new([5u8; N]);
    for _ in 0..count {
        end.receive(waitset, Duration::from_secs(10))?.ok_or_else(|| anyhow!("no ping within 10 s"))?;
        end.send(&reply)?;
    }
    Ok(())
}

fn spawn_peer(transport: &str, size: usize, count: usize, run_id: &str, socket: &str, cpu: usize) -> Result<Child> {
    let exe = std::env::current_exe()?;
    Command::new(exe)
        .args([
            "ipc-peer",
            "--transport",
            transport,
            "--size",
            &size.to_string(),
            "--count",
            &count.to_string(),
            "--run-id",
            run_id,
            "--socket",
            socket,
            "--cpu",
            &cpu.to_string(),
        ])
        .stdin(Stdio::null())
        .spawn()
        .context("cannot start the benchmark peer process")
}

/// Hop latencies (ns) for one transport and size, the peer on CPU `pong_cpu`: half of each
/// round trip, after a warm-up of its own.
fn measure(transport: &str, size: usize, rounds: usize, run_id: &str, pong_cpu: usize) -> Result<Vec<f64>> {
    let warmup = WARMUP_ROUNDS;
    let total = warmup + rounds;
    let socket = std::env::temp_dir().join(format!("quadvtc-bench-{run_id}-{size}.sock"));
    let _ = std::fs::remove_file(&socket);
    let socket_text = socket.display().to_string();
    let mut hops = Vec::with_capacity(rounds);
    match transport {
        "uds" => {
            let listener = UnixListener::bind(&socket)?;
            let mut child = spawn_peer("uds", size, total, run_id, &socket_text, pong_cpu)?;
            let (mut stream, _) = listener.accept()?;
            let mut buf = vec![7u8; size];
            for i in 0..total {
                let start = monotonic_ns();
                stream.write_all(&buf)?;
                stream.read_exact(&mut buf)?;
                if i >= warmup {
                    hops.push((monotonic_ns() - start) as f64 / 2.0);
                }
            }
            child.wait()?;
            let _ = std::fs::remove_file(&socket);
        }
        "iox" => match size {
            64 => iox_measure::<Ipc, 64>(&mut hops, warmup, total, run_id, pong_cpu, transport)?,
            512 => iox_measure::<Ipc, 512>(&mut hops, warmup, total, run_id, pong_cpu, transport)?,
            4096 => iox_measure::<Ipc, 4096>(&mut hops, warmup, total, run_id, pong_cpu, transport)?,
            65536 => iox_measure::<Ipc, 65536>(&mut hops, warmup, total, run_id, pong_cpu, transport)?,
            _ => bail!("unsupported size {size}"),
        },
        "iox-sem" => match size {
            64 => iox_measure::<DoorbellIpc, 64>(&mut hops, warmup, total, run_id, pong_cpu, transport)?,
            512 => iox_measure::<DoorbellIpc, 512>(&mut hops, warmup, total, run_id, pong_cpu, transport)?,
            4096 => iox_measure::<DoorbellIpc, 4096>(&mut hops, warmup, total, run_id, pong_cpu, transport)?,
            65536 => iox_measure::<DoorbellIpc, 65536>(&mut hops, warmup, total, run_id, pong_cpu, transport)?,
            _ => bail!("unsupported size {size}"),
        },
        _ => bail!("unknown transport {transport}"),
    }
    Ok(hops)
}

fn iox_measure<S: BenchService, const N: usize>(
    hops: &mut Vec<f64>,
    warmup: usize,
    total: usize,
    run_id: &str,
    pong_cpu: usize,
    transport: &str,
) -> Result<()> {
    let node = iox_node::<S>(run_id, "bench")?;
    let end = iox_end::<S, N>(&node, &format!("bench/ping/{N}"), &format!("bench/pong/{N}"))?;
    let waitset = WaitSetBuilder::new().create::<S>().map_err(|e| anyhow!("{e:?}"))?;
    let _guard = S::attach(&waitset, &end.listener)?;
    let waitset = (S::WAITING == Waiting::WaitSet).then_some(&waitset);
    let mut child = spawn_peer(transport, N, total, run_id, "", pong_cpu)?;
    // Wait until the peer has subscribed to ping (a sample sent before would be lost).
    let start = std::time::Instant::now();
    let ping_service = node
        .service_builder(&ServiceName::new(&format!("bench/ping/{N}")).map_err(|e| anyhow!("{e:?}"))?)
        .publish_subscribe::<Blob<N>>()
        .open_or_create()
        .map_err(|e| anyhow!("{e:?}"))?;
    while ping_service.dynamic_config().number_of_subscribers() < 1 {
        if start.elapsed() > Duration::from_secs(10) {
            bail!("the benchmark peer did not subscribe within 10 s");
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    std::thread::sleep(Duration::from_millis(20));
    let bytes = Box::new([7u8; N]);
    let mut i = 0;
    while i < total {
        let t0 = monotonic_ns();
        end.send(&bytes)?;
        match end.receive(waitset, Duration::from_millis(200))? {
            Some(_) => {
                if i >= warmup {
                    hops.push((monotonic_ns() - t0) as f64 / 2.0);
                }
                i += 1;
            }
            // A ping lost at start-up (connection not yet made): send it again.
            None if i == 0 => continue,
            None => bail!("no pong within 200 ms at round {i}"),
        }
    }
    child.wait()?;
    Ok(())
}

/// The hops measured: iceoryx2 as the services wait (a WaitSet on the event's socket), iceoryx2
/// as the lockstep chain waits (its doorbell: a semaphore event, waited on alone), and a Unix
/// socket carrying the bytes.
pub const TRANSPORTS: [&str; 3] = ["iox", "iox-sem", "uds"];

fn transport_name(transport: &str) -> &'static str {
    match transport {
        "iox" => "iceoryx2",
        "iox-sem" => "iceoryx2, doorbell",
        _ => "Unix socket",
    }
}

/// Round trips before the measured ones (connection set-up, page faults, caches).
const WARMUP_ROUNDS: usize = 500;

/// Where ping (this process) and pong (the peer) run.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct HopLayout {
    pub ping_cpu: usize,
    pub pong_cpu: usize,
}

impl HopLayout {
    pub fn name(&self) -> String {
        if self.ping_cpu == self.pong_cpu {
            format!("same core (CPU {})", self.ping_cpu)
        } else {
            format!("different cores (CPU {} and {})", self.ping_cpu, self.pong_cpu)
        }
    }
}

/// One case of the hop benchmark, repeated: hop latency percentiles of each repeat, µs.
#[derive(Debug, Clone, serde::Serialize)]
pub struct HopCase {
    pub layout: String,
    pub bytes: usize,
    pub transport: &'static str,
    pub rounds: usize,
    pub p50_us: Vec<f64>,
    pub p99_us: Vec<f64>,
    pub max_us: Vec<f64>,
}

/// Every size and transport in each of `layouts`, `repeats` times (interleaved), `rounds`
/// measured round trips each; this thread is pinned to each layout's ping CPU meanwhile.
pub fn bench_ipc(rounds: usize, repeats: usize, layouts: &[HopLayout]) -> Result<Vec<HopCase>> {
    let run_id = format!("bench{:04x}", std::process::id() & 0xffff);
    let original = crate::launch_file::launcher_cpus();
    let mut cases: Vec<HopCase> = Vec::new();
    let result = (|| -> Result<()> {
        for layout in layouts {
            crate::launch_file::pin_current_thread(&[layout.ping_cpu])?;
            for size in SIZES {
                for transport in TRANSPORTS {
                    cases.push(HopCase {
                        layout: layout.name(),
                        bytes: size,
                        transport: transport_name(transport),
                        rounds,
                        p50_us: vec![],
                        p99_us: vec![],
                        max_us: vec![],
                    });
                }
            }
            let first = cases.len() - SIZES.len() * TRANSPORTS.len();
            for _ in 0..repeats {
                for (k, (size, transport)) in
                    SIZES.iter().flat_map(|&s| TRANSPORTS.iter().map(move |&t| (s, t))).enumerate()
                {
                    let mut hops = measure(transport, size, rounds, &run_id, layout.pong_cpu)?;
                    hops.sort_by(|a, b| a.total_cmp(b));
                    let p = |q: f64| quadvtc_shared::run::metrics::percentile(&hops, q) / 1e3;
                    let case = &mut cases[first + k];
                    case.p50_us.push(p(0.5));
                    case.p99_us.push(p(0.99));
                    case.max_us.push(p(1.0));
                }
            }
        }
        Ok(())
    })();
    let _ = crate::launch_file::pin_current_thread(&original);
    crate::run::remove_run_resources(&run_id);
    result.map(|_| cases)
}

/// Where the peer's socket lives, for the `ipc-peer` command line.
pub fn default_socket() -> PathBuf {
    std::env::temp_dir().join("quadvtc-bench.sock")
}
