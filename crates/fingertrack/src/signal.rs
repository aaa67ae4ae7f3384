//! Ctrl-C (SIGINT) and SIGTERM end a live run cleanly: the first signal sets a stop flag that the
//! loops check (UDP reads time out every 100 ms), so the summary is printed; a second one ends the
//! process at once.

use std::sync::Arc;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering};

/// A flag that asks a running loop to finish.
pub type StopFlag = Arc<AtomicBool>;

static FLAG: OnceLock<StopFlag> = OnceLock::new();

extern "C" fn on_signal(_: libc::c_int) {
    // Only async-signal-safe work here: atomics and _exit.
    let first = FLAG.get().is_some_and(|flag| !flag.swap(true, Ordering::SeqCst));
    if first {
        return;
    }
    // SAFETY: _exit is async-signal-safe and ends the process without running any Rust code.
    unsafe { libc::_exit(130) }
}

/// Routes SIGINT and SIGTERM to `flag` (the first call's flag; later calls return it too).
pub fn stop_on_signals(flag: StopFlag) -> StopFlag {
    let flag = FLAG.get_or_init(|| flag).clone();
    let handler = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
    // SAFETY: installing a handler that only touches an atomic and calls _exit.
    unsafe {
        libc::signal(libc::SIGINT, handler);
        libc::signal(libc::SIGTERM, handler);
    }
    flag
}
