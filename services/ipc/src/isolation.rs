//! A run's own iceoryx2 world: its root directory and shared-memory prefix (two stacks on one
//! machine never see each other's samples), the launcher's claim on it, and removing what a run
//! left behind.

use crate::peers::{alive_node_names, remove_dead_nodes};
pub use crate::run_space::{iceoryx_config, run_prefix, run_root};
use crate::stop_signals::watch_stop_signals;
use crate::Ipc;
use anyhow::{anyhow, Context, Result};
use iceoryx2::prelude::*;
use std::path::PathBuf;
use std::time::Duration;

/// Remove every iceoryx2 file of the run (its root directory and its /dev/shm segments);
/// returns how many remained to be removed.
pub fn remove_run_resources(run_id: &str) -> usize {
    let mut removed = 0;
    let root = run_root(run_id);
    if root.exists() {
        removed += count_files(&root);
        let _ = std::fs::remove_dir_all(&root);
    }
    let prefix = run_prefix(run_id);
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for entry in entries.flatten() {
            if entry.file_name().to_string_lossy().starts_with(&prefix) {
                removed += 1;
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
    // The launcher's claim on the run goes with it (not counted: it is not iceoryx2's).
    let _ = std::fs::remove_file(run_owner_file(run_id));
    let _ = std::fs::remove_file(run_dir_file(run_id));
    removed
}

fn count_files(dir: &std::path::Path) -> usize {
    std::fs::read_dir(dir)
        .map(|entries| entries.flatten().map(|e| if e.path().is_dir() { count_files(&e.path()) } else { 1 }).sum())
        .unwrap_or(0)
}

fn list_files(dir: &std::path::Path, out: &mut Vec<String>) {
    for entry in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        if entry.path().is_dir() {
            list_files(&entry.path(), out);
        } else {
            out.push(entry.path().display().to_string());
        }
    }
}

/// Every iceoryx2 file of the run still present (for tests and the summary).
pub fn run_resources_left(run_id: &str) -> Vec<String> {
    let mut left = Vec::new();
    let root = run_root(run_id);
    list_files(&root, &mut left);
    if root.exists() && left.is_empty() {
        left.push(root.display().to_string());
    }
    let prefix = run_prefix(run_id);
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            if name.starts_with(&prefix) {
                left.push(format!("/dev/shm/{name}"));
            }
        }
    }
    left
}

/// This process's node in the run.
pub fn open_node(run_id: &str, name: &str) -> Result<Node<Ipc>> {
    watch_stop_signals();
    let config = iceoryx_config(run_id)?;
    let node_name = NodeName::new(name).map_err(|e| anyhow!("node name {name}: {e:?}"))?;
    NodeBuilder::new()
        .name(&node_name)
        .config(&config)
        .create::<Ipc>()
        .map_err(|e| anyhow!("cannot create the iceoryx2 node '{name}' of run {run_id}: {e:?}"))
}

/// The file in which a launcher claims its run: its pid, so that a later launcher can tell a
/// run whose launcher died from one still going.
pub fn run_owner_file(run_id: &str) -> PathBuf {
    PathBuf::from(format!("/tmp/quadvtc-iox2/{run_id}.owner"))
}

fn run_dir_file(run_id: &str) -> PathBuf {
    PathBuf::from(format!("/tmp/quadvtc-iox2/{run_id}.dir"))
}

/// Note where a claimed run writes its files, for tools that join it (`quadvtc teleop`).
pub fn record_run_dir(run_id: &str, dir: &std::path::Path) -> Result<()> {
    let path = run_dir_file(run_id);
    std::fs::write(&path, dir.display().to_string()).with_context(|| format!("cannot write {}", path.display()))
}

/// Where a run writes its files, if its launcher said so.
pub fn run_dir_of(run_id: &str) -> Option<PathBuf> {
    std::fs::read_to_string(run_dir_file(run_id)).ok().map(PathBuf::from)
}

/// Claim a run for this process (see [`run_owner_file`]).
///
/// The run's iceoryx2 root is created here, owner-only (0700), before any node: nothing of the
/// run is reachable by another user. The shared parent is world-writable with the sticky bit,
/// like /tmp, so that every user's runs can live in it.
pub fn claim_run(run_id: &str) -> Result<()> {
    use std::os::unix::fs::{DirBuilderExt, PermissionsExt};
    let parent = std::path::Path::new("/tmp/quadvtc-iox2");
    if !parent.exists() {
        std::fs::DirBuilder::new().recursive(true).create(parent).context("cannot create /tmp/quadvtc-iox2")?;
        let _ = std::fs::set_permissions(parent, std::fs::Permissions::from_mode(0o1777));
    }
    let root = run_root(run_id);
    std::fs::DirBuilder::new()
        .mode(0o700)
        .create(&root)
        .with_context(|| format!("cannot create the run's iceoryx2 root {}", root.display()))?;
    std::fs::set_permissions(&root, std::fs::Permissions::from_mode(0o700))
        .with_context(|| format!("cannot make {} owner-only", root.display()))?;
    let path = run_owner_file(run_id);
    std::fs::write(&path, std::process::id().to_string())
        .with_context(|| format!("cannot write {}", path.display()))?;
    // iceoryx2 makes its global management segment world-writable (for nodes of other users);
    // a run of ours has one user. A node created and dropped here brings the segment into being
    // before any service, and it is narrowed to 0600 (it outlives the node).
    drop(open_node(run_id, "launcher")?);
    let prefix = run_prefix(run_id);
    for entry in std::fs::read_dir("/dev/shm").into_iter().flatten().flatten() {
        if entry.file_name().to_string_lossy().starts_with(&prefix) {
            std::fs::set_permissions(entry.path(), std::fs::Permissions::from_mode(0o600))
                .with_context(|| format!("cannot make {} owner-only", entry.path().display()))?;
        }
    }
    Ok(())
}

fn process_alive(pid: i32) -> bool {
    // SAFETY: signal 0 only checks that the process exists.
    pid > 0
        && (unsafe { libc::kill(pid, 0) } == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM))
}

/// The runs whose launcher is alive, newest first (by when it claimed the run).
pub fn live_runs() -> Vec<String> {
    let mut runs: Vec<(std::time::SystemTime, String)> = Vec::new();
    for entry in std::fs::read_dir("/tmp/quadvtc-iox2").into_iter().flatten().flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let Some(run_id) = name.strip_suffix(".owner") else { continue };
        let owner = std::fs::read_to_string(entry.path()).ok().and_then(|t| t.trim().parse::<i32>().ok());
        if owner.is_some_and(process_alive) && iceoryx_config(run_id).is_ok() {
            let claimed = entry.metadata().and_then(|m| m.modified()).unwrap_or(std::time::UNIX_EPOCH);
            runs.push((claimed, run_id.to_string()));
        }
    }
    runs.sort_by(|a, b| b.cmp(a));
    runs.into_iter().map(|(_, id)| id).collect()
}

/// Remove what runs whose launcher died left behind (a `kill -9` of the launcher): their dead
/// iceoryx2 nodes are cleaned by iceoryx2 itself, then their root and segments removed. A run
/// whose owner is alive, or one without an owner file (a tool's) that still has live nodes or
/// is younger than a minute, is left alone. Returns the run ids cleaned.
pub fn sweep_stale_runs() -> Vec<String> {
    let mut cleaned = Vec::new();
    let Ok(entries) = std::fs::read_dir("/tmp/quadvtc-iox2") else { return cleaned };
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let (run_id, is_owner_file) = match name.strip_suffix(".owner") {
            Some(id) => (id.to_string(), true),
            None => (name.clone(), false),
        };
        if iceoryx_config(&run_id).is_err() || cleaned.contains(&run_id) {
            continue;
        }
        let owner = std::fs::read_to_string(run_owner_file(&run_id)).ok().and_then(|t| t.trim().parse::<i32>().ok());
        let stale = match owner {
            Some(pid) => !process_alive(pid),
            None if is_owner_file => true,
            None => {
                let old = entry
                    .metadata()
                    .and_then(|m| m.modified())
                    .ok()
                    .and_then(|m| m.elapsed().ok())
                    .is_some_and(|age| age > Duration::from_secs(60));
                old && alive_node_names(&run_id).map(|n| n.is_empty()).unwrap_or(false)
            }
        };
        if !stale {
            continue;
        }
        let _ = remove_dead_nodes(&run_id);
        remove_run_resources(&run_id);
        cleaned.push(run_id);
    }
    cleaned
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_ids_are_checked_and_isolate_roots() {
        assert!(iceoryx_config("abc-123").is_ok());
        assert!(iceoryx_config("").is_err());
        assert!(iceoryx_config("../etc").is_err());
        assert_ne!(run_root("a"), run_root("b"));
        assert_ne!(run_prefix("a"), run_prefix("b"));
    }
}
