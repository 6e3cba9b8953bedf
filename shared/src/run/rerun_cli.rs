//! The rerun command line (`rerun`, installed by `scripts/install-rerun-cli.sh`), for checking
//! the recordings the viewer writes: `rerun rrd verify` of the same release as the SDK (0.36.3)
//! reads a whole file, its footer included (a stream that was never closed leaves none).

use std::path::{Path, PathBuf};

/// The release the viewer's SDK is.
pub const VERSION: &str = "0.36.3";

/// `rerun rrd verify PATH`: `Ok` if the file verifies; else what is wrong, or that the CLI of
/// the right release is missing.
pub fn verify(path: &Path) -> Result<(), String> {
    let scratch = std::env::temp_dir().join("quadvtc-rerun-cli");
    // CI=1 and the XDG folders keep the CLI from writing analytics files into the home directory.
    let rerun = |args: &[&std::ffi::OsStr]| {
        std::process::Command::new("rerun")
            .args(args)
            .env("CI", "1")
            .env("XDG_CONFIG_HOME", &scratch)
            .env("XDG_DATA_HOME", &scratch)
            .output()
    };
    let version = rerun(&["--version".as_ref()])
        .map_err(|e| format!("the rerun CLI is not installed ({e}); run scripts/install-rerun-cli.sh"))?;
    let version = String::from_utf8_lossy(&version.stdout).into_owned();
    if !version.contains(&format!("rerun-cli {VERSION}")) {
        return Err(format!(
            "rerun CLI {VERSION} needed, found '{}'; run scripts/install-rerun-cli.sh",
            version.trim()
        ));
    }
    let out =
        rerun(&["rrd".as_ref(), "verify".as_ref(), path.as_os_str()]).map_err(|e| format!("rerun rrd verify: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "rerun rrd verify {}: {}{}",
            path.display(),
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
        .trim()
        .to_string())
    }
}

/// The recording files of a run directory (`run.rrd`, `run-2.rrd`, ...), in order.
pub fn recording_files(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<(u32, PathBuf)> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter_map(|p| {
            let name = p.file_name()?.to_str()?.to_string();
            let n = match name.strip_prefix("run").and_then(|r| r.strip_suffix(".rrd"))? {
                "" => 1,
                rest => rest.strip_prefix('-')?.parse().ok()?,
            };
            Some((n, p))
        })
        .collect();
    files.sort();
    files.into_iter().map(|(_, p)| p).collect()
}
