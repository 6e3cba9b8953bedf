//! What both ends of the network bridge share: the zenoh session, the key expressions and the
//! encoding.
//!
//! The bridge (`quadvtc-bridge`, a process of the stack) publishes a run's Estimate, Setpoint,
//! Telemetry and Truth under `quadvtc/<run id>/<topic>` and subscribes
//! `quadvtc/<run id>/velocity_command/*` (one key per peer); `quadvtc remote` and
//! `quadvtc teleop --connect` are the
//! other end. Payloads are the message types of `quadvtc_shared::data::messages` as JSON (one object,
//! field names as in the structs, SI units): readable by any zenoh client in any language.
//!
//! Sessions are zenoh peers with multicast scouting off: they find each other only through the
//! endpoints given (`tcp/HOST:PORT`, `quic/HOST:PORT`, `tls/HOST:PORT`), the bridge listening, the remote end
//! connecting. Who may connect and what each peer may do: [`security`].

pub mod denials;
pub mod edge;
pub mod keys;
pub mod security;

use anyhow::{anyhow, Result};
use zenoh::Wait;

/// The topics the bridge publishes, as the key's last part.
pub const TOPICS: [&str; 4] = ["estimate", "setpoint", "telemetry", "truth"];

/// The topic velocity commands come in on, one key a peer below it ([`command_key`]).
pub const COMMAND_TOPIC: &str = "velocity_command";

/// `quadvtc/<run>/<topic>`; `run` may be `*` to match every run.
pub fn key(run: &str, topic: &str) -> String {
    format!("quadvtc/{run}/{topic}")
}

/// The run id and topic of a key this bridge published under.
pub fn parse_key(key: &str) -> Option<(&str, &str)> {
    let mut parts = key.split('/');
    match (parts.next(), parts.next(), parts.next(), parts.next()) {
        (Some("quadvtc"), Some(run), Some(topic), None) => Some((run, topic)),
        _ => None,
    }
}

/// A zenoh session from `config` ([`security::bridge_config`], [`security::peer_config`]).
pub fn open_session(config: zenoh::Config, what: &str) -> Result<zenoh::Session> {
    zenoh::open(config).wait().map_err(|e| anyhow!("cannot open a zenoh session ({what}): {e}"))
}

/// The key a peer named `peer` steers on: `quadvtc/<run>/velocity_command/<peer>`.
pub fn command_key(run: &str, peer: &str) -> String {
    format!("quadvtc/{run}/{COMMAND_TOPIC}/{peer}")
}

/// The peer a command key belongs to.
pub fn command_peer(key: &str) -> Option<&str> {
    let mut parts = key.split('/');
    match (parts.next(), parts.next(), parts.next(), parts.next(), parts.next()) {
        (Some("quadvtc"), Some(_), Some(COMMAND_TOPIC), Some(peer), None) => Some(peer),
        _ => None,
    }
}

/// A sample's payload as one of the message types.
pub fn decode<T: serde::de::DeserializeOwned>(payload: &[u8]) -> Result<T> {
    serde_json::from_slice(payload).map_err(|e| anyhow!("not a {}: {e}", std::any::type_name::<T>()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use quadvtc_shared::data::messages::{Estimate, VelocityCommand};

    #[test]
    fn keys_read_back() {
        assert_eq!(key("ab12", "estimate"), "quadvtc/ab12/estimate");
        assert_eq!(parse_key("quadvtc/ab12/estimate"), Some(("ab12", "estimate")));
        assert_eq!(parse_key("quadvtc/ab12"), None);
        assert_eq!(command_peer(&command_key("ab12", "laptop")), Some("laptop"));
        assert_eq!(command_peer("quadvtc/ab12/estimate/laptop"), None);
        assert_eq!(command_peer("quadvtc/ab12/velocity_command"), None);
    }

    #[test]
    fn messages_cross_as_json_and_back_exactly() {
        let mut e = Estimate::default();
        e.header.tick = 42;
        e.roll_pitch_yaw = [0.1, -0.2, 1.0 / 3.0];
        let text = serde_json::to_vec(&e).unwrap();
        assert_eq!(decode::<Estimate>(&text).unwrap(), e);
        let c: VelocityCommand = decode(br#"{"header":{"seq":0,"tick":0,"sim_time":0.0,"send_time_ns":0},"vx":0.05,"vy":0.0,"yaw_rate":0.2,"stand":0}"#).unwrap();
        assert_eq!((c.vx, c.yaw_rate), (0.05, 0.2));
        assert!(decode::<VelocityCommand>(b"{\"vx\": 1}").unwrap_err().to_string().contains("VelocityCommand"));
    }

    /// Two sessions on loopback, one listening, one connecting: a sample crosses.
    #[test]
    fn a_sample_crosses_between_two_sessions_on_loopback() {
        let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        let endpoint = format!("tcp/127.0.0.1:{port}");
        let bridge =
            open_session(security::bridge_config(std::slice::from_ref(&endpoint), &[], None).unwrap(), "bridge")
                .unwrap();
        let remote =
            open_session(security::peer_config(&endpoint, &security::Identity::anonymous()).unwrap(), "remote")
                .unwrap();
        let subscriber = remote.declare_subscriber(key("*", "estimate")).wait().unwrap();
        let start = std::time::Instant::now();
        loop {
            bridge.put(key("run1", "estimate"), b"{}".to_vec()).wait().unwrap();
            if let Ok(Some(sample)) = subscriber.try_recv() {
                assert_eq!(parse_key(sample.key_expr().as_str()), Some(("run1", "estimate")));
                break;
            }
            assert!(start.elapsed() < std::time::Duration::from_secs(10), "nothing crossed in 10 s");
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
    }
}
