//! The bridge's security on loopback, at the zenoh level: keys from `quadvtc bridge keys`, a
//! bridge session with its config, and peers with good, missing and wrong credentials. Who gets
//! samples, whose commands arrive, and what zenoh's access control dropped and counted.

use quadvtc_bridge::denials::Denials;
use quadvtc_bridge::keys::{make_keys, parse_peer, Auth, KeysRequest};
use quadvtc_bridge::security::{bridge_config, peer_config, BridgeSecurity, Identity};
use quadvtc_bridge::{command_key, command_peer, key, open_session};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::{Duration, Instant};
use zenoh::Wait;

const RUN: &str = "r1";

/// zenoh's access-control lines go to one process-wide subscriber.
fn denials() -> &'static Denials {
    static DENIALS: OnceLock<Denials> = OnceLock::new();
    DENIALS.get_or_init(|| {
        use tracing_subscriber::layer::SubscriberExt;
        let d = Denials::default();
        // RUST_LOG=zenoh=debug shows zenoh's side of a failure.
        let lines = std::env::var("RUST_LOG").ok().map(|f| {
            tracing_subscriber::fmt::layer()
                .with_writer(std::io::stderr)
                .with_filter(tracing_subscriber::EnvFilter::new(f))
        });
        use tracing_subscriber::Layer;
        tracing::subscriber::set_global_default(tracing_subscriber::registry().with(d.layer()).with(lines)).unwrap();
        d
    })
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// A bridge session publishing an estimate every 10 ms until dropped, and what arrived on its
/// command keys (peer names).
struct Bridge {
    session: zenoh::Session,
    stop: Arc<AtomicBool>,
    commands: zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
}

impl Bridge {
    fn start(endpoint: &str, security: &BridgeSecurity) -> Bridge {
        let session =
            open_session(bridge_config(&[endpoint.to_string()], &[], Some(security)).unwrap(), "bridge").unwrap();
        let commands = session.declare_subscriber(command_key(RUN, "*")).wait().unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let (s, flag) = (session.clone(), stop.clone());
        std::thread::spawn(move || {
            while !flag.load(Ordering::Relaxed) {
                let _ = s.put(key(RUN, "estimate"), b"{}".to_vec()).wait();
                std::thread::sleep(Duration::from_millis(10));
            }
        });
        Bridge { session, stop, commands }
    }

    fn commands_from(&self) -> Vec<String> {
        let mut from = Vec::new();
        while let Ok(Some(s)) = self.commands.try_recv() {
            from.push(command_peer(s.key_expr().as_str()).unwrap().to_string());
        }
        from
    }
}

impl Drop for Bridge {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        let _ = self.session.close().wait();
    }
}

/// Estimates `identity` hears within `wait`, and whether its puts on `steer_as`'s key were sent.
fn try_peer(endpoint: &str, identity: &Identity, steer_as: &str, wait: Duration) -> usize {
    let session = open_session(peer_config(endpoint, identity).unwrap(), "peer").unwrap();
    let estimates = session.declare_subscriber(key("*", "estimate")).wait().unwrap();
    let start = Instant::now();
    let mut heard = 0;
    while start.elapsed() < wait {
        let _ = session.put(command_key(RUN, steer_as), b"{}".to_vec()).wait();
        while let Ok(Some(_)) = estimates.try_recv() {
            heard += 1;
        }
        if heard >= 20 && start.elapsed() > Duration::from_millis(500) {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = session.close().wait();
    heard
}

/// Keys for laptop (read, steer), dash (read) and stranger, whom the bridge's config then leaves
/// out: a certificate of the same CA, but no listed peer.
fn keys(dir: &std::path::Path, auth: Auth) -> (BridgeSecurity, std::path::PathBuf) {
    let peers = vec![parse_peer("laptop").unwrap(), parse_peer("dash:read").unwrap(), parse_peer("stranger").unwrap()];
    let made = make_keys(&KeysRequest { out: dir.to_path_buf(), peers, hosts: vec![], auth, days: 2 }).unwrap();
    let mut security = BridgeSecurity::load(&made.bridge_dir.join("bridge.toml")).unwrap();
    security.peers.retain(|p| p.name != "stranger");
    (security, dir.to_path_buf())
}

#[test]
fn mutual_tls_lets_in_only_certified_peers_and_only_steer_peers_steer() {
    let denials = denials();
    let tmp = tempfile::tempdir().unwrap();
    let (security, dir) = keys(&tmp.path().join("keys"), Auth::Mtls);
    let endpoint = format!("quic/127.0.0.1:{}", free_port());
    let bridge = Bridge::start(&endpoint, &security);
    let laptop = Identity::load(&dir.join("laptop")).unwrap();
    let dash = Identity::load(&dir.join("dash")).unwrap();

    // The steer peer hears estimates and its commands arrive, under its own name.
    assert!(try_peer(&endpoint, &laptop, "laptop", Duration::from_secs(10)) >= 20);
    std::thread::sleep(Duration::from_millis(200));
    let from = bridge.commands_from();
    assert!(!from.is_empty() && from.iter().all(|p| p == "laptop"), "{from:?}");

    // The read peer hears estimates; its commands, as itself or as another, never arrive, and
    // zenoh counts them dropped.
    let before = denials.snapshot().values().map(|d| d.puts).sum::<u64>();
    assert!(try_peer(&endpoint, &dash, "dash", Duration::from_secs(10)) >= 20);
    assert!(try_peer(&endpoint, &dash, "laptop", Duration::from_secs(10)) >= 20);
    std::thread::sleep(Duration::from_millis(200));
    assert_eq!(bridge.commands_from(), Vec::<String>::new());
    let snapshot = denials.snapshot();
    let dropped = snapshot.values().map(|d| d.puts).sum::<u64>() - before;
    assert!(dropped >= 20, "zenoh dropped and counted the read peer's puts: {dropped} ({snapshot:?})");
    assert_eq!(
        snapshot.keys().collect::<Vec<_>>(),
        ["dash"],
        "counted under the peer's name, and only the read peer's: {snapshot:?}"
    );

    // No client certificate; a certificate from another CA: refused, no sample.
    let no_cert = Identity { name: "laptop".into(), ca: laptop.ca.clone(), ..Identity::default() };
    assert_eq!(try_peer(&endpoint, &no_cert, "laptop", Duration::from_secs(3)), 0);
    let (_, other) = keys(&tmp.path().join("other"), Auth::Mtls);
    let forged = Identity { ca: laptop.ca.clone(), ..Identity::load(&other.join("laptop")).unwrap() };
    assert_eq!(try_peer(&endpoint, &forged, "laptop", Duration::from_secs(3)), 0);
    // A certificate of the CA, but no listed peer: nothing, and its commands never arrive.
    let unlisted_before = denials.unlisted();
    assert_eq!(
        try_peer(&endpoint, &Identity::load(&dir.join("stranger")).unwrap(), "stranger", Duration::from_secs(3)),
        0
    );
    assert!(denials.unlisted() > unlisted_before, "zenoh said the session matched no peer");
    // Plain TCP to a TLS port: nothing.
    assert_eq!(
        try_peer(&endpoint.replace("quic/", "tcp/"), &Identity::anonymous(), "anonymous", Duration::from_secs(2)),
        0
    );
    assert_eq!(bridge.commands_from(), Vec::<String>::new());
}

#[test]
fn passwords_over_tls_let_in_only_the_right_password() {
    denials();
    let tmp = tempfile::tempdir().unwrap();
    let (security, dir) = keys(&tmp.path().join("keys"), Auth::Password);
    let endpoint = format!("quic/127.0.0.1:{}", free_port());
    let bridge = Bridge::start(&endpoint, &security);
    let laptop = Identity::load(&dir.join("laptop")).unwrap();
    assert!(try_peer(&endpoint, &laptop, "laptop", Duration::from_secs(10)) >= 20);
    std::thread::sleep(Duration::from_millis(200));
    assert!(bridge.commands_from().iter().any(|p| p == "laptop"));

    use std::os::unix::fs::OpenOptionsExt;
    let wrong = tmp.path().join("wrong");
    std::fs::OpenOptions::new().write(true).create_new(true).mode(0o600).open(&wrong).unwrap();
    std::fs::write(&wrong, "0123456789abcdef0123456789abcdef\n").unwrap();
    let wrong_password = Identity { password_file: Some(wrong), ..laptop.clone() };
    assert_eq!(try_peer(&endpoint, &wrong_password, "laptop", Duration::from_secs(3)), 0);
    let no_password = Identity { password_file: None, ..laptop };
    assert_eq!(try_peer(&endpoint, &no_password, "laptop", Duration::from_secs(3)), 0);
    assert_eq!(bridge.commands_from(), Vec::<String>::new());
}
