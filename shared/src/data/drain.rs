//! A dead writer's ring ([`crate::data::background`]) written out to its file, for values of one type
//! and encoding: cut the file back to the length its writer last committed (a `write(2)` the
//! death interrupted), then append every value from the committed one to the ring's head. A
//! restarted writer does this with its own file before it carries it on; [`crate::data::leftovers`]
//! does it for any kind of ring a run left.

use crate::data::background::{Encode, Plain, Ring};
use std::io::{Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// One ring written out.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Drained {
    /// The file finished.
    pub file: PathBuf,
    /// The process that had written it.
    pub writer_pid: u64,
    /// Values it had handed over and not yet written, now appended.
    pub recovered: u64,
    /// Bytes of an interrupted write removed from the file's end first.
    pub cut_bytes: u64,
}

/// A ring that could not be written out; it stays where it is (nothing is thrown away).
#[derive(Debug, Clone, PartialEq)]
pub struct DrainError {
    pub ring: PathBuf,
    pub problem: String,
}

impl std::fmt::Display for DrainError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.ring.display(), self.problem)
    }
}

/// Write out the ring of `file`, holding values of `kind` encoded by `encode`, if its writer is
/// gone (a restarted writer, before it carries the file on): `None` when there is no such ring.
pub fn drain_file_as<T: Plain>(file: &Path, kind: &str, encode: Encode<T>) -> Result<Option<Drained>, DrainError> {
    let path = crate::data::background::ring_path(file);
    // Locked for a moment by another process draining it (a launcher sweeping orphans), or for
    // good by a live writer: the second is an error once the wait is over.
    let start = std::time::Instant::now();
    loop {
        match Ring::open_orphan(&path) {
            Ok(Some(ring)) if ring.kind() != kind => {
                return Err(DrainError {
                    ring: path,
                    problem: format!("holds '{}' values, not the '{kind}' of {}", ring.kind(), file.display()),
                })
            }
            Ok(Some(ring)) => return finish_ring_as(&ring, encode).map(Some),
            Ok(None) if start.elapsed() < std::time::Duration::from_secs(2) => {
                std::thread::sleep(std::time::Duration::from_millis(10))
            }
            Ok(None) => {
                return Err(DrainError {
                    ring: path,
                    problem: format!("{} is still being written by a live process", file.display()),
                })
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(DrainError { ring: path, problem: e.to_string() }),
        }
    }
}

/// Write out `ring` (its writer gone) as values of `T` encoded by `encode`, then remove it; a
/// ring whose file no longer exists is removed (there is nothing to finish).
pub fn finish_ring_as<T: Plain>(ring: &Ring, encode: Encode<T>) -> Result<Drained, DrainError> {
    let target = ring.target();
    if !target.exists() {
        // Its run directory was removed: nothing to finish.
        ring.remove();
        return Ok(Drained { file: target, writer_pid: ring.writer_pid(), recovered: 0, cut_bytes: 0 });
    }
    match write_out(ring, &target, encode) {
        Ok(drained) => {
            ring.remove();
            Ok(drained)
        }
        Err(problem) => Err(DrainError {
            ring: ring.path().to_path_buf(),
            problem: format!("{problem} (for {})", target.display()),
        }),
    }
}

fn write_out<T: Plain>(ring: &Ring, target: &Path, mut encode: Encode<T>) -> Result<Drained, String> {
    if ring.slot_size() != std::mem::size_of::<T>() {
        return Err(format!(
            "holds {}-byte values of '{}'; this quadvtc's are {} bytes (another build wrote it)",
            ring.slot_size(),
            ring.kind(),
            std::mem::size_of::<T>()
        ));
    }
    let (written, committed_len) = ring.committed();
    let head = ring.head();
    if head < written || head - written > crate::data::background::CAPACITY {
        return Err(format!("inconsistent: head {head}, written {written}"));
    }
    let io = |e: std::io::Error| format!("{}: {e}", target.display());
    let mut file = std::fs::File::options().read(true).write(true).open(target).map_err(io)?;
    let len = file.metadata().map_err(io)?.len();
    let cut_bytes = len.saturating_sub(committed_len);
    if cut_bytes > 0 {
        file.set_len(committed_len).map_err(io)?;
    }
    file.seek(SeekFrom::End(0)).map_err(io)?;
    let mut out = Vec::new();
    for k in written..head {
        // SAFETY: the ring's kind says it holds T, its slot size matches, and k < head was pushed.
        let value: T = unsafe { ring.read(k) };
        encode(&value, &mut out).map_err(io)?;
    }
    file.write_all(&out).map_err(io)?;
    Ok(Drained { file: target.to_path_buf(), writer_pid: ring.writer_pid(), recovered: head - written, cut_bytes })
}
