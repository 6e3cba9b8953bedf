//! Files written from a thread of their own, off the control loop (the recording, `truth.csv`,
//! `estimate.csv`): the loop hands over its values as they are (a copy into a batch); the writer
//! thread, at normal priority on the CPUs the
//! process is *not* pinned to (if there are any), turns them into bytes and writes them. The loop
//! then pays for one copy per value and one hand-off per [`BATCH`] values — never for the
//! encoding, the checksum, the kernel's copy into the page cache, nor a write that blocks on a
//! busy disk.
//!
//! Batches go back to the loop for reuse; [`QUEUED_BATCHES`] may wait to be written, and a loop
//! further ahead than that waits for the disk (nothing is lost).

use std::io::Write;
use std::path::PathBuf;
use std::sync::mpsc::{self, Receiver, SyncSender};
use std::thread::JoinHandle;

/// Values per hand-off: one every 128 ticks per stream.
pub const BATCH: usize = 128;
/// Full batches that may wait for the writer.
pub const QUEUED_BATCHES: usize = 16;
/// The writer thread's own buffer before each `write(2)`.
const WRITE_BUFFER_BYTES: usize = 64 * 1024;

/// How the writer thread turns one value into bytes.
pub type Encode<T> = Box<dyn FnMut(&T, &mut dyn Write) -> std::io::Result<()> + Send>;

/// See the module documentation.
pub struct Background<T: Send + 'static> {
    path: PathBuf,
    batch: Vec<T>,
    to_writer: Option<SyncSender<Vec<T>>>,
    returned: Receiver<Vec<T>>,
    thread: Option<JoinHandle<std::io::Result<()>>>,
}

impl<T: Send + 'static> Background<T> {
    /// Append to `file` (named `path` in errors), from its current offset, each value as `encode`
    /// writes it, from a thread of its own.
    pub fn new(file: std::fs::File, path: PathBuf, mut encode: Encode<T>) -> std::io::Result<Self> {
        let (to_writer, from_loop) = mpsc::sync_channel::<Vec<T>>(QUEUED_BATCHES);
        let (to_loop, returned) = mpsc::sync_channel::<Vec<T>>(QUEUED_BATCHES + 2);
        let name = format!("write-{}", path.file_stem().and_then(|s| s.to_str()).unwrap_or("file"));
        let thread = std::thread::Builder::new().name(name).spawn(move || {
            off_the_loop();
            let mut out = std::io::BufWriter::with_capacity(WRITE_BUFFER_BYTES, file);
            for mut batch in from_loop {
                for value in &batch {
                    encode(value, &mut out)?;
                }
                batch.clear();
                // The loop may be finishing: then the batch is simply dropped.
                let _ = to_loop.try_send(batch);
            }
            out.flush()
        })?;
        Ok(Background { path, batch: Vec::with_capacity(BATCH), to_writer: Some(to_writer), returned, thread: Some(thread) })
    }

    /// Hand over `value`; a full batch goes to the writer.
    pub fn push(&mut self, value: T) -> std::io::Result<()> {
        self.batch.push(value);
        if self.batch.len() >= BATCH {
            let next = self.returned.try_recv().unwrap_or_else(|_| Vec::with_capacity(BATCH));
            let full = std::mem::replace(&mut self.batch, next);
            let sent = self.to_writer.as_ref().is_some_and(|tx| tx.send(full).is_ok());
            if !sent {
                // The writer stopped: its error says why.
                return Err(self.join().err().unwrap_or_else(|| std::io::Error::other(format!("{}: the writer thread stopped", self.path.display()))));
            }
        }
        Ok(())
    }

    fn join(&mut self) -> std::io::Result<()> {
        self.to_writer = None;
        match self.thread.take().map(|t| t.join()) {
            Some(Ok(result)) => result,
            Some(Err(_)) => Err(std::io::Error::other(format!("{}: the writer thread panicked", self.path.display()))),
            None => Ok(()),
        }
    }

    /// Hand over what is batched and wait until all of it is written (the end of the run).
    /// Nothing can be pushed afterwards.
    pub fn finish(&mut self) -> std::io::Result<()> {
        if self.thread.is_none() {
            return Ok(());
        }
        if !self.batch.is_empty() {
            let last = std::mem::take(&mut self.batch);
            if let Some(tx) = &self.to_writer {
                let _ = tx.send(last);
            }
        }
        self.join()
    }
}

impl<T: Send + 'static> Drop for Background<T> {
    fn drop(&mut self) {
        // Dropped without `finish` (an error on the way out): what it has is still written.
        let _ = self.finish();
    }
}

/// The calling thread at normal priority, on the CPUs its process is not pinned to (when the
/// process is pinned to some of the machine's CPUs only; otherwise where it is).
fn off_the_loop() {
    #[cfg(target_os = "linux")]
    // SAFETY: Linux calls on the calling thread (pid 0) with zeroed, correctly sized sets.
    unsafe {
        let normal = libc::sched_param { sched_priority: 0 };
        libc::sched_setscheduler(0, libc::SCHED_OTHER, &normal);
        let size = std::mem::size_of::<libc::cpu_set_t>();
        let mut mine: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, size, &mut mine) != 0 {
            return;
        }
        let online = libc::sysconf(libc::_SC_NPROCESSORS_ONLN).clamp(1, libc::CPU_SETSIZE as libc::c_long) as usize;
        let mut others: libc::cpu_set_t = std::mem::zeroed();
        let mut any = false;
        for cpu in 0..online {
            if !libc::CPU_ISSET(cpu, &mine) {
                libc::CPU_SET(cpu, &mut others);
                any = true;
            }
        }
        if any {
            // Refused (a cpuset that forbids them): the thread stays where it is, at normal priority.
            libc::sched_setaffinity(0, size, &others);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn everything_pushed_is_in_the_file_in_order_after_finish() {
        let path = std::env::temp_dir().join(format!("quadvtc-background-{}", std::process::id()));
        let file = std::fs::File::create(&path).unwrap();
        let mut out = Background::<u32>::new(file, path.clone(), Box::new(|v, w| w.write_all(&v.to_le_bytes()))).unwrap();
        // Many batches and a partial last one.
        for k in 0..(10 * BATCH as u32 + 7) {
            out.push(k).unwrap();
        }
        out.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let back: Vec<u32> = bytes.chunks(4).map(|c| u32::from_le_bytes(c.try_into().unwrap())).collect();
        assert_eq!(back, (0..(10 * BATCH as u32 + 7)).collect::<Vec<_>>());
        std::fs::remove_file(&path).unwrap();
    }

    #[test]
    fn a_writer_that_fails_is_an_error_at_the_loop_not_a_hang() {
        let path = std::env::temp_dir().join(format!("quadvtc-background-fail-{}", std::process::id()));
        let file = std::fs::File::create(&path).unwrap();
        let mut out = Background::<u32>::new(file, path.clone(), Box::new(|_, _| Err(std::io::Error::other("disk full")))).unwrap();
        let mut failed = None;
        for k in 0..(QUEUED_BATCHES as u32 + 4) * BATCH as u32 {
            if let Err(e) = out.push(k) {
                failed = Some(e);
                break;
            }
        }
        assert_eq!(failed.expect("the loop learns of it").to_string(), "disk full");
        std::fs::remove_file(&path).unwrap();
    }
}
