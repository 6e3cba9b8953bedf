//! Where one run's iceoryx2 world is: its root directory and shared-memory file prefix, and the
//! iceoryx2 configuration that puts a node there (so two stacks on one machine never see each
//! other's samples). The layer under [`crate::peers`] and [`crate::isolation`].

use anyhow::{anyhow, Result};
use iceoryx2::prelude::*;
use std::path::PathBuf;

/// Where a run's iceoryx2 files live: short, as iceoryx2 wants (< ~64 characters).
pub fn run_root(run_id: &str) -> PathBuf {
    PathBuf::from(format!("/tmp/quadvtc-iox2/{run_id}"))
}

/// The prefix of a run's shared-memory files in /dev/shm.
pub fn run_prefix(run_id: &str) -> String {
    format!("qv{run_id}_")
}

/// The iceoryx2 configuration of one run: its own root directory and file prefix, so that two
/// stacks on one machine never see each other's samples.
pub fn iceoryx_config(run_id: &str) -> Result<Config> {
    if run_id.is_empty() || run_id.len() > 24 || !run_id.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-') {
        return Err(anyhow!("run id '{run_id}' must be 1 to 24 characters of [A-Za-z0-9-]"));
    }
    let mut config = Config::default();
    let root = run_root(run_id);
    let root_text = format!("{}/", root.display());
    config
        .global
        .set_root_path(&Path::new(root_text.as_bytes()).map_err(|e| anyhow!("iceoryx2 root path {root_text}: {e:?}"))?);
    let prefix = run_prefix(run_id);
    config.global.prefix = FileName::new(prefix.as_bytes()).map_err(|e| anyhow!("iceoryx2 prefix {prefix}: {e:?}"))?;
    Ok(config)
}

/// The iceoryx2 configuration of a run's lockstep doorbells ([`crate::doorbell`]): a folder and
/// a file prefix of their own inside the run's (another service kind's files beside the run's
/// nodes would read as nodes of it), removed with the run's.
pub fn doorbell_config(run_id: &str) -> Result<Config> {
    let mut config = iceoryx_config(run_id)?;
    let root_text = format!("{}/doorbell/", run_root(run_id).display());
    config
        .global
        .set_root_path(&Path::new(root_text.as_bytes()).map_err(|e| anyhow!("iceoryx2 root path {root_text}: {e:?}"))?);
    let prefix = format!("{}d", run_prefix(run_id));
    config.global.prefix = FileName::new(prefix.as_bytes()).map_err(|e| anyhow!("iceoryx2 prefix {prefix}: {e:?}"))?;
    Ok(config)
}
