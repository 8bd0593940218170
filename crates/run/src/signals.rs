//! SIGINT / SIGTERM: the first asks training to stop after the current episode (or epoch), save
//! its state and exit 130 / 143; a second exits at once with that code (except in a run of
//! `chrono experiment`, see [`UNDER_EXPERIMENT`], and in the commands that write whole files
//! one after another, see [`install_single`]).
//!
//! A minimal handler on the C library's `signal` (BSD semantics on glibc and musl: the handler
//! stays installed, interrupted system calls restart) rather than a crate: all it does is store
//! the signal number in an atomic and, the second time, call `_exit`, both async-signal-safe; the
//! std library already links the C library, and the CLI adds no dependency for two symbols. The
//! library crates never see signals: the CLI's reporter turns the flag into `Flow::Stop`.
//!
//! SIGPIPE goes back to its default action (Rust ignores it, so `println!` into a closed pipe,
//! as in `chrono experiment --plan | head`, panicked with a backtrace): like every Unix tool,
//! chrono then ends quietly when its reader goes away. Files are written atomically, so a run
//! cut this way loses only what was in progress, as with SIGTERM.

use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};

/// The first signal received (0: none).
static RECEIVED: AtomicI32 = AtomicI32::new(0);

/// Whether a second signal exits at once (false in a run started by `chrono experiment`).
static SECOND_EXITS: AtomicBool = AtomicBool::new(true);

/// Set by `chrono experiment` in its runs' environment. A batch scheduler stopping a job
/// signals every process of it, and the experiment forwards the same signal to its runs: a
/// run sees it twice within milliseconds, and must take the second as the same request (save,
/// then exit), not as "exit now". The experiment itself still exits at once on a second signal,
/// and its runs then get SIGTERM from the kernel (`PR_SET_PDEATHSIG`) and save as well.
pub(crate) const UNDER_EXPERIMENT: &str = "CHRONO_UNDER_EXPERIMENT";

/// SIGINT's number (POSIX).
pub const SIGINT: i32 = 2;
/// SIGTERM's number (POSIX).
pub const SIGTERM: i32 = 15;
/// SIGPIPE's number (POSIX, the same on Linux and macOS).
#[cfg(unix)]
const SIGPIPE: i32 = 13;
/// `SIG_DFL`, the default action, as `signal` takes it (a null handler).
#[cfg(unix)]
const SIG_DFL: usize = 0;

#[cfg(unix)]
mod sys {
    use std::os::raw::c_int;

    extern "C" {
        /// `handler` is a function pointer or `SIG_DFL` (0), hence an integer here.
        pub fn signal(signum: c_int, handler: usize) -> usize;
        pub fn _exit(status: c_int) -> !;
        pub fn kill(pid: c_int, sig: c_int) -> c_int;
    }
}

#[cfg(unix)]
extern "C" fn on_signal(sig: std::os::raw::c_int) {
    if RECEIVED.compare_exchange(0, sig, Ordering::SeqCst, Ordering::SeqCst).is_err()
        && SECOND_EXITS.load(Ordering::SeqCst)
    {
        // A second signal: leave now. The files on disk are whole (rows and states are written
        // atomically), so nothing is lost but the episode in progress.
        // SAFETY: _exit is async-signal-safe and takes any status.
        unsafe { sys::_exit(128 + sig) }
    }
}

/// Install the handlers (once, at the start of a command that checks [`received`]).
pub fn install() {
    SECOND_EXITS.store(std::env::var_os(UNDER_EXPERIMENT).is_none(), Ordering::SeqCst);
    handle();
}

/// Install the handlers so that every signal, the second and later ones too, is the one
/// request to stop (once, at the start of a command that checks [`received`] between whole
/// files: `chrono report`, `chrono plot`). Such a command has no state to save and is never
/// far from its next check: exiting at once on a second signal would only cut a file short
/// and leave its temp file behind, which a stop between files never does.
pub fn install_single() {
    SECOND_EXITS.store(false, Ordering::SeqCst);
    handle();
}

/// Point SIGINT and SIGTERM at [`on_signal`], and a wait for a FIFO's reader (chrono-files) at
/// the same request.
fn handle() {
    chrono_files::set_stop_check(received);
    #[cfg(unix)]
    for sig in [SIGINT, SIGTERM] {
        // SAFETY: `on_signal` only touches an atomic and calls `_exit`.
        unsafe {
            sys::signal(sig, on_signal as extern "C" fn(std::os::raw::c_int) as usize);
        }
    }
}

/// SIGPIPE's default action back (first thing in `main`, for every command).
pub fn default_sigpipe() {
    // SAFETY: restoring the default action of a signal has no preconditions.
    #[cfg(unix)]
    unsafe {
        sys::signal(SIGPIPE, SIG_DFL);
    }
}

/// The signal that asked us to stop, if any.
pub fn received() -> Option<i32> {
    match RECEIVED.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}

/// The exit code of a run stopped by `sig` (128 + its number: 130 for SIGINT, 143 for SIGTERM).
pub fn exit_code(sig: i32) -> i32 {
    128 + sig
}

/// The signal's name for messages.
pub fn name(sig: i32) -> &'static str {
    match sig {
        SIGINT => "SIGINT",
        SIGTERM => "SIGTERM",
        _ => "a signal",
    }
}

/// Send `sig` to process `pid` (a child that may have exited already: errors are ignored).
pub fn send(pid: u32, sig: i32) {
    #[cfg(unix)]
    if let Ok(pid) = i32::try_from(pid) {
        // SAFETY: kill has no memory preconditions; a positive pid names one process.
        unsafe {
            sys::kill(pid, sig);
        }
    }
    #[cfg(not(unix))]
    let _ = (pid, sig);
}
