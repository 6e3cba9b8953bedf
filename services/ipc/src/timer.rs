//! Wake-ups precise to tens of µs in an iceoryx2 WaitSet.
//!
//! iceoryx2 0.10's WaitSet waits in `epoll_wait`, whose timeout is whole milliseconds, rounded
//! up: a 300 µs timeout sleeps ~1 ms, the length of a whole control tick. A Linux `timerfd`
//! attached to the same WaitSet ends the wait at the instant asked for (hrtimer resolution),
//! while a sample's notification still ends it at once.

use crate::wait::Wake;
use crate::Ipc;
use anyhow::{anyhow, Result};
use iceoryx2::prelude::WaitSet;
use iceoryx2_bb_posix::file_descriptor::{FileDescriptor, FileDescriptorBased};
use iceoryx2_bb_posix::file_descriptor_set::SynchronousMultiplexing;
use std::time::{Duration, Instant};

/// A one-shot CLOCK_MONOTONIC timerfd, attachable to a WaitSet.
#[derive(Debug)]
pub struct PreciseTimer {
    fd: FileDescriptor,
}

impl FileDescriptorBased for PreciseTimer {
    fn file_descriptor(&self) -> &FileDescriptor {
        &self.fd
    }
}

impl SynchronousMultiplexing for PreciseTimer {}

impl PreciseTimer {
    pub fn new() -> Result<Self> {
        // SAFETY: timerfd_create has no memory arguments.
        let raw = unsafe { libc::timerfd_create(libc::CLOCK_MONOTONIC, libc::TFD_NONBLOCK | libc::TFD_CLOEXEC) };
        let fd = FileDescriptor::new(raw)
            .ok_or_else(|| anyhow!("cannot create a timerfd: {}", std::io::Error::last_os_error()))?;
        Ok(PreciseTimer { fd })
    }

    /// Fire once after `after` (zero disarms). Re-arming also clears an expiry not yet read, so
    /// the WaitSet does not see a stale one.
    fn set(&self, after: Duration) -> Result<()> {
        // A zero it_value disarms; one ns stands for "at once".
        let after = if after.is_zero() { Duration::ZERO } else { after.max(Duration::from_nanos(1)) };
        let spec = libc::itimerspec {
            it_interval: libc::timespec { tv_sec: 0, tv_nsec: 0 },
            it_value: libc::timespec {
                tv_sec: after.as_secs() as libc::time_t,
                tv_nsec: after.subsec_nanos() as libc::c_long,
            },
        };
        // SAFETY: the fd is our timerfd; spec is a valid itimerspec; the old value is not wanted.
        if unsafe { libc::timerfd_settime(self.fd.native_handle(), 0, &spec, std::ptr::null_mut()) } != 0 {
            return Err(anyhow!("timerfd_settime: {}", std::io::Error::last_os_error()));
        }
        Ok(())
    }
}

/// Wait on `waitset` (to which `timer` is attached) until a notification or `until`, whichever
/// comes first. `Timeout` once `until` has passed, `Notified` before it.
pub fn wait_precisely(waitset: &WaitSet<Ipc>, timer: &PreciseTimer, until: Instant) -> Result<Wake> {
    let remaining = until.saturating_duration_since(Instant::now());
    if remaining.is_zero() {
        return Ok(if crate::stop_requested() { Wake::Terminate } else { Wake::Timeout });
    }
    timer.set(remaining)?;
    // The epoll timeout is only a fallback (rounded up a millisecond): the timer ends the wait.
    let wake = crate::wait::wait_once(waitset, remaining + Duration::from_millis(1));
    timer.set(Duration::ZERO)?;
    Ok(match wake? {
        Wake::Terminate => Wake::Terminate,
        _ if Instant::now() >= until => Wake::Timeout,
        _ => Wake::Notified,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sub_millisecond_wait_ends_near_its_instant_not_a_millisecond_later() {
        let waitset = crate::wait::new_waitset().unwrap();
        let timer = PreciseTimer::new().unwrap();
        let _guard = waitset.attach_notification(&timer).unwrap();
        let median = |wait: &dyn Fn()| {
            let mut waited: Vec<Duration> = (0..15)
                .map(|_| {
                    let start = Instant::now();
                    wait();
                    start.elapsed()
                })
                .collect();
            waited.sort();
            waited
        };
        let precise = median(&|| {
            assert_eq!(
                wait_precisely(&waitset, &timer, Instant::now() + Duration::from_micros(300)).unwrap(),
                Wake::Timeout
            )
        });
        let epoll = median(&|| {
            assert_eq!(crate::wait::wait_once(&waitset, Duration::from_micros(300)).unwrap(), Wake::Timeout)
        });
        // Never early; shorter than epoll's wait for the same timeout, which rounds up to 1 ms.
        assert!(precise[0] >= Duration::from_micros(300), "{precise:?}");
        assert!(epoll[7] >= Duration::from_millis(1), "epoll no longer rounds up: {epoll:?}");
        assert!(precise[7] < epoll[7], "precise {precise:?}, epoll {epoll:?}");
    }

    #[test]
    fn a_past_instant_does_not_wait() {
        let waitset = crate::wait::new_waitset().unwrap();
        let timer = PreciseTimer::new().unwrap();
        let _guard = waitset.attach_notification(&timer).unwrap();
        let start = Instant::now();
        assert_eq!(wait_precisely(&waitset, &timer, start).unwrap(), Wake::Timeout);
        assert!(start.elapsed() < Duration::from_millis(1));
    }
}
