//! Clean interruption: after [`install`], SIGINT, SIGTERM and SIGHUP (a closed
//! terminal, handled as SIGTERM) only raise a flag, and the
//! training loop stops at the next safe point (the end of the current episode's
//! updates and evaluation), writes a checkpoint and returns
//! [`TrainError::Interrupted`](super::TrainError::Interrupted). A second signal exits
//! at once (status 128 + the signal), as a user pressing Ctrl-C twice expects.
//!
//! A process that passes signals on to children (a sweep) calls [`defer_exit`]: then
//! a second signal does not exit it; it counts ([`count`]), so the sweep can pass it on
//! too and wait for its runs.
//!
//! Without [`install`] (a library user's process) nothing changes: the signals keep
//! their default action and [`requested`] stays `None` unless the embedding asks for a
//! stop with [`request`] (the Python module on KeyboardInterrupt).

use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};

static SIGNAL: AtomicI32 = AtomicI32::new(0);
static COUNT: AtomicI32 = AtomicI32::new(0);
static DEFER: AtomicBool = AtomicBool::new(false);

/// SIGINT's number.
pub const SIGINT: i32 = 2;
/// SIGTERM's number.
pub const SIGTERM: i32 = 15;
/// SIGHUP's number.
pub const SIGHUP: i32 = 1;

/// The signal received, if any.
pub fn requested() -> Option<i32> {
    match SIGNAL.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}

/// Asks the training loop to stop at the end of the current episode as if `signal`
/// had arrived (an embedding, such as the Python module on KeyboardInterrupt, that
/// watches for signals itself).
pub fn request(signal: i32) {
    COUNT.fetch_add(1, Ordering::SeqCst);
    SIGNAL.store(signal, Ordering::SeqCst);
}

/// Forgets a signal seen or requested, so the process can start another run.
pub fn clear() {
    COUNT.store(0, Ordering::SeqCst);
    SIGNAL.store(0, Ordering::SeqCst);
}

/// How many signals arrived.
pub fn count() -> i32 {
    COUNT.load(Ordering::SeqCst)
}

/// From now on a second signal does not exit the process: the caller passes signals on
/// and exits when its children have (see the module's docs).
pub fn defer_exit() {
    DEFER.store(true, Ordering::SeqCst);
}

/// The signal's name.
pub fn name(signal: i32) -> &'static str {
    match signal {
        SIGINT => "SIGINT",
        SIGTERM => "SIGTERM",
        SIGHUP => "SIGHUP",
        _ => "a signal",
    }
}

#[cfg(unix)]
extern "C" fn on_signal(sig: libc::c_int) {
    // Only async-signal-safe calls here: atomics, write(2) and _exit(2); errno is saved
    // and restored around write(2), which may set it.
    let n = COUNT.fetch_add(1, Ordering::SeqCst) + 1;
    if n == 1 {
        SIGNAL.store(sig, Ordering::SeqCst);
    } else if !DEFER.load(Ordering::SeqCst) {
        // SAFETY: _exit is async-signal-safe and takes any status.
        unsafe { libc::_exit(128 + sig) };
    }
    if n > 1 {
        return;
    }
    let msg: &[u8] =
        b"\ndoie: interrupted: finishing this episode, then writing a checkpoint (signal again to quit at once)\n";
    #[cfg(target_os = "linux")]
    // SAFETY: __errno_location returns this thread's errno, valid for the thread's life.
    let saved = unsafe { *libc::__errno_location() };
    // SAFETY: write(2) on stderr with a valid buffer and length; the result is ignored
    // as nothing can be done about it here.
    unsafe {
        libc::write(2, msg.as_ptr().cast(), msg.len());
    }
    #[cfg(target_os = "linux")]
    // SAFETY: as above.
    unsafe {
        *libc::__errno_location() = saved
    };
}

/// Installs the handler for SIGINT, SIGTERM and SIGHUP (a no-op off Unix).
pub fn install() {
    #[cfg(unix)]
    for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
        let handler = on_signal as extern "C" fn(libc::c_int);
        // SAFETY: `handler` is an `extern "C" fn(c_int)` doing only async-signal-safe
        // work; `signal` installs it for a valid signal number.
        unsafe {
            libc::signal(sig, handler as libc::sighandler_t);
        }
    }
}

/// Forwards `signal` to the child process `pid` (a sweep passing an interruption on to
/// its runs); false when it could not be sent.
pub fn forward(pid: u32, signal: i32) -> bool {
    #[cfg(unix)]
    {
        let Ok(pid) = libc::pid_t::try_from(pid) else {
            return false;
        };
        // SAFETY: kill(2) with a child's pid and a valid signal number.
        unsafe { libc::kill(pid, signal) == 0 }
    }
    #[cfg(not(unix))]
    {
        let _ = (pid, signal);
        false
    }
}
