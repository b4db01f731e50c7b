//! Running core work without the GIL: panics become PanicError (a RuntimeError), and long
//! work watches for Ctrl-C (the calling thread checks Python's signals while
//! a worker thread computes, and sets the work's cancellation flag).

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use pyo3::prelude::*;
use stickslip_core as core;

use crate::errors::{panic_message, panicked, to_py_err};

/// How often the calling thread looks at Python's signals while work runs.
pub const SIGNAL_POLL: Duration = Duration::from_millis(50);

/// Work below this many FE steps × DOFs runs on the calling thread without
/// watching for signals (a thread hand-off costs more than such work).
pub const INTERRUPTIBLE_WORK: f64 = 2.0e7;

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
            Err(mpsc::RecvTimeoutError::Timeout) => py.check_signals()?,
        }
    }
}
