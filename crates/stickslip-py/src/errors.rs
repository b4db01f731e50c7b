//! One Python exception per kind of core error, with the error's fields as attributes.

use pyo3::exceptions::{PyKeyboardInterrupt, PyMemoryError, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;

use stickslip_core::Error;

pyo3::create_exception!(
    _native,
    InvalidParameterError,
    PyValueError,
    "A parameter outside its allowed range: `.field`, `.value` and `.allowed` say which, what and what is allowed."
);
pyo3::create_exception!(
    _native,
    UnstableTimeStepError,
    InvalidParameterError,
    "The time step is at or above the central-difference stability limit `.limit_s` (s)."
);
pyo3::create_exception!(_native, SimulationDiverged, PyRuntimeError, "The simulation state became non-finite.");
pyo3::create_exception!(
    _native,
    NumericalError,
    PyRuntimeError,
    "A numerical failure (factorisation, eigen-solution)."
);

/// The Python exception of a core error (the GIL is held).
pub fn to_py_err(py: Python<'_>, e: Error) -> PyErr {
    let msg = e.to_string();
    let err = match &e {
        Error::InvalidParameter { .. } => InvalidParameterError::new_err(msg),
        Error::UnstableTimeStep { .. } => UnstableTimeStepError::new_err(msg),
        Error::Diverged { .. } => SimulationDiverged::new_err(msg),
        Error::OutOfMemory { .. } => PyMemoryError::new_err(msg),
        Error::Numerical(_) => NumericalError::new_err(msg),
        Error::Cancelled => PyKeyboardInterrupt::new_err("cancelled"),
        _ => PyRuntimeError::new_err(msg),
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

pub fn panicked() -> PyErr {
    PyRuntimeError::new_err("internal error in stickslip-core (a Rust panic); please report it")
}
