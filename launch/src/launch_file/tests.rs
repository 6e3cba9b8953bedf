use super::*;
use proptest::prelude::*;

fn shipped() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("trot.toml")).unwrap()
}

fn junk() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("nan".to_string()),
        Just("-1".to_string()),
        Just("1e999".to_string()),
        Just("\"on-failure\"".to_string()),
        Just("\"sometimes\"".to_string()),
        Just("[]".to_string()),
        Just("true".to_string()),
        any::<i64>().prop_map(|v| v.to_string()),
        "[ -~]{0,10}",
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    /// One value of the shipped launch file replaced, or an extra key added to a process:
    /// loaded, or refused with the file's name — never a panic.
    #[test]
    fn a_mutated_launch_file_is_loaded_or_refused_by_name(pick in any::<prop::sample::Index>(), value in junk(), extra in prop::option::of("(restart|max_restarts|fifo_priority|nice|critical|cpus|colour)")) {
        let text = shipped();
        let lines: Vec<&str> = text.lines().collect();
        let assignments: Vec<usize> = (0..lines.len()).filter(|&i| lines[i].contains(" = ") && !lines[i].starts_with('#')).collect();
        let i = assignments[pick.index(assignments.len())];
        let key = lines[i].split(" = ").next().unwrap().to_string();
        let mut out: Vec<String> = lines.iter().enumerate().map(|(j, l)| if j == i { format!("{key} = {value}") } else { l.to_string() }).collect();
        if let Some(extra) = extra {
            let at = out.iter().rposition(|l| l.starts_with("name = ")).unwrap();
            out.insert(at + 1, format!("{extra} = {value}"));
        }
        let dir = std::env::temp_dir().join(format!("quadvtc-launch-prop-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("mutated.toml");
        std::fs::write(&path, out.join("\n")).unwrap();
        match load_launch_file(&path) {
            Ok(l) => {
                prop_assert!(l.peer_timeout_s.is_finite() && l.peer_timeout_s > 0.0);
                prop_assert!(l.process.iter().all(|p| p.fifo_priority <= 99 && (-20..=19).contains(&p.nice)));
                prop_assert!(l.process.iter().all(|p| p.cpus.iter().all(|c| launcher_cpus().contains(c))));
            }
            Err(e) => prop_assert!(e.to_string().contains("mutated.toml"), "{e}"),
        }
    }
}

#[test]
fn cpu_lists_are_printed_as_ranges() {
    assert_eq!(cpu_list(&[0, 1, 2, 5, 7, 8]), "0-2,5,7-8");
    assert_eq!(cpu_list(&[3]), "3");
    assert_eq!(cpu_list(&[]), "none");
}

#[test]
fn cpus_must_be_the_launchers_and_named_once() {
    assert!(check_cpus(&[], &[0, 1]).is_ok());
    assert!(check_cpus(&[1, 0], &[0, 1]).is_ok());
    let e = check_cpus(&[0, 2], &[0, 1]).unwrap_err().to_string();
    assert_eq!(e, "CPU 2 is not one this launcher may run on (0-1); pick from those or leave `cpus` out");
    assert_eq!(check_cpus(&[1, 1], &[0, 1]).unwrap_err().to_string(), "CPU 1 is named twice");
}

#[test]
fn a_process_on_a_cpu_the_machine_lacks_is_refused_by_file_process_and_field() {
    let text = shipped().replace("nice = 10\ncpus = [1]", "nice = 10\ncpus = [4096]");
    assert!(text.contains("cpus = [4096]"));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("far.toml");
    std::fs::write(&path, text).unwrap();
    let e = load_launch_file(&path).unwrap_err().to_string();
    assert!(
        e.starts_with(&format!(
            "{}: process 'viewer', field `cpus`: CPU 4096 is not one this launcher may run on",
            path.display()
        )),
        "{e}"
    );
}

#[test]
fn the_shipped_layout_puts_the_chain_on_one_cpu_and_the_viewer_on_another() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("trot.toml");
    std::fs::write(&path, shipped()).unwrap();
    assert_eq!(
        placement(&load_launch_file(&path).unwrap()),
        "physics, estimator, planner, controller on CPU 0; viewer on CPU 1"
    );
}

#[test]
fn a_bad_clock_controller_viewer_or_role_names_the_file_the_field_and_the_allowed_values() {
    let dir = tempfile::tempdir().unwrap();
    for (from, to, field, allowed) in [
        ("clock = \"lockstep\"", "clock = \"fast\"", "clock", "lockstep, realtime"),
        ("controller = \"vtc\"", "controller = \"pid\"", "controller", "vtc, olc"),
        ("name = \"viewer\"", "name = \"imu\"", "name", "physics, estimator, planner, controller, viewer"),
        ("viewer = \"save\"", "viewer = \"connect=\"", "viewer", "save, spawn, connect=URL, none"),
    ] {
        let text = shipped().replacen(from, to, 1);
        assert!(text.contains(to), "{to}");
        let path = dir.path().join("bad.toml");
        std::fs::write(&path, text).unwrap();
        let e = load_launch_file(&path).unwrap_err().to_string();
        assert!(
            e.starts_with(&path.display().to_string()) && e.contains(&format!("`{to}`")) && e.contains(allowed),
            "{field}: {e}"
        );
    }
}
