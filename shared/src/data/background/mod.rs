//! Files written from a thread of their own, off the control loop (the recording, `truth.csv`,
//! `estimate.csv`), through a ring that outlives the process.
//!
//! The loop copies each value, as it is, into the next slot of a ring in shared memory
//! (`/dev/shm/qvring-*`: a file in memory, which stays when its process dies) and moves the
//! ring's head on. The writer thread, at normal priority on the CPUs the process is *not* pinned
//! to (if there are any), turns the slots into bytes, writes them to the file and then commits how
//! far it got: the slots written and the file's length after them. The loop pays for one copy per
//! value and a wake-up of the writer every [`WAKE_EVERY`] values — never for the encoding, the
//! checksum, the kernel's copy into the page cache, nor a write that blocks on a busy disk.
//!
//! A value is in the ring the moment `push` returns. If the process dies before its writer got to
//! it (SIGKILL, the OOM killer, an abort), [`crate::data::leftovers`] finishes the job from another
//! process — the launcher, or the restarted writer of the same file: it cuts the file back to the
//! committed length (a write the death cut in half) and appends every slot from the committed
//! one to the head. The writer holds an exclusive `flock` on the ring for as long as it lives, so a
//! ring whose lock can be taken is one whose writer is gone.
//!
//! A loop more than [`CAPACITY`] values ahead of its writer waits for the disk (nothing is lost).

use std::fs::File;
use std::io::Write;
use std::marker::PhantomData;
use std::os::unix::io::AsRawFd;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

/// Slots of a ring: how far the loop may run ahead of its writer.
pub const CAPACITY: u64 = 2048;
/// The loop wakes its writer once every this many values.
pub const WAKE_EVERY: u64 = 128;
/// What the writer hands to `write(2)` at most at once (then it commits).
const WRITE_CHUNK_BYTES: usize = 64 * 1024;
/// How long the writer sleeps when the loop has not woken it (a slow stream).
const WRITER_NAP: Duration = Duration::from_millis(20);

/// How the writer thread turns one value into bytes.
pub type Encode<T> = Box<dyn FnMut(&T, &mut dyn Write) -> std::io::Result<()> + Send>;

/// A value a ring may hold: plain data (numbers, arrays of them, `bool`s), no pointers, so its
/// bytes mean the same in another process of the same build.
///
/// # Safety
/// The type must be `Copy`, hold no pointer or reference, and every value of it must be valid
/// to read back from its bytes as written by the same type.
pub unsafe trait Plain: Copy + Send + 'static {}

// SAFETY: integers.
unsafe impl Plain for u32 {}
unsafe impl Plain for u64 {}

const MAGIC: [u8; 8] = *b"QVRING1\0";
const HEADER_BYTES: usize = 4096;
const KIND_BYTES: usize = 64;
const TARGET_BYTES: usize = 3584;

/// The ring's first page. Every field is written before the ring is published by its rename,
/// except `head` (the loop's), and `generation` and `committed` (the writer's).
#[repr(C)]
struct RingHeader {
    magic: [u8; 8],
    slot_size: u64,
    capacity: u64,
    writer_pid: u64,
    /// Values pushed so far.
    head: AtomicU64,
    /// Which of the two `committed` pairs is in force (`generation % 2`): the writer fills the
    /// other one, then moves the generation on, so a death in between leaves the previous pair.
    generation: AtomicU64,
    /// (values written to the file, the file's length after them), twice.
    committed: [[AtomicU64; 2]; 2],
    kind_len: u64,
    kind: [u8; KIND_BYTES],
    target_len: u64,
    target: [u8; TARGET_BYTES],
}

const _: () = assert!(std::mem::size_of::<RingHeader>() <= HEADER_BYTES);

/// A ring mapped into this process, with its lock held.
pub struct Ring {
    /// `/dev/shm/qvring-…`.
    path: PathBuf,
    file: File,
    base: *mut u8,
    len: usize,
    /// Slots and bytes between them, read from the header once (the loop's push uses them).
    capacity: u64,
    stride: usize,
}

// SAFETY: the mapping is shared memory; the header's fields that change are atomics, and the
// slots are written by one thread (the loop) only where the other (the writer) does not read.
unsafe impl Send for Ring {}
unsafe impl Sync for Ring {}

/// Where the ring of the file `target` lives (one per file: its absolute path, hashed).
pub fn ring_path(target: &Path) -> PathBuf {
    ring_dir().join(format!("qvring-{:016x}", fnv1a(absolute(target).as_os_str().as_encoded_bytes())))
}

/// Where rings live: memory, not disk (a write to a mapped disk file can wait for writeback).
pub fn ring_dir() -> PathBuf {
    let shm = Path::new("/dev/shm");
    if shm.is_dir() {
        shm.to_path_buf()
    } else {
        std::env::temp_dir()
    }
}

/// `path` with its directory made absolute and resolved (the file itself need not exist).
pub fn absolute(path: &Path) -> PathBuf {
    let name = path.file_name().map(PathBuf::from).unwrap_or_default();
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    match parent.canonicalize() {
        Ok(dir) => dir.join(name),
        Err(_) => std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf()),
    }
}

fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
}

fn slot_stride(size: usize) -> usize {
    size.max(1).div_ceil(8) * 8
}

fn os_error(what: &str, path: &Path) -> std::io::Error {
    let e = std::io::Error::last_os_error();
    std::io::Error::new(e.kind(), format!("{what} {}: {e}", path.display()))
}

/// Try to take the exclusive lock on `file` without waiting: false if another holds it.
fn try_lock(file: &File) -> std::io::Result<bool> {
    // SAFETY: flock on a descriptor we own.
    if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } == 0 {
        return Ok(true);
    }
    let e = std::io::Error::last_os_error();
    match e.raw_os_error() {
        Some(libc::EWOULDBLOCK) => Ok(false),
        _ => Err(e),
    }
}

impl Ring {
    fn map(path: PathBuf, file: File, len: usize) -> std::io::Result<Ring> {
        // SAFETY: a shared mapping of `len` bytes of a file we opened read-write and sized.
        let base = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                len,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_SHARED,
                file.as_raw_fd(),
                0,
            )
        };
        if base == libc::MAP_FAILED {
            return Err(os_error("cannot map", &path));
        }
        Ok(Ring { path, file, base: base.cast(), len, capacity: CAPACITY, stride: 0 })
    }

    /// Take the slot layout from the header (once it is filled in or checked).
    fn with_layout(mut self) -> Ring {
        let h = self.header();
        (self.capacity, self.stride) = (h.capacity.max(1), slot_stride(h.slot_size as usize));
        self
    }

    /// A new ring for `target`, locked by this process, replacing one a dead writer left (whose
    /// contents the caller has drained or chosen not to keep). A ring locked by a live process
    /// is an error: two writers of one file.
    fn create(target: &Path, kind: &str, slot_size: usize) -> std::io::Result<Ring> {
        let target = absolute(target);
        let path = ring_path(&target);
        if let Ok(existing) = File::options().read(true).write(true).open(&path) {
            if !try_lock(&existing)? {
                return Err(std::io::Error::other(format!(
                    "{} is being written by another live process (its ring {} is locked)",
                    target.display(),
                    path.display()
                )));
            }
        }
        let bytes = target.as_os_str().as_encoded_bytes();
        if bytes.len() > TARGET_BYTES || kind.len() > KIND_BYTES {
            return Err(std::io::Error::other(format!(
                "{}: the path is longer than the {TARGET_BYTES} bytes a ring can name",
                target.display()
            )));
        }
        // Made under a name of its own, locked and filled in, then renamed into place: a drainer
        // never sees a ring half made.
        static MADE: AtomicU64 = AtomicU64::new(0);
        let temp = path.with_extension(format!("{}-{}.new", std::process::id(), MADE.fetch_add(1, Ordering::Relaxed)));
        let file = {
            use std::os::unix::fs::OpenOptionsExt;
            File::options()
                .read(true)
                .write(true)
                .create_new(true)
                .mode(0o600)
                .open(&temp)
                .map_err(|e| std::io::Error::new(e.kind(), format!("cannot create {}: {e}", temp.display())))?
        };
        if !try_lock(&file)? {
            return Err(std::io::Error::other(format!("cannot lock {}", temp.display())));
        }
        let len = HEADER_BYTES + slot_stride(slot_size) * CAPACITY as usize;
        file.set_len(len as u64)?;
        let mut ring = Ring::map(temp.clone(), file, len)?;
        // Touch every page now: the loop never takes a page fault in its ring.
        // SAFETY: the mapping is `len` bytes long.
        unsafe { std::ptr::write_bytes(ring.base, 0, len) };
        {
            let h = ring.header_mut();
            h.magic = MAGIC;
            h.slot_size = slot_size as u64;
            h.capacity = CAPACITY;
            h.writer_pid = u64::from(std::process::id());
            h.kind[..kind.len()].copy_from_slice(kind.as_bytes());
            h.kind_len = kind.len() as u64;
            h.target[..bytes.len()].copy_from_slice(bytes);
            h.target_len = bytes.len() as u64;
        }
        std::fs::rename(&temp, &path).map_err(|e| {
            std::io::Error::new(e.kind(), format!("cannot rename {} to {}: {e}", temp.display(), path.display()))
        })?;
        ring.path = path;
        Ok(ring.with_layout())
    }

    /// The ring at `path` if its writer is gone (its lock taken by this process), or `None` if
    /// the writer still lives. A file that is no ring is an error naming it.
    pub fn open_orphan(path: &Path) -> std::io::Result<Option<Ring>> {
        let file = File::options().read(true).write(true).open(path)?;
        if !try_lock(&file)? {
            return Ok(None);
        }
        let len = file.metadata()?.len() as usize;
        if len < HEADER_BYTES {
            return Err(std::io::Error::other(format!(
                "{}: {len} bytes, shorter than a ring's header",
                path.display()
            )));
        }
        let ring = Ring::map(path.to_path_buf(), file, len)?;
        let h = ring.header();
        let stride = slot_stride(h.slot_size as usize) as u64;
        let fits = h
            .capacity
            .checked_mul(stride)
            .and_then(|s| s.checked_add(HEADER_BYTES as u64))
            .is_some_and(|need| need <= len as u64);
        if h.magic != MAGIC
            || h.capacity == 0
            || !fits
            || h.kind_len as usize > KIND_BYTES
            || h.target_len as usize > TARGET_BYTES
        {
            return Err(std::io::Error::other(format!("{}: not a quadvtc ring (or one cut short)", path.display())));
        }
        Ok(Some(ring.with_layout()))
    }

    fn header(&self) -> &RingHeader {
        // SAFETY: the mapping starts with a header-sized page, aligned to the page.
        unsafe { &*(self.base as *const RingHeader) }
    }

    fn header_mut(&mut self) -> &mut RingHeader {
        // SAFETY: as `header`; used only while the ring is being made, by its one owner.
        unsafe { &mut *(self.base as *mut RingHeader) }
    }

    /// What the ring holds values of (e.g. `qrec:sensors`, `csv:truth`).
    pub fn kind(&self) -> String {
        let h = self.header();
        String::from_utf8_lossy(&h.kind[..h.kind_len as usize]).into_owned()
    }

    /// The file the ring's values belong in.
    pub fn target(&self) -> PathBuf {
        let h = self.header();
        use std::os::unix::ffi::OsStrExt;
        PathBuf::from(std::ffi::OsStr::from_bytes(&h.target[..h.target_len as usize]))
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The process that wrote it.
    pub fn writer_pid(&self) -> u64 {
        self.header().writer_pid
    }

    /// Bytes of one value.
    pub fn slot_size(&self) -> usize {
        self.header().slot_size as usize
    }

    /// Values pushed.
    pub fn head(&self) -> u64 {
        self.header().head.load(Ordering::Acquire)
    }

    /// (values in the file, the file's length after them), as last committed.
    pub fn committed(&self) -> (u64, u64) {
        let h = self.header();
        let g = h.generation.load(Ordering::Acquire) as usize % 2;
        (h.committed[g][0].load(Ordering::Acquire), h.committed[g][1].load(Ordering::Acquire))
    }

    fn commit(&self, written: u64, file_len: u64) {
        let h = self.header();
        let g = h.generation.load(Ordering::Relaxed);
        let next = (g as usize + 1) % 2;
        h.committed[next][0].store(written, Ordering::Relaxed);
        h.committed[next][1].store(file_len, Ordering::Relaxed);
        h.generation.store(g + 1, Ordering::Release);
    }

    fn slot(&self, k: u64) -> *mut u8 {
        // SAFETY: `k % capacity` slots of `stride` bytes after the header are inside the mapping
        // (checked against its length when it was opened).
        unsafe { self.base.add(HEADER_BYTES + (k % self.capacity) as usize * self.stride) }
    }

    /// Value `k` (which must be one of this ring's, as `T`).
    ///
    /// # Safety
    /// The ring must hold values of `T` (its kind says which), and `k` must have been pushed.
    pub unsafe fn read<T: Plain>(&self, k: u64) -> T {
        std::ptr::read_unaligned(self.slot(k) as *const T)
    }

    /// Remove the ring's file, if it is still this ring's (a new writer of the same file may have
    /// put its own ring in its place since).
    pub fn remove(&self) {
        use std::os::unix::fs::MetadataExt;
        let (Ok(mine), Ok(there)) = (self.file.metadata(), std::fs::metadata(&self.path)) else { return };
        if mine.ino() == there.ino() && mine.dev() == there.dev() {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

impl Drop for Ring {
    fn drop(&mut self) {
        // SAFETY: unmapping our own mapping; the lock goes with the descriptor.
        unsafe { libc::munmap(self.base.cast(), self.len) };
    }
}

/// What the loop and its writer share besides the ring.
#[derive(Default)]
struct WriterState {
    closing: AtomicBool,
    failed: AtomicBool,
    error: Mutex<Option<std::io::Error>>,
}

/// See the module documentation.
pub struct Background<T: Plain> {
    path: PathBuf,
    ring: Arc<Ring>,
    /// Values pushed (the ring's head, kept here too).
    head: u64,
    /// The head may go up to this before the loop looks at what the writer committed again.
    room_until: u64,
    state: Arc<WriterState>,
    thread: Option<JoinHandle<()>>,
    _values: PhantomData<T>,
}

impl<T: Plain> Background<T> {
    /// Append to `file` (named `path`), which must be open at its end, each value as `encode`
    /// writes it, from a thread of its own; `kind` names what the values are, for
    /// [`crate::data::leftovers`] to finish the file if this process dies.
    pub fn new(file: File, path: PathBuf, kind: &str, mut encode: Encode<T>) -> std::io::Result<Self> {
        let ring = Arc::new(Ring::create(&path, kind, std::mem::size_of::<T>())?);
        let start_len = file.metadata()?.len();
        ring.commit(0, start_len);
        let state = Arc::new(WriterState::default());
        let name = format!("write-{}", path.file_stem().and_then(|s| s.to_str()).unwrap_or("file"));
        let thread = {
            let (ring, state) = (ring.clone(), state.clone());
            std::thread::Builder::new().name(name).spawn(move || {
                off_the_loop();
                if let Err(e) = write_out(&ring, &state, file, start_len, &mut encode) {
                    *state.error.lock().unwrap_or_else(|p| p.into_inner()) = Some(e);
                    state.failed.store(true, Ordering::Release);
                }
            })?
        };
        Ok(Background { path, ring, head: 0, room_until: CAPACITY, state, thread: Some(thread), _values: PhantomData })
    }

    /// Hand over `value`: once this returns, it reaches the file even if the process dies.
    pub fn push(&mut self, value: T) -> std::io::Result<()> {
        if self.state.failed.load(Ordering::Relaxed) {
            return Err(self.error());
        }
        while self.head >= self.room_until {
            self.room_until = self.ring.committed().0 + CAPACITY;
            if self.head < self.room_until {
                break;
            }
            // A full ring: the disk is behind. Wait for it rather than lose anything.
            self.wake_writer();
            std::thread::sleep(Duration::from_micros(200));
            if self.state.failed.load(Ordering::Relaxed) || self.thread.is_none() {
                return Err(self.error());
            }
        }
        // SAFETY: the slot of `head` is this ring's, sized for T, and the writer reads it only
        // after `head` has moved past it (Release below, Acquire there).
        unsafe { std::ptr::write_unaligned(self.ring.slot(self.head) as *mut T, value) };
        self.head += 1;
        self.ring.header().head.store(self.head, Ordering::Release);
        if self.head.is_multiple_of(WAKE_EVERY) {
            self.wake_writer();
        }
        Ok(())
    }

    fn wake_writer(&self) {
        if let Some(t) = &self.thread {
            t.thread().unpark();
        }
    }

    fn error(&mut self) -> std::io::Error {
        let taken = self.state.error.lock().unwrap_or_else(|p| p.into_inner()).take();
        taken.unwrap_or_else(|| std::io::Error::other(format!("{}: the writer thread stopped", self.path.display())))
    }

    /// Wait until everything pushed is written (the end of the run); the ring then goes. Nothing
    /// can be pushed afterwards. On an error the ring stays, with what was not written.
    pub fn finish(&mut self) -> std::io::Result<()> {
        let Some(thread) = self.thread.take() else { return Ok(()) };
        self.state.closing.store(true, Ordering::Release);
        thread.thread().unpark();
        if thread.join().is_err() {
            return Err(std::io::Error::other(format!("{}: the writer thread panicked", self.path.display())));
        }
        if self.state.failed.load(Ordering::Acquire) {
            return Err(self.error());
        }
        self.ring.remove();
        Ok(())
    }

    /// The ring's file (for tests and diagnostics).
    pub fn ring_path(&self) -> &Path {
        self.ring.path()
    }
}

impl<T: Plain> Drop for Background<T> {
    fn drop(&mut self) {
        // Dropped without `finish` (an error on the way out, a panic): what it has is still written.
        let _ = self.finish();
    }
}

/// The writer thread: encode what the loop pushed, write it, commit, until closing and caught up.
fn write_out<T: Plain>(
    ring: &Ring,
    state: &WriterState,
    mut file: File,
    mut file_len: u64,
    encode: &mut Encode<T>,
) -> std::io::Result<()> {
    let mut written = 0u64;
    let mut out: Vec<u8> = Vec::with_capacity(WRITE_CHUNK_BYTES + 4096);
    loop {
        let closing = state.closing.load(Ordering::Acquire);
        let head = ring.head();
        if head == written {
            if closing {
                return file.flush();
            }
            std::thread::park_timeout(WRITER_NAP);
            continue;
        }
        for k in written..head {
            // SAFETY: slot k was pushed (k < head, read with Acquire) as a T, and the loop does
            // not reuse it before this thread commits past it.
            let value: T = unsafe { ring.read(k) };
            encode(&value, &mut out)?;
            if out.len() >= WRITE_CHUNK_BYTES || k + 1 == head {
                file.write_all(&out)?;
                file_len += out.len() as u64;
                out.clear();
                ring.commit(k + 1, file_len);
            }
        }
        written = head;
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
mod tests;
