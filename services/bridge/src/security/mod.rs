//! Who may reach the bridge, how they prove it, and what each may do (docs/security.md).
//!
//! - The bridge's side is a TOML file (`quadvtc run --bridge-config FILE`): its TLS certificate,
//!   how peers authenticate (mutual TLS, or zenoh's user/password over TLS), the peers by name
//!   with their rights (`read`, `steer`) and the limits on incoming commands. Made, with the keys,
//!   by `quadvtc bridge keys`.
//! - A peer's side is an identity file (`quadvtc remote --identity DIR`): its name, the CA that
//!   signed the bridge's certificate, its own certificate and key or its password.
//! - Rights become zenoh access-control rules, so zenoh itself drops what a peer may not do.
//!
//! A peer is named by its certificate's common name (mutual TLS) or its user name (passwords);
//! it steers on a key of its own, `quadvtc/<run>/velocity_command/<name>`, which the rules let
//! only that peer publish on: the bridge knows who sent a command from its key.

use anyhow::{anyhow, bail, Context, Result};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// What a peer may do.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Right {
    /// Subscribe to the telemetry topics (estimate, setpoint, telemetry, truth).
    Read,
    /// Publish velocity commands.
    Steer,
}

impl Right {
    /// As in the config: `read`, `steer`.
    pub fn name(self) -> &'static str {
        match self {
            Right::Read => "read",
            Right::Steer => "steer",
        }
    }
}

/// One peer the bridge knows.
#[derive(Debug, Clone, PartialEq)]
pub struct Peer {
    /// Its certificate's common name or its user name; also the last part of its command key.
    pub name: String,
    pub rights: Vec<Right>,
}

/// The bridge's TLS files.
#[derive(Debug, Clone, PartialEq)]
pub struct TlsFiles {
    /// The CA that signed the bridge's and the peers' certificates (PEM).
    pub ca: PathBuf,
    pub certificate: PathBuf,
    pub private_key: PathBuf,
    /// Peers must show a certificate signed by `ca` (mutual TLS).
    pub mutual: bool,
}

/// Limits on velocity commands from the network, checked before the planner sees them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandLimits {
    /// Commands a second per peer, at most (a burst of a fifth of a second's worth passes).
    pub max_rate_hz: f64,
    /// Largest payload, bytes.
    pub max_bytes: usize,
    /// A command whose longest step is more than this many times what the legs reach is refused;
    /// up to it the planner clamps it, as a local command's.
    pub max_over_reach: f64,
}

impl Default for CommandLimits {
    fn default() -> Self {
        CommandLimits { max_rate_hz: 100.0, max_bytes: 1024, max_over_reach: 2.0 }
    }
}

/// The bridge's security settings, from its TOML file.
#[derive(Debug, Clone, PartialEq)]
pub struct BridgeSecurity {
    /// The file they came from.
    pub source: PathBuf,
    pub tls: Option<TlsFiles>,
    /// zenoh's user/password dictionary (`user:password` a line).
    pub passwords: Option<PathBuf>,
    pub peers: Vec<Peer>,
    pub commands: CommandLimits,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSecurity {
    tls: Option<RawTls>,
    passwords: Option<PathBuf>,
    #[serde(default)]
    peer: Vec<RawPeer>,
    #[serde(default)]
    commands: RawCommands,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTls {
    ca: PathBuf,
    certificate: PathBuf,
    private_key: PathBuf,
    #[serde(default = "yes")]
    mutual: bool,
}

fn yes() -> bool {
    true
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPeer {
    name: String,
    may: Vec<Right>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawCommands {
    max_rate_hz: Option<f64>,
    max_bytes: Option<usize>,
    max_over_reach: Option<f64>,
}

/// A peer name: it is a zenoh key chunk and a certificate's common name, so letters, digits,
/// `-`, `_` and `.` only, 1 to 64 of them.
pub fn check_peer_name(name: &str) -> Result<()> {
    let ok = !name.is_empty()
        && name.len() <= 64
        && name.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
    if !ok {
        bail!("peer name '{name}': want 1-64 letters, digits, '-', '_' or '.'");
    }
    Ok(())
}

/// A file a setting names, relative to the directory of the file that names it; it must exist.
fn resolve(base: &Path, file: &Path, field: &str, source: &Path) -> Result<PathBuf> {
    let path = if file.is_absolute() { file.to_path_buf() } else { base.join(file) };
    if !path.is_file() {
        bail!("{}: {field} = '{}': no such file ({})", source.display(), file.display(), path.display());
    }
    Ok(path)
}

/// A secret (private key, passwords) must be readable by its owner only, as ssh insists.
pub fn check_owner_only(path: &Path, field: &str, source: &Path) -> Result<()> {
    use std::os::unix::fs::PermissionsExt;
    let mode = std::fs::metadata(path)
        .with_context(|| format!("{}: {field}: {}", source.display(), path.display()))?
        .permissions()
        .mode();
    if mode & 0o077 != 0 {
        bail!(
            "{}: {field} = '{}' is readable by others (mode {:o}): `chmod 600 {}`",
            source.display(),
            path.display(),
            mode & 0o777,
            path.display()
        );
    }
    Ok(())
}

impl BridgeSecurity {
    /// Read and check the bridge's security file.
    pub fn load(path: &Path) -> Result<BridgeSecurity> {
        let text = std::fs::read_to_string(path).with_context(|| format!("bridge config {}", path.display()))?;
        let raw: RawSecurity = toml::from_str(&text).map_err(|e| anyhow!("bridge config {}: {e}", path.display()))?;
        let base = path.parent().unwrap_or(Path::new("."));
        let tls = match raw.tls {
            Some(t) => {
                let private_key = resolve(base, &t.private_key, "tls.private_key", path)?;
                check_owner_only(&private_key, "tls.private_key", path)?;
                Some(TlsFiles {
                    ca: resolve(base, &t.ca, "tls.ca", path)?,
                    certificate: resolve(base, &t.certificate, "tls.certificate", path)?,
                    private_key,
                    mutual: t.mutual,
                })
            }
            None => None,
        };
        let passwords = match raw.passwords {
            Some(p) => {
                let p = resolve(base, &p, "passwords", path)?;
                check_owner_only(&p, "passwords", path)?;
                Some(p)
            }
            None => None,
        };
        let mut peers: Vec<Peer> = Vec::new();
        for (i, p) in raw.peer.into_iter().enumerate() {
            check_peer_name(&p.name).map_err(|e| anyhow!("{}: peer[{i}].name: {e}", path.display()))?;
            if peers.iter().any(|q| q.name == p.name) {
                bail!("{}: peer[{i}].name = '{}': named twice", path.display(), p.name);
            }
            if p.may.is_empty() {
                bail!("{}: peer[{i}] ('{}'): may = []: give \"read\", \"steer\" or both", path.display(), p.name);
            }
            let mut rights = p.may;
            rights.sort();
            rights.dedup();
            peers.push(Peer { name: p.name, rights });
        }
        if peers.is_empty() {
            bail!("{}: no [[peer]]: nobody could read or steer (add e.g. `[[peer]] name = \"laptop\" may = [\"read\", \"steer\"]`)", path.display());
        }
        if tls.as_ref().is_none_or(|t| !t.mutual) && passwords.is_none() {
            bail!("{}: peers have no way to prove who they are: set tls.mutual = true (client certificates) or `passwords = FILE`", path.display());
        }
        let d = CommandLimits::default();
        let c = raw.commands;
        let commands = CommandLimits {
            max_rate_hz: c.max_rate_hz.unwrap_or(d.max_rate_hz),
            max_bytes: c.max_bytes.unwrap_or(d.max_bytes),
            max_over_reach: c.max_over_reach.unwrap_or(d.max_over_reach),
        };
        if !(commands.max_rate_hz.is_finite() && commands.max_rate_hz > 0.0 && commands.max_rate_hz <= 1000.0) {
            bail!(
                "{}: commands.max_rate_hz = {}: outside the allowed range (0, 1000]",
                path.display(),
                commands.max_rate_hz
            );
        }
        if !(64..=65536).contains(&commands.max_bytes) {
            bail!(
                "{}: commands.max_bytes = {}: outside the allowed range [64, 65536]",
                path.display(),
                commands.max_bytes
            );
        }
        if !(commands.max_over_reach.is_finite() && (1.0..=10.0).contains(&commands.max_over_reach)) {
            bail!(
                "{}: commands.max_over_reach = {}: outside the allowed range [1, 10]",
                path.display(),
                commands.max_over_reach
            );
        }
        Ok(BridgeSecurity { source: path.to_path_buf(), tls, passwords, peers, commands })
    }

    /// How peers authenticate, in words (for the summary and the log).
    pub fn describe(&self) -> String {
        let mut ways = Vec::new();
        if self.tls.as_ref().is_some_and(|t| t.mutual) {
            ways.push("mutual TLS");
        } else if self.tls.is_some() {
            ways.push("TLS");
        }
        if self.passwords.is_some() {
            ways.push("user/password");
        }
        ways.join(" + ")
    }
}

/// A peer's identity (`quadvtc remote --identity DIR`): `DIR/identity.toml`, made by
/// `quadvtc bridge keys`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Identity {
    /// The peer's name: its command key's last part (and its certificate's common name or user).
    pub name: String,
    /// The CA that signed the bridge's certificate.
    pub ca: Option<PathBuf>,
    /// Client certificate and key (mutual TLS).
    pub certificate: Option<PathBuf>,
    pub private_key: Option<PathBuf>,
    /// User/password: the password is the file's first line.
    pub password_file: Option<PathBuf>,
}

/// A peer with no identity: on loopback or `--insecure` bridges only.
pub const ANONYMOUS: &str = "anonymous";

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawIdentity {
    name: String,
    ca: Option<PathBuf>,
    certificate: Option<PathBuf>,
    private_key: Option<PathBuf>,
    password_file: Option<PathBuf>,
}

/// The file name of an identity inside its directory.
pub const IDENTITY_FILE: &str = "identity.toml";

impl Identity {
    /// An identity from `path`: a directory holding `identity.toml`, or such a file.
    pub fn load(path: &Path) -> Result<Identity> {
        let file = if path.is_dir() { path.join(IDENTITY_FILE) } else { path.to_path_buf() };
        let text = std::fs::read_to_string(&file)
            .with_context(|| format!("identity {} (made by `quadvtc bridge keys`)", file.display()))?;
        let raw: RawIdentity = toml::from_str(&text).map_err(|e| anyhow!("identity {}: {e}", file.display()))?;
        check_peer_name(&raw.name).map_err(|e| anyhow!("{}: name: {e}", file.display()))?;
        let base = file.parent().unwrap_or(Path::new("."));
        let opt = |p: Option<PathBuf>, field: &str| p.map(|p| resolve(base, &p, field, &file)).transpose();
        let id = Identity {
            name: raw.name,
            ca: opt(raw.ca, "ca")?,
            certificate: opt(raw.certificate, "certificate")?,
            private_key: opt(raw.private_key, "private_key")?,
            password_file: opt(raw.password_file, "password_file")?,
        };
        if id.certificate.is_some() != id.private_key.is_some() {
            bail!("{}: certificate and private_key go together (mutual TLS)", file.display());
        }
        for (p, field) in [(&id.private_key, "private_key"), (&id.password_file, "password_file")] {
            if let Some(p) = p {
                check_owner_only(p, field, &file)?;
            }
        }
        if let Some(cert) = &id.certificate {
            let cn = common_name(cert)?;
            if cn != id.name {
                bail!(
                    "{}: name = '{}' but the certificate {} is made out to '{cn}'",
                    file.display(),
                    id.name,
                    cert.display()
                );
            }
        }
        Ok(id)
    }

    /// No identity at all.
    pub fn anonymous() -> Identity {
        Identity { name: ANONYMOUS.into(), ..Identity::default() }
    }

    /// The password, from its file's first line.
    fn password(&self) -> Result<Option<String>> {
        let Some(p) = &self.password_file else { return Ok(None) };
        let text = std::fs::read_to_string(p).with_context(|| format!("password file {}", p.display()))?;
        let line = text.lines().next().unwrap_or("").trim_end();
        if line.is_empty() {
            bail!("password file {}: empty", p.display());
        }
        Ok(Some(line.to_string()))
    }
}

/// The subject's common name of the (first) certificate in a PEM file.
pub fn common_name(pem_file: &Path) -> Result<String> {
    let bytes = std::fs::read(pem_file).with_context(|| format!("certificate {}", pem_file.display()))?;
    let (_, pem) = x509_parser::pem::parse_x509_pem(&bytes)
        .map_err(|e| anyhow!("certificate {}: not PEM: {e}", pem_file.display()))?;
    let cert = pem.parse_x509().map_err(|e| anyhow!("certificate {}: not X.509: {e}", pem_file.display()))?;
    let cn = cert.subject().iter_common_name().next().and_then(|cn| cn.as_str().ok()).map(str::to_string);
    cn.ok_or_else(|| anyhow!("certificate {}: no common name", pem_file.display()))
}

/// The transport of an endpoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transport {
    Tcp,
    /// TLS over TCP, for peers that speak only it. zenoh 1.10's TLS link reads and writes one
    /// rustls stream from two tasks at once (eclipse-zenoh/zenoh#2557), which can corrupt
    /// memory, so QUIC is what the docs and `bridge keys` name (docs/security.md).
    Tls,
    /// QUIC (TLS 1.3 inside, over UDP): the same certificates and zenoh settings as TLS, and
    /// each direction a stream of its own.
    Quic,
}

impl Transport {
    /// As endpoints and messages write it.
    pub fn name(self) -> &'static str {
        match self {
            Transport::Tcp => "TCP",
            Transport::Tls => "TLS",
            Transport::Quic => "QUIC",
        }
    }

    /// Encrypted and with certificates (TLS or QUIC).
    pub fn is_secured(self) -> bool {
        matches!(self, Transport::Tls | Transport::Quic)
    }
}

/// An endpoint as zenoh takes it (`tcp/127.0.0.1:7447`, `quic/0.0.0.0:7447`,
/// `tls/0.0.0.0:7447`), checked here so that a typo is named.
pub fn parse_endpoint(endpoint: &str) -> Result<(Transport, String, u16)> {
    let (transport, rest) = if let Some(rest) = endpoint.strip_prefix("tcp/") {
        (Transport::Tcp, rest)
    } else if let Some(rest) = endpoint.strip_prefix("tls/") {
        (Transport::Tls, rest)
    } else if let Some(rest) = endpoint.strip_prefix("quic/") {
        (Transport::Quic, rest)
    } else {
        bail!("endpoint '{endpoint}': only tcp/HOST:PORT, quic/HOST:PORT and tls/HOST:PORT are built in (e.g. tcp/127.0.0.1:7447)");
    };
    let (host, port) = rest
        .rsplit_once(':')
        .ok_or_else(|| anyhow!("endpoint '{endpoint}': no port (tcp/HOST:PORT or quic/HOST:PORT)"))?;
    let port = port
        .parse::<u16>()
        .map_err(|_| anyhow!("endpoint '{endpoint}': want tcp/HOST:PORT or quic/HOST:PORT with a port 0-65535"))?;
    if host.is_empty() {
        bail!("endpoint '{endpoint}': no host (tcp/HOST:PORT or quic/HOST:PORT)");
    }
    Ok((transport, host.trim_start_matches('[').trim_end_matches(']').to_string(), port))
}

/// Whether `host` names this host only (127.0.0.0/8, ::1, localhost).
pub fn is_loopback(host: &str) -> bool {
    host == "localhost" || host.parse::<std::net::IpAddr>().is_ok_and(|ip| ip.is_loopback())
}

/// How a bridge may listen on `endpoint`: plain TCP on loopback; anywhere else QUIC or TLS, with a
/// config whose peers prove who they are; or anything with `insecure`. The error says what to do.
pub fn check_listen(endpoint: &str, security: Option<&BridgeSecurity>, insecure: bool) -> Result<()> {
    let (transport, host, port) = parse_endpoint(endpoint)?;
    if insecure {
        return Ok(());
    }
    match (transport, security) {
        (Transport::Tcp, _) if is_loopback(&host) => Ok(()),
        (Transport::Tcp, _) => bail!(
            "--bridge {endpoint}: plain TCP on an address other hosts can reach lets anyone on the network read and steer the robot. \
             Listen on quic/{host}:{port} with --bridge-config FILE (make the keys and FILE with `quadvtc bridge keys --out DIR`; docs/security.md), \
             or keep tcp/127.0.0.1:{port}, or add --insecure on a network you trust"
        ),
        (_, None) => bail!("--bridge {endpoint}: {} needs the bridge's certificate and its peers: add --bridge-config FILE (made by `quadvtc bridge keys --out DIR`)", transport.name()),
        (_, Some(s)) if s.tls.is_none() => bail!("--bridge {endpoint}: {} has no [tls] section (its certificates serve QUIC and TLS alike)", s.source.display()),
        (_, Some(_)) => Ok(()),
    }
}

/// A peer's rights as zenoh access-control rules (default deny).
///
/// - Each listed peer is one subject (its certificate's common name, its user name), so that
///   zenoh decides each of its messages on one rule set and says so in one line, which
///   [`crate::denials`] counts. A peer not listed matches no subject and is denied everything.
/// - Every listed peer sees the bridge's command subscription, so that its puts reach the
///   bridge's ACL and a denied one is dropped and counted there.
/// - A `read` peer may subscribe to the four topics, and the bridge's puts on them go to it.
/// - A `steer` peer may put on its own command key, and only there.
pub fn access_control(security: &BridgeSecurity) -> serde_json::Value {
    use serde_json::json;
    let topics: Vec<String> = crate::TOPICS.iter().map(|t| crate::key("*", t)).collect();
    let commands_of = |name: &str| format!("quadvtc/*/{}/{name}", crate::COMMAND_TOPIC);
    let mut rules = vec![
        json!({"id": "see_commands", "messages": ["declare_subscriber"], "flows": ["egress"], "permission": "allow", "key_exprs": [commands_of("*")]}),
        json!({"id": "read_in", "messages": ["declare_subscriber"], "flows": ["ingress"], "permission": "allow", "key_exprs": topics}),
        json!({"id": "read_out", "messages": ["put"], "flows": ["egress"], "permission": "allow", "key_exprs": topics}),
    ];
    let (mut subjects, mut policies) = (Vec::new(), Vec::new());
    let mutual = security.tls.as_ref().is_some_and(|t| t.mutual);
    for (i, peer) in security.peers.iter().enumerate() {
        let subject = format!("peer{i}");
        let mut s = json!({"id": subject});
        if mutual {
            s["cert_common_names"] = json!([peer.name]);
        }
        if security.passwords.is_some() {
            s["usernames"] = json!([peer.name]);
        }
        subjects.push(s);
        let mut granted: Vec<String> = vec!["see_commands".into()];
        if peer.rights.contains(&Right::Read) {
            granted.extend(["read_in".into(), "read_out".into()]);
        }
        if peer.rights.contains(&Right::Steer) {
            let rule = format!("steer{i}");
            rules.push(json!({"id": rule, "messages": ["put"], "flows": ["ingress"], "permission": "allow", "key_exprs": [commands_of(&peer.name)]}));
            granted.push(rule);
        }
        policies.push(json!({"id": format!("policy{i}"), "rules": granted, "subjects": [subject]}));
    }
    json!({"enabled": true, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies})
}

/// The zenoh session of the bridge: a peer listening on `listen` (and connecting to `connect`),
/// with TLS, authentication and access control from `security` if given.
pub fn bridge_config(
    listen: &[String],
    connect: &[String],
    security: Option<&BridgeSecurity>,
) -> Result<zenoh::Config> {
    let mut config = base_config(listen, connect)?;
    if let Some(s) = security {
        if let Some(t) = &s.tls {
            set(&mut config, "transport/link/tls/root_ca_certificate", path_json(&t.ca))?;
            set(&mut config, "transport/link/tls/listen_certificate", path_json(&t.certificate))?;
            set(&mut config, "transport/link/tls/listen_private_key", path_json(&t.private_key))?;
            set(&mut config, "transport/link/tls/enable_mtls", t.mutual.to_string())?;
        }
        if let Some(p) = &s.passwords {
            set(&mut config, "transport/auth/usrpwd/dictionary_file", path_json(p))?;
        }
        set(&mut config, "access_control", access_control(s).to_string())?;
    }
    Ok(config)
}

/// The zenoh session of a peer connecting to a bridge at `endpoint` as `identity`.
pub fn peer_config(endpoint: &str, identity: &Identity) -> Result<zenoh::Config> {
    let mut config = base_config(&[], &[endpoint.to_string()])?;
    let (transport, ..) = parse_endpoint(endpoint)?;
    if transport.is_secured() {
        let ca = identity.ca.as_ref().ok_or_else(|| anyhow!("--connect {endpoint}: {} needs the CA that signed the bridge's certificate: give --identity DIR (made by `quadvtc bridge keys`)", transport.name()))?;
        set(&mut config, "transport/link/tls/root_ca_certificate", path_json(ca))?;
        if let (Some(c), Some(k)) = (&identity.certificate, &identity.private_key) {
            set(&mut config, "transport/link/tls/connect_certificate", path_json(c))?;
            set(&mut config, "transport/link/tls/connect_private_key", path_json(k))?;
            // zenoh sends a client certificate only with mTLS on at the connecting end too.
            set(&mut config, "transport/link/tls/enable_mtls", "true".into())?;
        }
    }
    if let Some(password) = identity.password()? {
        set(&mut config, "transport/auth/usrpwd/user", serde_json::to_string(&identity.name)?)?;
        set(&mut config, "transport/auth/usrpwd/password", serde_json::to_string(&password)?)?;
    }
    Ok(config)
}

fn path_json(p: &Path) -> String {
    serde_json::to_string(&p.to_string_lossy()).expect("strings serialise")
}

fn set(config: &mut zenoh::Config, key: &str, value: String) -> Result<()> {
    // The value is not echoed: it may be a password.
    config.insert_json5(key, &value).map_err(|e| anyhow!("zenoh config {key}: {e}"))
}

/// A zenoh peer, multicast scouting off: it finds others only through the endpoints given.
fn base_config(listen: &[String], connect: &[String]) -> Result<zenoh::Config> {
    for e in listen.iter().chain(connect) {
        parse_endpoint(e)?;
    }
    let mut config = zenoh::Config::default();
    let json = |v: &[String]| serde_json::to_string(v).expect("strings serialise");
    set(&mut config, "mode", "\"peer\"".into())?;
    set(&mut config, "scouting/multicast/enabled", "false".into())?;
    set(&mut config, "listen/endpoints", json(listen))?;
    set(&mut config, "connect/endpoints", json(connect))?;
    Ok(config)
}

#[cfg(test)]
mod tests;
