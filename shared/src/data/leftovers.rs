//! What a dead writer left in its ring ([`crate::data::background`]), written to its file from another
//! process: the launcher once every process of a run has ended, the next run for a launcher
//! that died, a restarted service before it carries on a file.
//!
//! A ring names its file and what its values are (its kind); each kind is decoded here as the
//! type the writer pushed and encoded as that writer would have: the recording's streams with
//! their checksums, the CSV logs row by row ([`crate::data::drain`] writes one out).

use crate::data::background::{ring_dir, Ring};
use crate::data::drain::finish_ring_as;
pub use crate::data::drain::{DrainError, Drained};
use crate::data::logs::{self, EstimateRecord, TruthRecord};
use crate::data::messages::{Command, Estimate, Sensors, Setpoint, VelocityCommand};
use crate::data::record;
use std::path::{Path, PathBuf};

/// Write out every ring whose writer is gone and whose file is inside `dir` (any file, with
/// `None`). Rings of live writers are left alone. A ring whose file no longer exists is removed
/// (there is nothing to finish).
pub fn drain_orphans(dir: Option<&Path>) -> Vec<Result<Drained, DrainError>> {
    let inside = dir.map(|d| d.canonicalize().unwrap_or_else(|_| d.to_path_buf()));
    let Ok(entries) = std::fs::read_dir(ring_dir()) else { return Vec::new() };
    let mut paths: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.starts_with("qvring-") && !n.ends_with(".new"))
        })
        .collect();
    paths.sort();
    let mut out = Vec::new();
    for path in paths {
        let ring = match Ring::open_orphan(&path) {
            Ok(Some(ring)) => ring,
            // A live writer, or a ring gone since the listing.
            Ok(None) => continue,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
            Err(e) => {
                out.push(Err(DrainError { ring: path, problem: e.to_string() }));
                continue;
            }
        };
        if inside.as_ref().is_some_and(|d| !ring.target().starts_with(d)) {
            continue;
        }
        out.push(finish_ring(&ring));
    }
    out
}

fn finish_ring(ring: &Ring) -> Result<Drained, DrainError> {
    match ring.kind().as_str() {
        logs::TRUTH_KIND => finish_ring_as::<TruthRecord>(ring, logs::truth_encoder()),
        logs::ESTIMATE_KIND => finish_ring_as::<EstimateRecord>(ring, logs::estimate_encoder()),
        k if k == record::kind::<Sensors>() => finish_ring_as::<Sensors>(ring, record::encoder()),
        k if k == record::kind::<Estimate>() => finish_ring_as::<Estimate>(ring, record::encoder()),
        k if k == record::kind::<Setpoint>() => finish_ring_as::<Setpoint>(ring, record::encoder()),
        k if k == record::kind::<Command>() => finish_ring_as::<Command>(ring, record::encoder()),
        k if k == record::kind::<VelocityCommand>() => finish_ring_as::<VelocityCommand>(ring, record::encoder()),
        other => Err(DrainError {
            ring: ring.path().to_path_buf(),
            problem: format!(
                "holds '{other}' values, which this quadvtc does not know (for {})",
                ring.target().display()
            ),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::messages::Header;
    use std::io::Write;

    /// A child process (this test binary again) that records `N` Sensors and `N` estimate rows,
    /// then kills itself with SIGKILL without finishing anything.
    const CHILD: &str = "QUADVTC_LEFTOVERS_CHILD_DIR";
    const N: u64 = 1000;

    fn sensors(tick: u64) -> Sensors {
        let mut s = Sensors {
            header: Header { seq: tick, tick, sim_time: tick as f64 * 1e-3, send_time_ns: 7 },
            ..Default::default()
        };
        s.gyro[1] = tick as f64 * 0.5;
        s
    }

    #[test]
    fn sigkill_child() {
        let Some(dir) = std::env::var_os(CHILD) else { return };
        let dir = PathBuf::from(dir);
        let mut rec = record::Recorder::<Sensors>::create(&dir, "physics", false).unwrap();
        let mut log = logs::open_estimate_log(&dir.join("estimate.csv"), false).unwrap();
        for t in 0..N {
            rec.write(&sensors(t)).unwrap();
            log.push(EstimateRecord { tick: t, time_s: t as f64 * 1e-3, height_m: 0.2, ..Default::default() }).unwrap();
        }
        // SAFETY: ending this process at once, as `kill -9` would.
        unsafe { libc::kill(libc::getpid(), libc::SIGKILL) };
    }

    #[test]
    fn what_a_sigkilled_writer_had_pushed_is_all_in_its_files_after_the_drain() {
        let dir = std::env::temp_dir().join(format!("quadvtc-leftovers-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        // The child test's name as the harness spells it: this module's path without the crate.
        let child = format!("{}::sigkill_child", module_path!().split_once("::").unwrap().1);
        let status = std::process::Command::new(std::env::current_exe().unwrap())
            .args(["--exact", &child, "--nocapture", "--test-threads", "1"])
            .env(CHILD, &dir)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .status()
            .unwrap();
        use std::os::unix::process::ExitStatusExt;
        assert_eq!(status.signal(), Some(libc::SIGKILL), "{status:?}");
        // As if the kill had cut a write in half: bytes past what the writer committed.
        let qrec = record::stream_path(&dir, "sensors");
        for (file, junk) in [(&qrec, &b"\x01\x02\x03"[..]), (&dir.join("estimate.csv"), &b"999,0.00"[..])] {
            let mut f = std::fs::File::options().append(true).open(file).unwrap();
            f.write_all(junk).unwrap();
        }
        let drained: Vec<Drained> = drain_orphans(Some(&dir)).into_iter().map(|r| r.unwrap()).collect();
        assert_eq!(drained.len(), 2, "{drained:?}");
        assert!(
            drained.iter().all(|d| d.recovered <= crate::data::background::CAPACITY && d.cut_bytes >= 3),
            "{drained:?}"
        );
        // The last 1000 % 128 values of each were never handed to a woken writer before the kill:
        // they came from the ring alone.
        assert!(drained.iter().all(|d| d.recovered > 0), "{drained:?}");
        let back: Vec<Sensors> = record::read(&dir).unwrap();
        assert_eq!(back.len() as u64, N, "every Sensors pushed before the kill");
        assert!(back.iter().enumerate().all(|(t, s)| *s == sensors(t as u64)));
        let rows = logs::read_estimates(&dir.join("estimate.csv")).unwrap();
        assert_eq!(rows.iter().map(|r| r.tick).collect::<Vec<_>>(), (0..N).collect::<Vec<_>>());
        // Nothing left to drain; the rings are gone.
        assert!(drain_orphans(Some(&dir)).is_empty());
        assert!(!crate::data::background::ring_path(&record::stream_path(&dir, "sensors")).exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_restarted_writer_carries_on_after_the_last_whole_row() {
        let dir = std::env::temp_dir().join(format!("quadvtc-leftovers-cut-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("estimate.csv");
        let mut log = logs::open_estimate_log(&path, false).unwrap();
        for t in 0..10 {
            log.push(EstimateRecord { tick: t, ..Default::default() }).unwrap();
        }
        log.finish().unwrap();
        // A restarted estimator after a death mid-row: the half row goes, its rows follow.
        let whole = std::fs::read(&path).unwrap();
        std::fs::write(&path, [&whole[..], b"10,0.0"].concat()).unwrap();
        let mut log = logs::open_estimate_log(&path, true).unwrap();
        log.push(EstimateRecord { tick: 10, ..Default::default() }).unwrap();
        log.finish().unwrap();
        let rows = logs::read_estimates(&path).unwrap();
        assert_eq!(rows.iter().map(|r| r.tick).collect::<Vec<_>>(), (0..11).collect::<Vec<_>>());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
