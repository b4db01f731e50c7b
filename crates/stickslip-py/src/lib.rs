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

use numpy::{IntoPyArray, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyReadwriteArray1, PyReadwriteArray2};
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use stickslip_core as core;
use stickslip_core::env::{
    DriveMode, EnvConfig, IntervalOut, Observation, RateOfPenetration, ResetSpec, RewardWeights, TopDrive,
};
use stickslip_core::kernel::Friction;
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

/// ω_max (rad/s) of the string clamped at the top, in O(n) (Sturm bisection).
#[pyfunction]
fn omega_max(py: Python<'_>, o: &Bound<'_, PyAny>) -> PyResult<f64> {
    let s = string_from(o, "")?;
    run_detached(py, move || s.omega_max_clamped())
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


fn str_attr(o: &Bound<'_, PyAny>, name: &str, field: &str) -> PyResult<String> {
    o.getattr(name)?
        .extract::<String>()
        .map_err(|_| PyValueError::new_err(format!("{field} must be a string")))
}

fn drive_from(o: &Bound<'_, PyAny>, prefix: &str) -> PyResult<TopDrive> {
    let f = |n: &str| format!("{prefix}{n}");
    let mode = str_attr(o, "mode", &f("mode"))?;
    Ok(TopDrive {
        mode: DriveMode::from_name(&mode).map_err(|_| {
            PyValueError::new_err(format!("{} = {mode:?} is invalid: must be one of {:?}", f("mode"), DriveMode::NAMES))
        })?,
        inertia_kg_m2: f64_attr(o, "inertia_kg_m2", &f("inertia_kg_m2"))?,
        torque_limit_nm: f64_attr(o, "torque_limit_nm", &f("torque_limit_nm"))?,
        stiff_kp_impedances: f64_attr(o, "stiff_kp_impedances", &f("stiff_kp_impedances"))?,
        stiff_ki_per_s2: f64_attr(o, "stiff_ki_per_s2", &f("stiff_ki_per_s2"))?,
        soft_kp_impedances: f64_attr(o, "soft_kp_impedances", &f("soft_kp_impedances"))?,
        soft_tuning_hz: f64_attr(o, "soft_tuning_hz", &f("soft_tuning_hz"))?,
        ztorque_kappa: f64_attr(o, "ztorque_kappa", &f("ztorque_kappa"))?,
        ztorque_highpass_s: f64_attr(o, "ztorque_highpass_s", &f("ztorque_highpass_s"))?,
        feedback_gain: f64_attr(o, "feedback_gain", &f("feedback_gain"))?,
        feedback_lowpass_s: f64_attr(o, "feedback_lowpass_s", &f("feedback_lowpass_s"))?,
    })
}

fn env_config_from(o: &Bound<'_, PyAny>) -> PyResult<EnvConfig> {
    let rop = o.getattr("rop")?;
    let rw = o.getattr("reward")?;
    let obs = str_attr(o, "observation", "observation")?;
    Ok(EnvConfig {
        string: string_from(&o.getattr("string")?, "string.")?,
        bit: bit_from(&o.getattr("bit")?, "bit.")?,
        alpha_per_s: f64_attr(o, "alpha_per_s", "alpha_per_s")?,
        beta_s: f64_attr(o, "beta_s", "beta_s")?,
        dt_s: f64_attr(o, "dt_s", "dt_s")?,
        drive: drive_from(&o.getattr("drive")?, "drive.")?,
        wob_time_constant_s: f64_attr(o, "wob_time_constant_s", "wob_time_constant_s")?,
        rop: RateOfPenetration {
            bit_diameter_m: f64_attr(&rop, "bit_diameter_m", "rop.bit_diameter_m")?,
            depth_of_cut_ref_m: f64_attr(&rop, "depth_of_cut_ref_m", "rop.depth_of_cut_ref_m")?,
            wob_ref_n: f64_attr(&rop, "wob_ref_n", "rop.wob_ref_n")?,
            wob_threshold_n: f64_attr(&rop, "wob_threshold_n", "rop.wob_threshold_n")?,
        },
        control_interval_s: f64_attr(o, "control_interval_s", "control_interval_s")?,
        speed_min_rad_s: f64_attr(o, "speed_min_rad_s", "speed_min_rad_s")?,
        speed_max_rad_s: f64_attr(o, "speed_max_rad_s", "speed_max_rad_s")?,
        wob_min_n: f64_attr(o, "wob_min_n", "wob_min_n")?,
        wob_max_n: f64_attr(o, "wob_max_n", "wob_max_n")?,
        noise_correlation_s: f64_attr(o, "noise_correlation_s", "noise_correlation_s")?,
        observation: Observation::from_name(&obs).map_err(|_| {
            PyValueError::new_err(format!("observation = {obs:?} is invalid: must be 'full' or 'surface'"))
        })?,
        downhole_delay_s: f64_attr(o, "downhole_delay_s", "downhole_delay_s")?,
        downhole_period_s: f64_attr(o, "downhole_period_s", "downhole_period_s")?,
        reward: RewardWeights {
            rop: f64_attr(&rw, "rop", "reward.rop")?,
            oscillation: f64_attr(&rw, "oscillation", "reward.oscillation")?,
            stick: f64_attr(&rw, "stick", "reward.stick")?,
            action_change: f64_attr(&rw, "action_change", "reward.action_change")?,
        },
        warmup_s: f64_attr(o, "warmup_s", "warmup_s")?,
        metrics_start_s: f64_attr(o, "metrics_start_s", "metrics_start_s")?,
    })
}

/// Validate an `EnvConfig` completely, including the time step's stability.
#[pyfunction]
fn check_env_config(py: Python<'_>, o: &Bound<'_, PyAny>) -> PyResult<()> {
    let c = env_config_from(o)?;
    run_detached(py, move || c.validate())
}

/// The names of the per-step info columns written by `EnvBatch.step`.
const INFO_KEYS: [&str; 12] = [
    "surface_speed_rad_s",
    "surface_torque_nm",
    "motor_torque_nm",
    "bit_speed_rad_s",
    "bit_speed_min_rad_s",
    "bit_speed_max_rad_s",
    "bit_torque_nm",
    "stuck_fraction",
    "wob_n",
    "rop_m_s",
    "mse_pa",
    "surface_torque_max_nm",
];

fn info_row(o: &IntervalOut) -> [f64; 12] {
    [
        o.surface_speed_mean,
        o.surface_torque_mean,
        o.motor_torque_mean,
        o.bit_speed_mean,
        o.bit_speed_min,
        o.bit_speed_max,
        o.bit_torque_mean,
        o.stuck_fraction,
        o.wob,
        o.rop_m_s,
        o.mse_pa,
        o.surface_torque_max,
    ]
}

/// The names of the episode metrics written by `EnvBatch.episode`.
const EPISODE_KEYS: [&str; 10] = [
    "severity_index",
    "severity_index_range",
    "stick_fraction",
    "mean_rop_m_s",
    "bit_speed_mean_rad_s",
    "bit_speed_min_rad_s",
    "bit_speed_max_rad_s",
    "depth_m",
    "mse_pa",
    "surface_torque_max_nm",
];

/// `num_envs` drilling environments stepped in Rust (one control interval per
/// `step`, all environments in parallel, the GIL released). The Python classes
/// of `stickslip.env` and `stickslip.vector` wrap it.
#[pyclass(module = "stickslip._native")]
struct EnvBatch {
    inner: core::env::EnvBatch,
    num_envs: usize,
    obs_dim: usize,
    outs: Vec<IntervalOut>,
    actions: Vec<[f64; 2]>,
}

#[pymethods]
impl EnvBatch {
    #[new]
    fn new(py: Python<'_>, config: &Bound<'_, PyAny>, num_envs: i64) -> PyResult<Self> {
        let c = env_config_from(config)?;
        if !(1..=1_000_000).contains(&num_envs) {
            return Err(PyValueError::new_err(format!(
                "num_envs = {num_envs} is invalid: must be an integer in [1, 1000000]"
            )));
        }
        let n = num_envs as usize;
        let obs_dim = c.obs_dim();
        let inner = run_detached(py, move || core::env::EnvBatch::new(&c, n))?;
        Ok(EnvBatch { inner, num_envs: n, obs_dim, outs: vec![IntervalOut::default(); n], actions: vec![[0.0; 2]; n] })
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.num_envs
    }
    #[getter]
    fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    #[getter]
    fn steps_per_interval(&self) -> usize {
        self.inner.model().steps_per_interval
    }
    #[getter]
    fn info_keys(&self) -> Vec<&'static str> {
        INFO_KEYS.to_vec()
    }
    #[getter]
    fn episode_keys(&self) -> Vec<&'static str> {
        EPISODE_KEYS.to_vec()
    }
    /// (speed rad/s, WOB N) commanded by an action.
    fn setpoints(&self, a0: f64, a1: f64) -> (f64, f64) {
        self.inner.model().setpoints([a0, a1])
    }

    /// Reset environments `idx` (warm-ups in parallel, GIL released).
    /// `friction` rows are (mu_static, mu_sb, mu_cb, gamma_b); writes the
    /// first observations into rows `idx` of `obs` and info into rows of `info`.
    #[allow(clippy::too_many_arguments)]
    fn reset(
        &mut self,
        py: Python<'_>,
        idx: PyReadonlyArray1<'_, i64>,
        seeds: PyReadonlyArray1<'_, u64>,
        warm_actions: PyReadonlyArray2<'_, f64>,
        friction: PyReadonlyArray2<'_, f64>,
        mut obs: PyReadwriteArray2<'_, f32>,
        mut info: PyReadwriteArray2<'_, f64>,
    ) -> PyResult<()> {
        let idx = idx.as_slice()?.to_vec();
        let seeds = seeds.as_slice()?;
        let wa = warm_actions.as_array();
        let fr = friction.as_array();
        let k = idx.len();
        if seeds.len() != k || wa.shape() != [k, 2] || fr.shape() != [k, 4] {
            return Err(PyValueError::new_err("reset: idx, seeds, warm_actions (k, 2) and friction (k, 4) must agree"));
        }
        let mut specs = Vec::with_capacity(k);
        let mut uidx = Vec::with_capacity(k);
        for j in 0..k {
            let i = idx[j];
            if i < 0 || i as usize >= self.num_envs {
                return Err(PyValueError::new_err(format!("env index {i} is out of range [0, {})", self.num_envs)));
            }
            uidx.push(i as usize);
            let a = [wa[[j, 0]], wa[[j, 1]]];
            if !a.iter().all(|x| x.is_finite() && x.abs() <= 1.0) {
                return Err(PyValueError::new_err(format!("warm action {a:?} must be finite and in [-1, 1]")));
            }
            let (mu1, mu_sb, mu_cb, gamma) = (fr[[j, 0]], fr[[j, 1]], fr[[j, 2]], fr[[j, 3]]);
            for (name, v) in [("mu_static", mu1), ("mu_sb", mu_sb), ("mu_cb", mu_cb), ("gamma_b_s_per_rad", gamma)] {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(PyValueError::new_err(format!("friction {name} = {v} is invalid: must be finite and >= 0")));
                }
            }
            specs.push(ResetSpec {
                seed: seeds[j],
                warm_action: a,
                friction: Friction { mu1, mu_cb, mu_d: mu_sb - mu_cb, gamma },
            });
        }
        let inner = &mut self.inner;
        let outs = run_detached(py, || inner.reset(&uidx, &specs))?;
        let mut obs = obs.as_array_mut();
        let mut info = info.as_array_mut();
        if obs.shape()[1] != self.obs_dim || info.shape()[1] != INFO_KEYS.len() {
            return Err(PyValueError::new_err("reset: obs or info buffer has the wrong width"));
        }
        let mut row = vec![0f32; self.obs_dim];
        for (j, &i) in uidx.iter().enumerate() {
            self.inner.observe(i, &outs[j], &mut row);
            for (c, v) in row.iter().enumerate() {
                obs[[i, c]] = *v;
            }
            for (c, v) in info_row(&outs[j]).iter().enumerate() {
                info[[i, c]] = *v;
            }
            self.outs[i] = outs[j];
        }
        Ok(())
    }

    /// One control interval of every environment with `actions` (num_envs, 2),
    /// which must be finite (they are clipped to [-1, 1] here). Writes the
    /// observations, rewards and info columns in place; returns how many
    /// action entries were clipped per environment (written into `clipped`).
    fn step(
        &mut self,
        py: Python<'_>,
        actions: PyReadonlyArray2<'_, f64>,
        mut obs: PyReadwriteArray2<'_, f32>,
        mut reward: PyReadwriteArray1<'_, f64>,
        mut info: PyReadwriteArray2<'_, f64>,
        mut clipped: PyReadwriteArray1<'_, u8>,
    ) -> PyResult<()> {
        let n = self.num_envs;
        let a = actions.as_array();
        if a.shape() != [n, 2] {
            return Err(PyValueError::new_err(format!("actions must have shape ({n}, 2), got {:?}", a.shape())));
        }
        let mut clipped = clipped.as_array_mut();
        for i in 0..n {
            let mut c = 0u8;
            for j in 0..2 {
                let x = a[[i, j]];
                if !x.is_finite() {
                    return Err(PyValueError::new_err(format!("action[{i}] = [{}, {}] is not finite", a[[i, 0]], a[[i, 1]])));
                }
                let y = x.clamp(-1.0, 1.0);
                c += (y != x) as u8;
                self.actions[i][j] = y;
            }
            clipped[i] = c;
        }
        let (inner, acts, outs) = (&mut self.inner, &self.actions, &mut self.outs);
        run_detached(py, || inner.step(acts, outs))?;
        let mut obs = obs.as_array_mut();
        let mut reward = reward.as_array_mut();
        let mut info = info.as_array_mut();
        let mut row = vec![0f32; self.obs_dim];
        for i in 0..n {
            self.inner.observe(i, &self.outs[i], &mut row);
            for (c, v) in row.iter().enumerate() {
                obs[[i, c]] = *v;
            }
            reward[i] = self.outs[i].reward;
            for (c, v) in info_row(&self.outs[i]).iter().enumerate() {
                info[[i, c]] = *v;
            }
        }
        Ok(())
    }

    /// One control interval of a single environment (num_envs == 1): the fast
    /// path of `DrillStringEnv.step`. Returns (obs, reward, clipped entries, info row).
    fn step_one<'py>(
        &mut self,
        py: Python<'py>,
        a0: f64,
        a1: f64,
    ) -> PyResult<(Bound<'py, numpy::PyArray1<f32>>, f64, u8, [f64; 12])> {
        if self.num_envs != 1 {
            return Err(PyValueError::new_err("step_one needs num_envs == 1"));
        }
        if !(a0.is_finite() && a1.is_finite()) {
            return Err(PyValueError::new_err(format!("action = [{a0}, {a1}] is not finite")));
        }
        let (b0, b1) = (a0.clamp(-1.0, 1.0), a1.clamp(-1.0, 1.0));
        let clipped = (b0 != a0) as u8 + (b1 != a1) as u8;
        self.actions[0] = [b0, b1];
        let (inner, acts, outs) = (&mut self.inner, &self.actions, &mut self.outs);
        run_detached(py, || inner.step(acts, outs))?;
        let mut row = vec![0f32; self.obs_dim];
        self.inner.observe(0, &self.outs[0], &mut row);
        Ok((numpy::PyArray1::from_vec(py, row), self.outs[0].reward, clipped, info_row(&self.outs[0])))
    }

    /// The episode metrics of environment `i` so far (see `episode_keys`).
    fn episode(&self, i: usize) -> PyResult<Vec<f64>> {
        if i >= self.num_envs {
            return Err(PyValueError::new_err(format!("env index {i} is out of range [0, {})", self.num_envs)));
        }
        let e = self.inner.episode(i);
        let span = e.bit_speed_max - e.bit_speed_min;
        let (ssi, ssi_r) = if e.bit_speed_mean > 0.0 {
            (span / (2.0 * e.bit_speed_mean), span / e.bit_speed_mean)
        } else {
            (f64::INFINITY, f64::INFINITY)
        };
        Ok(vec![
            ssi,
            ssi_r,
            e.stick_fraction,
            e.mean_rop_m_s,
            e.bit_speed_mean,
            e.bit_speed_min,
            e.bit_speed_max,
            e.depth_m,
            e.mse_pa,
            e.surface_torque_max_nm,
        ])
    }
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
    m.add_function(wrap_pyfunction!(omega_max, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(monte_carlo, m)?)?;
    m.add_function(wrap_pyfunction!(layout, m)?)?;
    m.add_function(wrap_pyfunction!(check_env_config, m)?)?;
    m.add_class::<EnvBatch>()?;
    m.add("INFO_KEYS", INFO_KEYS.to_vec())?;
    m.add("EPISODE_KEYS", EPISODE_KEYS.to_vec())?;
    Ok(())
}
