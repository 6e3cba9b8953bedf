//! What both ends of the network bridge share: the zenoh session, the key expressions and the
//! encoding.
//!
//! The bridge (`quadvtc-bridge`, a process of the stack) publishes a run's Estimate, Setpoint,
//! Telemetry and Truth under `quadvtc/<run id>/<topic>` and subscribes
//! `quadvtc/<run id>/velocity_command`; `quadvtc remote` and `quadvtc teleop --connect` are the
//! other end. Payloads are the message types of `quadvtc_shared::messages` as JSON (one object,
//! field names as in the structs, SI units): readable by any zenoh client in any language.
//!
//! Sessions are zenoh peers with multicast scouting off: they find each other only through the
//! endpoints given (`tcp/HOST:PORT`), the bridge listening, the remote end connecting.

use anyhow::{anyhow, Result};
use zenoh::Wait;

/// The topics the bridge publishes, as the key's last part.
pub const TOPICS: [&str; 4] = ["estimate", "setpoint", "telemetry", "truth"];

/// The topic velocity commands come in on.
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

/// An endpoint as zenoh takes it (`tcp/127.0.0.1:7447`), checked here so that a typo is named.
pub fn check_endpoint(endpoint: &str) -> Result<()> {
    let rest = endpoint.strip_prefix("tcp/").ok_or_else(|| anyhow!("endpoint '{endpoint}': only tcp/HOST:PORT is built in (e.g. tcp/127.0.0.1:7447)"))?;
    let (host, port) = rest.rsplit_once(':').ok_or_else(|| anyhow!("endpoint '{endpoint}': no port (tcp/HOST:PORT)"))?;
    if host.is_empty() || port.parse::<u16>().is_err() {
        return Err(anyhow!("endpoint '{endpoint}': want tcp/HOST:PORT with a port 0-65535"));
    }
    Ok(())
}

/// A zenoh peer session listening on `listen` and connecting to `connect`, multicast scouting
/// off.
pub fn open_session(listen: &[String], connect: &[String]) -> Result<zenoh::Session> {
    for e in listen.iter().chain(connect) {
        check_endpoint(e)?;
    }
    let mut config = zenoh::Config::default();
    let json = |v: &[String]| serde_json::to_string(v).expect("strings serialise");
    let set = |config: &mut zenoh::Config, key: &str, value: String| config.insert_json5(key, &value).map_err(|e| anyhow!("zenoh config {key} = {value}: {e}"));
    set(&mut config, "mode", "\"peer\"".into())?;
    set(&mut config, "scouting/multicast/enabled", "false".into())?;
    set(&mut config, "listen/endpoints", json(listen))?;
    set(&mut config, "connect/endpoints", json(connect))?;
    zenoh::open(config).wait().map_err(|e| anyhow!("cannot open a zenoh session (listen {listen:?}, connect {connect:?}): {e}"))
}

/// A sample's payload as one of the message types.
pub fn decode<T: serde::de::DeserializeOwned>(payload: &[u8]) -> Result<T> {
    serde_json::from_slice(payload).map_err(|e| anyhow!("not a {}: {e}", std::any::type_name::<T>()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use quadvtc_shared::messages::{Estimate, VelocityCommand};

    #[test]
    fn keys_read_back_and_bad_endpoints_are_named() {
        assert_eq!(key("ab12", "estimate"), "quadvtc/ab12/estimate");
        assert_eq!(parse_key("quadvtc/ab12/estimate"), Some(("ab12", "estimate")));
        assert_eq!(parse_key("quadvtc/ab12"), None);
        assert!(check_endpoint("tcp/127.0.0.1:7447").is_ok());
        assert!(check_endpoint("udp/127.0.0.1:7447").unwrap_err().to_string().contains("only tcp/HOST:PORT"));
        assert!(check_endpoint("tcp/127.0.0.1").unwrap_err().to_string().contains("no port"));
        assert!(check_endpoint("tcp/127.0.0.1:99999").is_err());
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
        let bridge = open_session(std::slice::from_ref(&endpoint), &[]).unwrap();
        let remote = open_session(&[], std::slice::from_ref(&endpoint)).unwrap();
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
