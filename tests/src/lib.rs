//! Helpers for quadvtc's end-to-end tests: where the built binaries and the shipped assets are.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The repository root.
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("tests/ sits in the repository").to_path_buf()
}

/// A file shipped in the repository, e.g. `assets/quadvtc.urdf`.
pub fn repo_file(relative: &str) -> PathBuf {
    repo_root().join(relative)
}

/// A binary of the workspace, built by the same `cargo` profile as this test
/// (`target/<profile>/NAME`, found next to the running test executable).
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("the test knows its own path");
    // target/<profile>/deps/<test>-<hash> -> target/<profile>/<name>
    let profile_dir = exe.parent().and_then(Path::parent).expect("test executable lives in target/<profile>/deps");
    let path = profile_dir.join(name);
    assert!(
        path.exists(),
        "{} is not built; run the README's test command, which builds every binary first \
         (cargo build --release --workspace && cargo test --release --workspace)",
        path.display()
    );
    path
}

/// Run the `quadvtc` CLI with `args` from the repository root.
pub fn quadvtc(args: &[&str]) -> Output {
    Command::new(bin("quadvtc")).args(args).current_dir(repo_root()).output().expect("quadvtc starts")
}

/// A fresh empty directory under the system temp dir, unique to this test run.
pub fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("quadvtc-test-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

pub mod rrd;

/// Write `dir/launch.toml`: the shipped launch file's stack (the repository's config, the five
/// processes) with `top` added to its top-level settings and `per_process[name]` lines added to
/// that process's table. Returns its path.
pub fn launch_file(dir: &Path, top: &str, per_process: &[(&str, &str)]) -> PathBuf {
    let mut text = format!(
        "config = \"{}\"\nclock = \"realtime\"\ncontroller = \"vtc\"\npeer_timeout_s = 10.0\nready_timeout_s = 20.0\n{top}\n",
        repo_file("assets/quadvtc.toml").display()
    );
    for (name, critical) in [("physics", true), ("estimator", true), ("planner", true), ("controller", true), ("viewer", false)] {
        text += &format!("\n[[process]]\nname = \"{name}\"\nbinary = \"quadvtc-{name}\"\ncritical = {critical}\n");
        for (_, lines) in per_process.iter().filter(|(n, _)| *n == name) {
            text += lines;
            text += "\n";
        }
    }
    let path = dir.join("launch.toml");
    std::fs::write(&path, text).expect("launch file");
    path
}

/// The pid of a running process whose command line contains both `binary` and `marker`.
pub fn pid_of(binary: &str, marker: &str) -> Option<i32> {
    std::fs::read_dir("/proc").ok()?.flatten().find_map(|entry| {
        let pid = entry.file_name().to_string_lossy().parse::<i32>().ok()?;
        let cmdline = String::from_utf8_lossy(&std::fs::read(entry.path().join("cmdline")).ok()?).replace('\0', " ");
        (cmdline.contains(binary) && cmdline.contains(marker)).then_some(pid)
    })
}

/// Wait up to `timeout` for a process matching `binary` and `marker` (see [`pid_of`]).
pub fn wait_for_pid(binary: &str, marker: &str, timeout: std::time::Duration) -> i32 {
    let start = std::time::Instant::now();
    loop {
        if let Some(pid) = pid_of(binary, marker) {
            return pid;
        }
        assert!(start.elapsed() < timeout, "no {binary} process for {marker} within {timeout:?}");
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
}

/// Real-time runs in one test binary take turns: on 2 cores, several real-time stacks at once
/// (the test harness runs tests in parallel) miss deadlines that one alone would not.
/// Hold the guard for the whole run.
pub fn realtime_slot() -> std::sync::MutexGuard<'static, ()> {
    static SLOT: std::sync::Mutex<()> = std::sync::Mutex::new(());
    SLOT.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}
