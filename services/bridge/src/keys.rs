//! `quadvtc bridge keys`: a CA, the bridge's certificate and each peer's identity, with rcgen
//! (ECDSA P-256 keys, on ring), every file owner-only.
//!
//! ```text
//! DIR/ca.pem, DIR/ca.key          the CA: keep ca.key off the robot (it signs new peers)
//! DIR/bridge/                     copy to the robot: bridge.toml, ca.pem, cert.pem, key.pem
//!                                 (and passwords, with --auth password)
//! DIR/<peer>/                     copy to that peer: identity.toml, ca.pem, and cert.pem +
//!                                 key.pem (mutual TLS) or password (--auth password)
//! ```

use crate::security::{check_peer_name, Right, IDENTITY_FILE};
use anyhow::{anyhow, bail, Context, Result};
use rcgen::{
    BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer, KeyPair, KeyUsagePurpose,
};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

/// How peers prove who they are.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Auth {
    /// Each peer has a certificate signed by the CA (mutual TLS).
    Mtls,
    /// TLS for the bridge only; each peer has a password (zenoh's user/password).
    Password,
}

/// What to make.
#[derive(Debug, Clone)]
pub struct KeysRequest {
    pub out: PathBuf,
    /// Peer names and rights.
    pub peers: Vec<(String, Vec<Right>)>,
    /// Names and addresses peers reach the bridge by (its certificate's subject alternative
    /// names), beyond localhost and 127.0.0.1.
    pub hosts: Vec<String>,
    pub auth: Auth,
    /// Days the certificates are valid.
    pub days: u32,
}

/// `NAME` or `NAME:read`, `NAME:steer`, `NAME:read+steer` (the default: both).
pub fn parse_peer(text: &str) -> Result<(String, Vec<Right>)> {
    let (name, rights) = text.split_once(':').unwrap_or((text, "read+steer"));
    check_peer_name(name)?;
    let rights = rights
        .split('+')
        .map(|r| match r {
            "read" => Ok(Right::Read),
            "steer" => Ok(Right::Steer),
            other => Err(anyhow!("peer '{text}': right '{other}' is not read or steer")),
        })
        .collect::<Result<Vec<_>>>()?;
    Ok((name.to_string(), rights))
}

/// A new file, owner-only, never over an existing one.
fn write_secret(path: &Path, text: &str) -> Result<()> {
    use std::os::unix::fs::OpenOptionsExt;
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(path)
        .with_context(|| format!("cannot create {}", path.display()))?;
    f.write_all(text.as_bytes()).with_context(|| format!("cannot write {}", path.display()))
}

fn make_dir(path: &Path) -> Result<()> {
    use std::os::unix::fs::DirBuilderExt;
    std::fs::DirBuilder::new()
        .recursive(true)
        .mode(0o700)
        .create(path)
        .with_context(|| format!("cannot create {}", path.display()))
}

/// A password from the OS's random source: 32 hex digits (128 bits).
fn new_password() -> Result<String> {
    let mut bytes = [0u8; 16];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut bytes))
        .context("cannot read /dev/urandom")?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

fn params(common_name: &str, sans: Vec<String>, days: u32) -> Result<CertificateParams> {
    let mut p = CertificateParams::new(sans).map_err(|e| anyhow!("certificate for {common_name}: {e}"))?;
    p.distinguished_name.push(DnType::CommonName, common_name);
    let now = time::OffsetDateTime::now_utc();
    p.not_before = now - time::Duration::hours(1);
    p.not_after = now + time::Duration::days(days as i64);
    Ok(p)
}

/// What was made: the directories, for the user to be told where to copy them.
#[derive(Debug)]
pub struct KeysMade {
    pub bridge_dir: PathBuf,
    pub peer_dirs: Vec<PathBuf>,
}

/// Make the CA, the bridge's files and each peer's identity under `request.out`, which must be
/// empty or absent (no key is ever overwritten).
pub fn make_keys(request: &KeysRequest) -> Result<KeysMade> {
    let out = &request.out;
    if out.exists() && std::fs::read_dir(out).with_context(|| format!("--out {}", out.display()))?.next().is_some() {
        bail!("--out {}: not empty; keys are never overwritten (choose a new directory)", out.display());
    }
    if request.peers.is_empty() {
        bail!("no --peer: name at least one (e.g. --peer laptop)");
    }
    for (i, (name, _)) in request.peers.iter().enumerate() {
        if name == "bridge" {
            bail!("--peer bridge: the name is the bridge's own directory; choose another");
        }
        if request.peers[..i].iter().any(|(n, _)| n == name) {
            bail!("--peer {name}: named twice");
        }
    }
    if !(1..=3650).contains(&request.days) {
        bail!("--days {}: outside the allowed range [1, 3650]", request.days);
    }
    make_dir(out)?;
    let ca_key = KeyPair::generate().map_err(|e| anyhow!("CA key: {e}"))?;
    let mut ca_params = params("quadvtc bridge CA", Vec::new(), request.days)?;
    ca_params.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    ca_params.key_usages =
        vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign, KeyUsagePurpose::DigitalSignature];
    let ca_cert = ca_params.self_signed(&ca_key).map_err(|e| anyhow!("CA certificate: {e}"))?;
    let ca_pem = ca_cert.pem();
    write_secret(&out.join("ca.pem"), &ca_pem)?;
    write_secret(&out.join("ca.key"), &ca_key.serialize_pem())?;
    let issuer = Issuer::new(ca_params, ca_key);

    // The bridge.
    let bridge_dir = out.join("bridge");
    make_dir(&bridge_dir)?;
    let mut sans = vec!["localhost".to_string(), "127.0.0.1".to_string(), "::1".to_string()];
    for h in &request.hosts {
        if !sans.contains(h) {
            sans.push(h.clone());
        }
    }
    let key = KeyPair::generate().map_err(|e| anyhow!("bridge key: {e}"))?;
    let mut p = params("quadvtc-bridge", sans.clone(), request.days)?;
    p.extended_key_usages = vec![ExtendedKeyUsagePurpose::ServerAuth];
    let cert = p.signed_by(&key, &issuer).map_err(|e| anyhow!("bridge certificate: {e}"))?;
    write_secret(&bridge_dir.join("ca.pem"), &ca_pem)?;
    write_secret(&bridge_dir.join("cert.pem"), &cert.pem())?;
    write_secret(&bridge_dir.join("key.pem"), &key.serialize_pem())?;

    let mutual = request.auth == Auth::Mtls;
    let mut passwords = String::new();
    let mut peer_dirs = Vec::new();
    let mut peers_toml = String::new();
    for (name, rights) in &request.peers {
        let dir = out.join(name);
        make_dir(&dir)?;
        write_secret(&dir.join("ca.pem"), &ca_pem)?;
        let mut identity = format!("# The identity of peer '{name}' to a quadvtc bridge (`quadvtc bridge keys`): copy this directory to that host only.\nname = \"{name}\"\nca = \"ca.pem\"\n");
        if mutual {
            let key = KeyPair::generate().map_err(|e| anyhow!("key of {name}: {e}"))?;
            let mut p = params(name, Vec::new(), request.days)?;
            p.extended_key_usages = vec![ExtendedKeyUsagePurpose::ClientAuth];
            let cert = p.signed_by(&key, &issuer).map_err(|e| anyhow!("certificate of {name}: {e}"))?;
            write_secret(&dir.join("cert.pem"), &cert.pem())?;
            write_secret(&dir.join("key.pem"), &key.serialize_pem())?;
            identity.push_str("certificate = \"cert.pem\"\nprivate_key = \"key.pem\"\n");
        } else {
            let password = new_password()?;
            write_secret(&dir.join("password"), &format!("{password}\n"))?;
            passwords.push_str(&format!("{name}:{password}\n"));
            identity.push_str("password_file = \"password\"\n");
        }
        write_secret(&dir.join(IDENTITY_FILE), &identity)?;
        let may: Vec<String> = rights.iter().map(|r| format!("\"{}\"", r.name())).collect();
        peers_toml.push_str(&format!("\n[[peer]]\nname = \"{name}\"\nmay = [{}]\n", may.join(", ")));
        peer_dirs.push(dir);
    }
    if !mutual {
        write_secret(&bridge_dir.join("passwords"), &passwords)?;
    }
    let d = crate::security::CommandLimits::default();
    let config = format!(
        "# The bridge's security (`quadvtc bridge keys`; docs/security.md). Use it with\n\
         # `quadvtc run --clock realtime --bridge quic/0.0.0.0:7447 --bridge-config {}`.\n\
         # Its certificate is valid for: {}; for {} days.\n{}\n\
         [tls]\nca = \"ca.pem\"\ncertificate = \"cert.pem\"\nprivate_key = \"key.pem\"\n\
         # Peers show a certificate signed by ca.pem.\nmutual = {mutual}\n\
         {peers_toml}\n\
         # Velocity commands from the network: at most so many a second per peer, so many bytes,\n\
         # and steps at most so many times what the legs reach (the planner clamps below that).\n\
         [commands]\nmax_rate_hz = {}\nmax_bytes = {}\nmax_over_reach = {}\n",
        bridge_dir.join("bridge.toml").display(),
        sans.join(", "),
        request.days,
        if mutual {
            String::new()
        } else {
            "\n# zenoh's user/password dictionary (user:password a line).\npasswords = \"passwords\"\n".to_string()
        },
        d.max_rate_hz,
        d.max_bytes,
        d.max_over_reach,
    );
    write_secret(&bridge_dir.join("bridge.toml"), &config)?;
    Ok(KeysMade { bridge_dir, peer_dirs })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::security::{BridgeSecurity, Identity};
    use std::os::unix::fs::PermissionsExt;

    #[test]
    fn keys_load_back_as_a_bridge_config_and_identities_and_are_owner_only() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("keys");
        let peers = vec![parse_peer("laptop").unwrap(), parse_peer("dash:read").unwrap()];
        let made = make_keys(&KeysRequest {
            out: out.clone(),
            peers,
            hosts: vec!["robot.local".into(), "10.0.0.7".into()],
            auth: Auth::Mtls,
            days: 30,
        })
        .unwrap();
        let s = BridgeSecurity::load(&made.bridge_dir.join("bridge.toml")).unwrap();
        assert_eq!(s.peers.len(), 2);
        assert_eq!(s.peers[1].rights, vec![Right::Read]);
        assert!(s.tls.as_ref().unwrap().mutual && s.passwords.is_none());
        let laptop = Identity::load(&made.peer_dirs[0]).unwrap();
        assert_eq!(laptop.name, "laptop");
        assert_eq!(crate::security::common_name(laptop.certificate.as_ref().unwrap()).unwrap(), "laptop");
        for entry in walk(&out) {
            let mode = std::fs::metadata(&entry).unwrap().permissions().mode() & 0o777;
            assert!(mode == 0o600 || mode == 0o700, "{} has mode {mode:o}", entry.display());
        }
        let again = make_keys(&KeysRequest {
            out: out.clone(),
            peers: vec![parse_peer("x").unwrap()],
            hosts: vec![],
            auth: Auth::Mtls,
            days: 30,
        });
        assert!(again.unwrap_err().to_string().contains("not empty"));
    }

    #[test]
    fn password_mode_writes_a_dictionary_and_one_password_per_peer() {
        let dir = tempfile::tempdir().unwrap();
        let made = make_keys(&KeysRequest {
            out: dir.path().join("k"),
            peers: vec![parse_peer("a").unwrap(), parse_peer("b:steer").unwrap()],
            hosts: vec![],
            auth: Auth::Password,
            days: 30,
        })
        .unwrap();
        let s = BridgeSecurity::load(&made.bridge_dir.join("bridge.toml")).unwrap();
        assert!(!s.tls.as_ref().unwrap().mutual);
        let dictionary = std::fs::read_to_string(s.passwords.unwrap()).unwrap();
        let a = std::fs::read_to_string(made.peer_dirs[0].join("password")).unwrap();
        assert_eq!(a.trim().len(), 32);
        assert!(dictionary.lines().any(|l| l == format!("a:{}", a.trim())));
        assert_eq!(dictionary.lines().count(), 2);
        assert!(Identity::load(&made.peer_dirs[1]).unwrap().password_file.is_some());
    }

    #[test]
    fn bad_peers_are_named() {
        assert!(parse_peer("laptop:drive").unwrap_err().to_string().contains("right 'drive'"));
        assert!(parse_peer("lap top").unwrap_err().to_string().contains("peer name"));
        assert_eq!(parse_peer("x:read+steer").unwrap().1, vec![Right::Read, Right::Steer]);
    }

    fn walk(dir: &Path) -> Vec<PathBuf> {
        let mut all = vec![dir.to_path_buf()];
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                all.extend(walk(&p));
            } else {
                all.push(p);
            }
        }
        all
    }
}
