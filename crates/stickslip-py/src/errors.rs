//! One Python exception per kind of core error, with the error's fields as attributes.
//!
//! Every kind derives from `StickslipError` (and from the builtin it has always been:
//! `InvalidParameterError` is a `ValueError`, `SimulationDiverged`, `NumericalError`
//! and `PanicError` are `RuntimeError`s). The classes are made at import by calling
//! `type(name, bases, namespace)` with `__module__` set to this module's real name
//! (`stickslip._native`, under which Python registers the extension in `sys.modules`),
//! so pickle finds them again in another process (multiprocessing, AsyncVectorEnv,
//! Ray); their attributes live in the instance `__dict__`, which
//! `BaseException.__reduce__` carries along.

use std::any::Any;

use pyo3::exceptions::{PyException, PyKeyboardInterrupt, PyMemoryError, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};

use stickslip_core::Error;

/// The exception classes, made once per process when the module is imported.
struct Kinds {
    base: Py<PyType>,
    invalid: Py<PyType>,
    unstable: Py<PyType>,
    diverged: Py<PyType>,
    numerical: Py<PyType>,
    panic: Py<PyType>,
}

static KINDS: PyOnceLock<Kinds> = PyOnceLock::new();

/// (name, doc) of every kind, in the order of [`Kinds`]; the bases are set in [`register`].
const DOCS: [(&str, &str); 6] = [
    ("StickslipError", "The base of every error stickslip raises for a kind of core error."),
    (
        "InvalidParameterError",
        "A parameter outside its allowed range (a ValueError): `.field`, `.value` and `.allowed` say which, \
         what and what is allowed.",
    ),
    (
        "UnstableTimeStepError",
        "The time step is at or above the central-difference stability limit `.limit_s` (s); \
         `.omega_max_rad_s` is the mesh's highest natural frequency (rad/s).",
    ),
    ("SimulationDiverged", "The simulation state became non-finite at `.time_s` (s) (a RuntimeError)."),
    ("NumericalError", "A numerical failure (factorisation, eigen-solution) (a RuntimeError)."),
    ("PanicError", "An internal error: the Rust core panicked (a bug; please report it) (a RuntimeError)."),
];

fn new_kind<'py>(
    py: Python<'py>,
    module: &str,
    (name, doc): (&str, &str),
    bases: &[Bound<'py, PyType>],
) -> PyResult<Py<PyType>> {
    let ns = PyDict::new(py);
    ns.set_item("__module__", module)?;
    ns.set_item("__doc__", doc)?;
    let cls = py.get_type::<PyType>().call1((name, PyTuple::new(py, bases)?, ns))?;
    Ok(cls.cast_into::<PyType>()?.unbind())
}

/// Make the exception classes under `m`'s real name and add them to `m`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    let module = m.name()?.to_string();
    let kinds = KINDS.get_or_try_init(py, || -> PyResult<Kinds> {
        let base = new_kind(py, &module, DOCS[0], &[py.get_type::<PyException>()])?;
        let b = base.bind(py).clone();
        let invalid = new_kind(py, &module, DOCS[1], &[b.clone(), py.get_type::<PyValueError>()])?;
        let unstable = new_kind(py, &module, DOCS[2], &[invalid.bind(py).clone()])?;
        let rt = py.get_type::<PyRuntimeError>();
        let diverged = new_kind(py, &module, DOCS[3], &[b.clone(), rt.clone()])?;
        let numerical = new_kind(py, &module, DOCS[4], &[b.clone(), rt.clone()])?;
        let panic = new_kind(py, &module, DOCS[5], &[b, rt])?;
        Ok(Kinds { base, invalid, unstable, diverged, numerical, panic })
    })?;
    for (ty, (name, _)) in
        [&kinds.base, &kinds.invalid, &kinds.unstable, &kinds.diverged, &kinds.numerical, &kinds.panic]
            .into_iter()
            .zip(DOCS)
    {
        m.add(name, ty.bind(py))?;
    }
    Ok(())
}

/// An exception of class `pick(kinds)` (RuntimeError should the module not be initialised).
fn raise(py: Python<'_>, pick: impl FnOnce(&Kinds) -> &Py<PyType>, msg: String) -> PyErr {
    match KINDS.get(py) {
        Some(k) => PyErr::from_type(pick(k).bind(py).clone(), msg),
        None => PyRuntimeError::new_err(msg),
    }
}

/// The Python exception of a core error (the GIL is held).
pub fn to_py_err(py: Python<'_>, e: Error) -> PyErr {
    let msg = e.to_string();
    let err = match &e {
        Error::InvalidParameter { .. } => raise(py, |k| &k.invalid, msg),
        Error::UnstableTimeStep { .. } => raise(py, |k| &k.unstable, msg),
        Error::Diverged { .. } => raise(py, |k| &k.diverged, msg),
        Error::OutOfMemory { .. } => PyMemoryError::new_err(msg),
        Error::Numerical(_) => raise(py, |k| &k.numerical, msg),
        Error::Cancelled => PyKeyboardInterrupt::new_err("cancelled"),
        _ => raise(py, |k| &k.base, msg),
    };
    let v = err.value(py);
    let _ = match e {
        Error::InvalidParameter { field, value, allowed } => {
            v.setattr("field", field).and(v.setattr("value", value)).and(v.setattr("allowed", allowed))
        }
        Error::UnstableTimeStep { dt_s, limit_s, omega_max_rad_s } => v
            .setattr("field", "dt_s")
            .and(v.setattr("value", dt_s))
            .and(v.setattr("allowed", format!("dt_s < {limit_s} s")))
            .and(v.setattr("limit_s", limit_s))
            .and(v.setattr("omega_max_rad_s", omega_max_rad_s)),
        Error::Diverged { time_s, .. } => v.setattr("time_s", time_s),
        _ => Ok(()),
    };
    err
}

/// An InvalidParameterError for a value checked in the bindings.
pub fn invalid(py: Python<'_>, field: &str, value: f64, allowed: impl Into<String>) -> PyErr {
    to_py_err(py, Error::invalid(field, value, allowed))
}

/// A TypeError naming the field, what it must be and what it got.
pub fn wrong_type(field: &str, expected: &str, got: &Bound<'_, PyAny>) -> PyErr {
    let r = got.repr().map(|r| r.to_string()).unwrap_or_else(|_| "?".into());
    let t = got.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into());
    PyTypeError::new_err(format!("{field} must be {expected}, got {r} ({t})"))
}

/// The message of a caught panic's payload.
pub fn panic_message(payload: &(dyn Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "no message".into())
}

/// The PanicError of a caught Rust panic, naming what panicked (the GIL is held).
pub fn panicked(py: Python<'_>, what: &str) -> PyErr {
    raise(py, |k| &k.panic, format!("internal error in stickslip-core (a Rust panic: {what}); please report it"))
}

/// Panic inside the bindings' panic guard: what a bug in the core would do (for the tests).
#[pyfunction]
pub fn _panic_for_tests(py: Python<'_>) -> PyResult<()> {
    crate::work::run_detached(py, || -> stickslip_core::Result<()> { panic!("a panic raised on purpose by a test") })
}
