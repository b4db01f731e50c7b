//! Running core work without the GIL: panics become PanicError (a RuntimeError), and long
//! work watches for Ctrl-C (the calling thread checks Python's signals while
//! a worker thread computes, and sets the work's cancellation flag). Python runs its signal
//! handlers only on the main thread, so a call made on another thread also watches a
//! process-wide count of SIGINTs (see [`sigint`]): a Ctrl-C cancels every long call of the
//! process, in whatever thread, each raising KeyboardInterrupt.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;
use stickslip_core as core;

use crate::errors::{panic_message, panicked, to_py_err};

/// How often the calling thread looks at Python's signals while work runs.
pub const SIGNAL_POLL: Duration = Duration::from_millis(50);

/// Work below this many FE steps × DOFs runs on the calling thread without
/// watching for signals (a thread hand-off costs more than such work).
pub const INTERRUPTIBLE_WORK: f64 = 2.0e7;

/// How many SIGINTs the process has received since a call off the main thread first watched.
static SIGINTS: AtomicU64 = AtomicU64::new(0);

/// Counting SIGINTs: a C-level handler that adds one to [`SIGINTS`] and then calls the handler it
/// replaced (Python's, so Ctrl-C still raises KeyboardInterrupt in the main thread). Installed by
/// the first long call made off the main thread, and again by a later one should Python's
/// `signal.signal` have replaced it since; never over SIG_DFL (the signal ends the process) or
/// SIG_IGN (the process ignores Ctrl-C, and so do the calls).
#[cfg(unix)]
pub mod sigint {
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

    static PREV: AtomicUsize = AtomicUsize::new(0);
    static PREV_SIGINFO: AtomicBool = AtomicBool::new(false);

    extern "C" fn on_sigint(sig: libc::c_int, info: *mut libc::siginfo_t, ctx: *mut libc::c_void) {
        super::SIGINTS.fetch_add(1, Ordering::SeqCst);
        let prev = PREV.load(Ordering::SeqCst);
        if prev == libc::SIG_DFL || prev == libc::SIG_IGN {
            return;
        }
        // SAFETY: `prev` is the handler sigaction reported, of the kind its flags say
        unsafe {
            if PREV_SIGINFO.load(Ordering::SeqCst) {
                let f: extern "C" fn(libc::c_int, *mut libc::siginfo_t, *mut libc::c_void) = std::mem::transmute(prev);
                f(sig, info, ctx)
            } else {
                let f: extern "C" fn(libc::c_int) = std::mem::transmute(prev);
                f(sig)
            }
        }
    }

    /// Install the counting handler in front of the current one (called with the GIL held, so
    /// never twice at once). False when SIGINT is at SIG_DFL or SIG_IGN (nothing to watch).
    pub fn install() -> bool {
        let ours = on_sigint as extern "C" fn(libc::c_int, *mut libc::siginfo_t, *mut libc::c_void) as usize;
        // SAFETY: plain sigaction calls on owned, zero-initialised structs
        unsafe {
            let mut cur: libc::sigaction = std::mem::zeroed();
            if libc::sigaction(libc::SIGINT, std::ptr::null(), &mut cur) != 0 {
                return false;
            }
            if cur.sa_sigaction == ours {
                return true;
            }
            if cur.sa_sigaction == libc::SIG_DFL || cur.sa_sigaction == libc::SIG_IGN {
                return false;
            }
            // ours is not installed now, so no handler reads these while they change
            PREV_SIGINFO.store(cur.sa_flags & libc::SA_SIGINFO != 0, Ordering::SeqCst);
            PREV.store(cur.sa_sigaction, Ordering::SeqCst);
            let mut new = cur;
            new.sa_sigaction = ours;
            new.sa_flags = cur.sa_flags | libc::SA_SIGINFO;
            libc::sigaction(libc::SIGINT, &new, std::ptr::null_mut()) == 0
        }
    }
}

/// On a thread other than Python's main thread (where Python's handlers never run): install
/// the SIGINT counter and return the count now, to be watched.
fn watch_sigints(py: Python<'_>) -> Option<u64> {
    let threading = py.import("threading").ok()?;
    let main = threading.call_method0("main_thread").ok()?;
    let current = threading.call_method0("current_thread").ok()?;
    if main.is(&current) {
        return None;
    }
    #[cfg(unix)]
    {
        let count = SIGINTS.load(Ordering::SeqCst);
        sigint::install().then_some(count)
    }
    #[cfg(not(unix))]
    None
}

/// Run `f` without the GIL on the calling thread (short work).
pub fn run_detached<T: Send>(py: Python<'_>, f: impl FnOnce() -> core::Result<T> + Send) -> PyResult<T> {
    match py.detach(|| catch_unwind(AssertUnwindSafe(f))) {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(to_py_err(py, e)),
        Err(p) => Err(panicked(py, &panic_message(&*p))),
    }
}

/// Run `f(cancel)` on a worker thread while this thread, every [`SIGNAL_POLL`],
/// checks Python's signals and calls `tick` (e.g. a progress callback); a
/// signal or an error from `tick` sets `cancel`, and once the worker has
/// stopped that error is raised (KeyboardInterrupt for Ctrl-C).
pub fn run_interruptible<T: Send>(
    py: Python<'_>,
    f: impl FnOnce(&AtomicBool) -> core::Result<T> + Send,
    mut tick: impl FnMut(Python<'_>) -> PyResult<()>,
) -> PyResult<T> {
    let cancel = AtomicBool::new(false);
    let sigints = watch_sigints(py);
    let (tx, rx) = mpsc::channel::<()>();
    let (r, first_err) = std::thread::scope(|scope| {
        let cancel = &cancel;
        let worker = scope.spawn(move || {
            let r = catch_unwind(AssertUnwindSafe(|| f(cancel)));
            let _ = tx.send(());
            r
        });
        let mut first_err: Option<PyErr> = None;
        let mut rx = rx;
        loop {
            // the receiver moves in and out of the detached closure (it is Send, not Sync)
            let (r, back) = py.detach(move || (rx.recv_timeout(SIGNAL_POLL), rx));
            rx = back;
            if !matches!(r, Err(mpsc::RecvTimeoutError::Timeout)) {
                break;
            }
            if first_err.is_none() && sigints.is_some_and(|n| SIGINTS.load(Ordering::SeqCst) != n) {
                cancel.store(true, Ordering::Relaxed);
                first_err = Some(PyKeyboardInterrupt::new_err(
                    "the process received SIGINT (Ctrl-C): this call, running off the main thread, was cancelled",
                ));
            }
            if first_err.is_none() {
                if let Err(e) = py.check_signals().and_then(|_| tick(py)) {
                    cancel.store(true, Ordering::Relaxed);
                    first_err = Some(e);
                }
            }
        }
        (py.detach(|| worker.join()), first_err)
    });
    if let Some(e) = first_err {
        return Err(e);
    }
    match r {
        Ok(Ok(Ok(v))) => Ok(v),
        Ok(Ok(Err(e))) => Err(to_py_err(py, e)),
        Ok(Err(p)) | Err(p) => Err(panicked(py, &panic_message(&*p))),
    }
}

/// [`run_interruptible`] for large work, [`run_detached`] for small.
pub fn run_work<T: Send>(
    py: Python<'_>,
    work: f64,
    f: impl FnOnce(&AtomicBool) -> core::Result<T> + Send,
) -> PyResult<T> {
    if work < INTERRUPTIBLE_WORK {
        run_detached(py, || f(&core::NEVER))
    } else {
        run_interruptible(py, f, |_| Ok(()))
    }
}

/// Run `f`, which cannot be cancelled, on a thread of its own; on Ctrl-C
/// return KeyboardInterrupt at once and let the thread finish in the background
/// (its result is dropped), so the process stays usable.
pub fn run_abandonable<T: Send + 'static>(
    py: Python<'_>,
    f: impl FnOnce() -> core::Result<T> + Send + 'static,
) -> PyResult<T> {
    let sigints = watch_sigints(py);
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let r = catch_unwind(AssertUnwindSafe(f));
        let _ = tx.send(r);
    });
    let mut rx = rx;
    loop {
        let (r, back) = py.detach(move || (rx.recv_timeout(SIGNAL_POLL), rx));
        rx = back;
        match r {
            Ok(Ok(Ok(v))) => return Ok(v),
            Ok(Ok(Err(e))) => return Err(to_py_err(py, e)),
            Ok(Err(p)) => return Err(panicked(py, &panic_message(&*p))),
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                return Err(panicked(py, "the worker thread ended without a result"))
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {
                if sigints.is_some_and(|n| SIGINTS.load(Ordering::SeqCst) != n) {
                    return Err(PyKeyboardInterrupt::new_err(
                        "the process received SIGINT (Ctrl-C): this call, running off the main thread, was abandoned",
                    ));
                }
                py.check_signals()?
            }
        }
    }
}
