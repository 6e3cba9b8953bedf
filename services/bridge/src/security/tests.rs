use super::*;

fn write(dir: &Path, name: &str, text: &str, mode: u32) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(mode)).unwrap();
    p
}

#[test]
fn listening_beyond_loopback_needs_quic_or_tls_with_peers_that_prove_who_they_are() {
    assert!(check_listen("tcp/127.0.0.1:7447", None, false).is_ok());
    assert!(check_listen("tcp/localhost:7447", None, false).is_ok());
    assert!(check_listen("tcp/[::1]:7447", None, false).is_ok());
    let e = check_listen("tcp/0.0.0.0:7447", None, false).unwrap_err().to_string();
    assert!(e.contains("quic/0.0.0.0:7447") && e.contains("quadvtc bridge keys") && e.contains("--insecure"), "{e}");
    assert!(check_listen("tcp/0.0.0.0:7447", None, true).is_ok());
    assert!(check_listen("tls/0.0.0.0:7447", None, false).unwrap_err().to_string().contains("--bridge-config"));
    assert!(check_listen("quic/0.0.0.0:7447", None, false).unwrap_err().to_string().contains("QUIC needs"));
    assert!(check_listen("udp/0.0.0.0:7447", None, true)
        .unwrap_err()
        .to_string()
        .contains("only tcp/HOST:PORT, quic/HOST:PORT and tls/HOST:PORT"));
    assert!(parse_endpoint("tcp/127.0.0.1").unwrap_err().to_string().contains("no port"));
    assert!(parse_endpoint("tcp/127.0.0.1:99999").is_err());
}

#[test]
fn a_config_is_checked_and_names_the_field_at_fault() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "ca.pem", "x", 0o644);
    write(d, "cert.pem", "x", 0o644);
    write(d, "key.pem", "x", 0o600);
    let ok = "[tls]\nca = \"ca.pem\"\ncertificate = \"cert.pem\"\nprivate_key = \"key.pem\"\n[[peer]]\nname = \"laptop\"\nmay = [\"steer\", \"read\"]\n";
    let s = BridgeSecurity::load(&write(d, "ok.toml", ok, 0o644)).unwrap();
    assert_eq!(s.peers, vec![Peer { name: "laptop".into(), rights: vec![Right::Read, Right::Steer] }]);
    assert!(s.tls.as_ref().unwrap().mutual && s.tls.as_ref().unwrap().private_key == d.join("key.pem"));
    assert_eq!(s.commands, CommandLimits::default());
    let err = |name: &str, text: &str| BridgeSecurity::load(&write(d, name, text, 0o644)).unwrap_err().to_string();
    assert!(err("a.toml", &ok.replace("key.pem", "nokey.pem")).contains("tls.private_key = 'nokey.pem': no such file"));
    write(d, "open.pem", "x", 0o644);
    assert!(err("b.toml", &ok.replace("key.pem", "open.pem")).contains("readable by others (mode 644)"));
    assert!(err("c.toml", &ok.replace("laptop", "lap/top")).contains("peer[0].name"));
    assert!(err("d.toml", &ok.replace("[\"steer\", \"read\"]", "[\"drive\"]")).contains("unknown variant"));
    assert!(err("e.toml", &ok.replace("[\"steer\", \"read\"]", "[]")).contains("may = []"));
    assert!(err("f.toml", &format!("{ok}[[peer]]\nname = \"laptop\"\nmay = [\"read\"]\n")).contains("named twice"));
    assert!(err("g.toml", &ok.replace("[tls]", "[tls]\nmutual = false")).contains("no way to prove who they are"));
    assert!(err("h.toml", &format!("{ok}[commands]\nmax_rate_hz = 0\n")).contains("commands.max_rate_hz = 0"));
    assert!(err("i.toml", &format!("{ok}colour = 1\n")).contains("unknown field"));
    assert!(err("j.toml", "[tls]\nca = \"ca.pem\"\ncertificate = \"cert.pem\"\nprivate_key = \"key.pem\"\n")
        .contains("no [[peer]]"));
}

#[test]
fn rights_become_rules_a_read_peer_gets_no_steer_rule() {
    let s = BridgeSecurity {
        source: "b.toml".into(),
        tls: Some(TlsFiles { ca: "ca".into(), certificate: "c".into(), private_key: "k".into(), mutual: true }),
        passwords: None,
        peers: vec![
            Peer { name: "laptop".into(), rights: vec![Right::Read, Right::Steer] },
            Peer { name: "dash".into(), rights: vec![Right::Read] },
        ],
        commands: CommandLimits::default(),
    };
    let acl = access_control(&s);
    assert_eq!(acl["default_permission"], "deny");
    let policy = |i: usize| {
        acl["policies"][i]["rules"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r.as_str().unwrap().to_string())
            .collect::<Vec<_>>()
    };
    assert_eq!(policy(0), ["see_commands", "read_in", "read_out", "steer0"]);
    assert_eq!(policy(1), ["see_commands", "read_in", "read_out"]);
    assert_eq!(acl["subjects"][0]["cert_common_names"][0], "laptop");
    assert!(acl["subjects"][0].get("usernames").is_none());
    let steer0 = acl["rules"].as_array().unwrap().iter().find(|r| r["id"] == "steer0").unwrap();
    assert_eq!(steer0["key_exprs"][0], "quadvtc/*/velocity_command/laptop");
    // zenoh takes it.
    assert!(bridge_config(&["tls/127.0.0.1:0".into()], &[], Some(&s)).is_ok());
}
