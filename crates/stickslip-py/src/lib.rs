//! Thin pyo3 bindings of stickslip-core: `stickslip._native`.
//!
//! Parameters arrive as the Python package's dataclasses (read by attribute),
//! results leave as dicts of numpy arrays that own the Rust buffers (no copy).
//! Every simulation runs with the GIL released; errors become ValueError
//! (bad input), `SimulationDiverged`, KeyboardInterrupt (cancelled) or
//! RuntimeError; a Rust panic becomes a RuntimeError, never a crash.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Duration;

use numpy::{IntoPyArray, PyArrayMethods};
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use stickslip_core as core;
use stickslip_core::{BitRock, DrillString, Error, Params, Section, StickLaw};

pyo3::create_exception!(_native, SimulationDiverged, PyRuntimeError, "The simulation state became non-finite.");

fn to_py_err(e: Error) -> PyErr {
    match e {
        Error::InvalidParameter { .. } | Error::UnstableTimeStep { .. } => PyValueError::new_err(e.to_string()),
        Error::Diverged { .. } => SimulationDiverged::new_err(e.to_string()),
        Error::Cancelled => PyKeyboardInterrupt::new_err("cancelled"),
        Error::Numerical(_) => PyRuntimeError::new_err(e.to_string()),
    }
}

/// Run `f` without the GIL, turning a panic into a RuntimeError.
fn run_detached<T: Send>(py: Python<'_>, f: impl FnOnce() -> core::Result<T> + Send) -> PyResult<T> {
    let r = py.detach(|| catch_unwind(AssertUnwindSafe(f)));
    match r {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(to_py_err(e)),
        Err(_) => Err(PyRuntimeError::new_err("internal error in stickslip-core (a Rust panic); please report it")),
    }
}

fn f64_attr(o: &Bound<'_, PyAny>, name: &str, field: &str) -> PyResult<f64> {
    o.getattr(name)?.extract::<f64>().map_err(|_| {
        PyValueError::new_err(format!("{field} must be a real number, got {}", repr(&o.getattr(name).unwrap())))
    })
}

fn int_attr(o: &Bound<'_, PyAny>, name: &str, field: &str, lo: i64, hi: i64) -> PyResult<i64> {
    let v = o.getattr(name)?;
    let n: i64 = v
        .extract::<i64>()
        .map_err(|_| PyValueError::new_err(format!("{field} must be an integer, got {}", repr(&v))))?;
    if n < lo || n > hi {
        return Err(PyValueError::new_err(format!("{field} = {n} is invalid: must be an integer in [{lo}, {hi}]")));
    }
    Ok(n)
}

fn repr(o: &Bound<'_, PyAny>) -> String {
    o.repr().map(|r| r.to_string()).unwrap_or_else(|_| "?".into())
}

fn section_from(o: &Bound<'_, PyAny>, prefix: &str) -> PyResult<Section> {
    let f = |n: &str| format!("{prefix}{n}");
    Ok(Section {
        length_m: f64_attr(o, "length_m", &f("length_m"))?,
        outer_diameter_m: f64_attr(o, "outer_diameter_m", &f("outer_diameter_m"))?,
        inner_diameter_m: f64_attr(o, "inner_diameter_m", &f("inner_diameter_m"))?,
        density_kg_m3: f64_attr(o, "density_kg_m3", &f("density_kg_m3"))?,
        shear_modulus_pa: f64_attr(o, "shear_modulus_pa", &f("shear_modulus_pa"))?,
        n_elements: int_attr(o, "n_elements", &f("n_elements"), 1, 100_000)? as usize,
    })
}

fn string_from(o: &Bound<'_, PyAny>, prefix: &str) -> PyResult<DrillString> {
    let secs = o.getattr("sections")?;
    let mut sections = Vec::new();
    for (i, s) in secs.try_iter()?.enumerate() {
        sections.push(section_from(&s?, &format!("{prefix}sections[{i}]."))?);
    }
    Ok(DrillString {
        sections,
        tip_inertia_kg_m2: f64_attr(o, "tip_inertia_kg_m2", &format!("{prefix}tip_inertia_kg_m2"))?,
    })
}

fn bit_from(o: &Bound<'_, PyAny>, prefix: &str) -> PyResult<BitRock> {
    let f = |n: &str| format!("{prefix}{n}");
    let law: String = o.getattr("stick_law")?.extract().map_err(|_| {
        PyValueError::new_err(format!("{} must be 'paper' or 'karnopp'", f("stick_law")))
    })?;
    let stick_law = StickLaw::from_name(&law).map_err(|_| {
        PyValueError::new_err(format!("{} = {law:?} is invalid: must be 'paper' or 'karnopp'", f("stick_law")))
    })?;
    Ok(BitRock {
        cutting_torque_nm: f64_attr(o, "cutting_torque_nm", &f("cutting_torque_nm"))?,
        cutting_ripple_nm: f64_attr(o, "cutting_ripple_nm", &f("cutting_ripple_nm"))?,
        n_cutters: f64_attr(o, "n_cutters", &f("n_cutters"))?,
        wob_n: f64_attr(o, "wob_n", &f("wob_n"))?,
        bit_radius_m: f64_attr(o, "bit_radius_m", &f("bit_radius_m"))?,
        mu_static: f64_attr(o, "mu_static", &f("mu_static"))?,
        mu_sb: f64_attr(o, "mu_sb", &f("mu_sb"))?,
        mu_cb: f64_attr(o, "mu_cb", &f("mu_cb"))?,
        gamma_b_s_per_rad: f64_attr(o, "gamma_b_s_per_rad", &f("gamma_b_s_per_rad"))?,
        stick_band_rad_s: f64_attr(o, "stick_band_rad_s", &f("stick_band_rad_s"))?,
        noise_intensity: f64_attr(o, "noise_intensity", &f("noise_intensity"))?,
        stick_law,
    })
}

fn params_from(o: &Bound<'_, PyAny>) -> PyResult<Params> {
    Ok(Params {
        string: string_from(&o.getattr("string")?, "string.")?,
        bit: bit_from(&o.getattr("bit")?, "bit.")?,
        rock_speed_rad_s: f64_attr(o, "rock_speed_rad_s", "rock_speed_rad_s")?,
        alpha_per_s: f64_attr(o, "alpha_per_s", "alpha_per_s")?,
        beta_s: f64_attr(o, "beta_s", "beta_s")?,
        dt_s: f64_attr(o, "dt_s", "dt_s")?,
        duration_s: f64_attr(o, "duration_s", "duration_s")?,
    })
}

/// Validate a `Section` (field names unprefixed).
#[pyfunction]
fn check_section(o: &Bound<'_, PyAny>) -> PyResult<()> {
    section_from(o, "")?.validate_with("").map_err(to_py_err)
}

/// Validate a `DrillString`.
#[pyfunction]
fn check_string(o: &Bound<'_, PyAny>) -> PyResult<()> {
    string_from(o, "")?.validate_with("").map_err(to_py_err)
}

/// Validate a `BitRock`.
#[pyfunction]
fn check_bit(o: &Bound<'_, PyAny>) -> PyResult<()> {
    bit_from(o, "")?.validate_with("").map_err(to_py_err)
}

/// Validate a `Params` completely, including the time step's stability.
#[pyfunction]
fn check_params(py: Python<'_>, o: &Bound<'_, PyAny>) -> PyResult<()> {
    let p = params_from(o)?;
    run_detached(py, move || p.validate())
}

/// (2/ω_max in s, ω_max in rad/s) of the clamped string.
#[pyfunction]
fn stability_limit(py: Python<'_>, o: &Bound<'_, PyAny>) -> PyResult<(f64, f64)> {
    let p = params_from(o)?;
    run_detached(py, move || p.stability_limit())
}

/// Natural frequencies (rad/s), mode shapes [dof, mode] and node depths (m) of
/// the string clamped at the top.
#[pyfunction]
fn modes<'py>(py: Python<'py>, o: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
    let s = string_from(o, "")?;
    let depths = s.node_depths_m();
    let m = run_detached(py, move || s.modes_clamped())?;
    let n = m.omega_rad_s.len();
    // nalgebra is column-major: row-major [dof][mode] is its transpose's storage
    let shapes: Vec<f64> = m.shapes.transpose().as_slice().to_vec();
    let d = PyDict::new(py);
    d.set_item("omega_rad_s", m.omega_rad_s.into_pyarray(py))?;
    d.set_item("shapes", shapes.into_pyarray(py).reshape([n, n])?)?;
    d.set_item("node_depth_m", depths.into_pyarray(py))?;
    Ok(d)
}

fn events_into<'py>(py: Python<'py>, d: &Bound<'py, PyDict>, e: core::Events) -> PyResult<()> {
    d.set_item("event_sample", e.sample.into_pyarray(py))?;
    d.set_item("event_entering", e.entering.into_pyarray(py))?;
    d.set_item("event_time_s", e.time_s.into_pyarray(py))?;
    d.set_item("event_displacement_rad", e.displacement_rad.into_pyarray(py))?;
    Ok(())
}

/// One sample path from rest; see `stickslip.simulate`.
#[pyfunction]
#[pyo3(signature = (params, seed, record_every, min_phase_s, paper_stick_band_rad_s))]
fn simulate<'py>(
    py: Python<'py>,
    params: &Bound<'py, PyAny>,
    seed: u64,
    record_every: usize,
    min_phase_s: f64,
    paper_stick_band_rad_s: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let p = params_from(params)?;
    let opts = core::SimOptions { record_every, min_phase_s, paper_stick_band_rad_s };
    let tr = run_detached(py, move || core::simulate(&p, seed, &opts))?;
    let d = PyDict::new(py);
    d.set_item("t_s", tr.t_s.into_pyarray(py))?;
    d.set_item("bit_displacement_rad", tr.bit_displacement_rad.into_pyarray(py))?;
    d.set_item("bit_relative_velocity_rad_s", tr.bit_relative_velocity_rad_s.into_pyarray(py))?;
    d.set_item("stuck", tr.stuck.into_pyarray(py))?;
    d.set_item("bit_torque_nm", tr.bit_torque_nm.into_pyarray(py))?;
    d.set_item("surface_torque_nm", tr.surface_torque_nm.into_pyarray(py))?;
    events_into(py, &d, tr.events)?;
    Ok(d)
}

/// Monte Carlo; see `stickslip.monte_carlo`. `progress(done_samples)` is
/// called about every 0.2 s from the calling thread while the workers run
/// without the GIL; an exception it raises (or Ctrl-C) cancels the run.
#[pyfunction]
#[pyo3(signature = (params, n_samples, seed, record_every, snapshot_times_s, pdf_grid, path_window_s, min_phase_s, paper_stick_band_rad_s, progress=None))]
#[allow(clippy::too_many_arguments)]
fn monte_carlo<'py>(
    py: Python<'py>,
    params: &Bound<'py, PyAny>,
    n_samples: usize,
    seed: u64,
    record_every: usize,
    snapshot_times_s: Vec<f64>,
    pdf_grid: Option<(f64, f64, usize, f64, f64, usize)>,
    path_window_s: Option<(f64, f64)>,
    min_phase_s: f64,
    paper_stick_band_rad_s: f64,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let p = params_from(params)?;
    let opts = core::McOptions {
        n_samples,
        seed,
        record_every,
        snapshot_times_s,
        pdf_grid: pdf_grid.map(|(a, b, c, d, e, f)| core::PdfGrid {
            q_min_rad: a,
            q_max_rad: b,
            n_q: c,
            u_min_rad_s: d,
            u_max_rad_s: e,
            n_u: f,
        }),
        path_window_s,
        min_phase_s,
        paper_stick_band_rad_s,
    };
    let done = AtomicUsize::new(0);
    let cancel = AtomicBool::new(false);
    let finished = AtomicBool::new(false);
    let (r, cb_err) = std::thread::scope(|scope| {
        let worker = scope.spawn(|| {
            let r = catch_unwind(AssertUnwindSafe(|| core::monte_carlo(&p, &opts, &done, &cancel)));
            finished.store(true, Ordering::Release);
            r
        });
        let mut cb_err: Option<PyErr> = None;
        while !finished.load(Ordering::Acquire) {
            py.detach(|| {
                let mut waited = 0;
                while waited < 200 && !finished.load(Ordering::Acquire) {
                    std::thread::sleep(Duration::from_millis(5));
                    waited += 5;
                }
            });
            if cb_err.is_none() {
                let res = py.check_signals().and_then(|_| match &progress {
                    Some(cb) => cb.call1((done.load(Ordering::Relaxed),)).map(|_| ()),
                    None => Ok(()),
                });
                if let Err(e) = res {
                    cancel.store(true, Ordering::Relaxed);
                    cb_err = Some(e);
                }
            }
        }
        let r = py.detach(|| worker.join());
        (r, cb_err)
    });
    if let Some(e) = cb_err {
        return Err(e);
    }
    let res = match r {
        Ok(Ok(Ok(v))) => v,
        Ok(Ok(Err(e))) => return Err(to_py_err(e)),
        _ => return Err(PyRuntimeError::new_err("internal error in stickslip-core (a Rust panic); please report it")),
    };
    if let Some(cb) = &progress {
        cb.call1((res.n_samples,))?;
    }
    let n = res.n_samples;
    let ns = res.snapshot_t_s.len();
    let npt = res.path_t_s.len();
    let d = PyDict::new(py);
    d.set_item("n_samples", n)?;
    d.set_item("t_s", res.t_s.into_pyarray(py))?;
    d.set_item("mean_displacement_rad", res.mean_displacement_rad.into_pyarray(py))?;
    d.set_item("std_displacement_rad", res.std_displacement_rad.into_pyarray(py))?;
    d.set_item("mean_relative_velocity_rad_s", res.mean_relative_velocity_rad_s.into_pyarray(py))?;
    d.set_item("std_relative_velocity_rad_s", res.std_relative_velocity_rad_s.into_pyarray(py))?;
    d.set_item("stuck_fraction", res.stuck_fraction.into_pyarray(py))?;
    d.set_item("snapshot_t_s", res.snapshot_t_s.into_pyarray(py))?;
    d.set_item("snapshot_displacement_rad", res.snapshot_displacement_rad.into_pyarray(py).reshape([ns, n])?)?;
    d.set_item(
        "snapshot_relative_velocity_rad_s",
        res.snapshot_relative_velocity_rad_s.into_pyarray(py).reshape([ns, n])?,
    )?;
    d.set_item("snapshot_stuck", res.snapshot_stuck.into_pyarray(py).reshape([ns, n])?)?;
    if let Some(g) = &opts.pdf_grid {
        d.set_item("pdf_slip", res.pdf_slip.into_pyarray(py).reshape([ns, g.n_q, g.n_u])?)?;
        d.set_item("pdf_stick", res.pdf_stick.into_pyarray(py).reshape([ns, g.n_q])?)?;
    }
    events_into(py, &d, res.events)?;
    d.set_item("path_t_s", res.path_t_s.into_pyarray(py))?;
    d.set_item("path_displacement_rad", res.path_displacement_rad.into_pyarray(py).reshape([n, npt])?)?;
    d.set_item(
        "path_relative_velocity_rad_s",
        res.path_relative_velocity_rad_s.into_pyarray(py).reshape([n, npt])?,
    )?;
    Ok(d)
}

/// The number of samples stepped together in SIMD lanes and per parallel task.
#[pyfunction]
fn layout() -> (usize, usize) {
    (core::montecarlo::LANES, core::montecarlo::CHUNK)
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("SimulationDiverged", m.py().get_type::<SimulationDiverged>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(check_section, m)?)?;
    m.add_function(wrap_pyfunction!(check_string, m)?)?;
    m.add_function(wrap_pyfunction!(check_bit, m)?)?;
    m.add_function(wrap_pyfunction!(check_params, m)?)?;
    m.add_function(wrap_pyfunction!(stability_limit, m)?)?;
    m.add_function(wrap_pyfunction!(modes, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(monte_carlo, m)?)?;
    m.add_function(wrap_pyfunction!(layout, m)?)?;
    Ok(())
}
