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
