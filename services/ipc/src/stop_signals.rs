//! SIGTERM and SIGINT as a stop request that sticks (see [`watch_stop_signals`]).

/// Set, once and for good, by SIGTERM or SIGINT (see [`watch_stop_signals`]).
static STOP_REQUESTED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

extern "C" fn on_stop_signal(_: libc::c_int) {
    STOP_REQUESTED.store(true, std::sync::atomic::Ordering::SeqCst);
}

/// Whether this process was asked to stop (SIGTERM or SIGINT).
pub fn stop_requested() -> bool {
    STOP_REQUESTED.load(std::sync::atomic::Ordering::SeqCst)
}

/// Makes SIGTERM and SIGINT stick: iceoryx2 0.10 keeps only the newest signal a process got and
/// clears it when read, so a SIGCONT (or any other signal it catches) that comes after a SIGTERM,
/// before the process looks, erases the request, and the service runs on until it is killed,
/// without writing its stats. Our own handler (async-signal-safe: one atomic store) replaces
/// iceoryx2's for these two signals; it is installed after iceoryx2's handler table exists, so
/// iceoryx2 does not install its own over it later. A WaitSet's wait still ends at once: the
/// signal interrupts it (no `SA_RESTART`). Idempotent.
pub fn watch_stop_signals() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // iceoryx2 builds its handler table (installing its own handlers) on first use.
        let _ = iceoryx2_bb_posix::signal::SignalHandler::termination_requested();
        for signal in [libc::SIGTERM, libc::SIGINT] {
            // SAFETY: a zeroed sigaction with an empty mask and a handler that only stores to an
            // atomic is a valid, async-signal-safe disposition.
            unsafe {
                let mut action: libc::sigaction = std::mem::zeroed();
                action.sa_sigaction = on_stop_signal as *const () as libc::sighandler_t;
                libc::sigemptyset(&mut action.sa_mask);
                action.sa_flags = 0;
                libc::sigaction(signal, &action, std::ptr::null_mut());
            }
        }
    });
}
