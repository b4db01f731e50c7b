//! The paper model: validation, modes, stability limit, `simulate`, `monte_carlo`.

use std::sync::atomic::{AtomicUsize, Ordering};

use numpy::{IntoPyArray, PyArrayMethods};
use pyo3::exceptions::{PyMemoryError, PyTypeError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PySequence};

use stickslip_core as core;
use stickslip_core::{BitRock, DrillString, Params, Section};

use crate::convert::{from_py, Field};
use crate::errors::to_py_err;
use crate::work::{run_abandonable, run_detached, run_interruptible};

/// Validate a `Section` (field names unprefixed).
#[pyfunction]
pub fn check_section(py: Python<'_>, section: &Bound<'_, PyAny>) -> PyResult<()> {
    from_py::<Section>(section)?.validate_with("").map_err(|e| to_py_err(py, e))
}

/// Validate a `DrillString`.
#[pyfunction]
pub fn check_string(py: Python<'_>, string: &Bound<'_, PyAny>) -> PyResult<()> {
    from_py::<DrillString>(string)?.validate_with("").map_err(|e| to_py_err(py, e))
}

/// Validate a `BitRock`.
#[pyfunction]
pub fn check_bit(py: Python<'_>, bit: &Bound<'_, PyAny>) -> PyResult<()> {
    from_py::<BitRock>(bit)?.validate_with("").map_err(|e| to_py_err(py, e))
}

/// Validate a `DragBit` (field names `drag_bit.*`).
#[pyfunction]
pub fn check_drag_bit(py: Python<'_>, drag_bit: &Bound<'_, PyAny>) -> PyResult<()> {
    core::rgd::DragBit::get(drag_bit, "drag_bit")?.validate().map_err(|e| to_py_err(py, e))
}

/// Validate an `AxialString` (field names `axial.*`).
#[pyfunction]
pub fn check_axial(py: Python<'_>, axial: &Bound<'_, PyAny>) -> PyResult<()> {
    core::axial::AxialString::get(axial, "axial")?.validate().map_err(|e| to_py_err(py, e))
}

/// Validate a `Hook` (field names `hook.*`).
#[pyfunction]
pub fn check_hook(py: Python<'_>, hook: &Bound<'_, PyAny>) -> PyResult<()> {
    core::axial::Hook::get(hook, "hook")?.validate().map_err(|e| to_py_err(py, e))
}

/// Validate a `Params` completely, including the time step's stability.
#[pyfunction]
pub fn check_params(py: Python<'_>, params: &Bound<'_, PyAny>) -> PyResult<()> {
    let p: Params = from_py(params)?;
    run_detached(py, move || p.validate())
}

/// (2/ω_max in s, ω_max in rad/s) of the clamped string.
#[pyfunction]
pub fn stability_limit(py: Python<'_>, params: &Bound<'_, PyAny>) -> PyResult<(f64, f64)> {
    let p: Params = from_py(params)?;
    run_detached(py, move || p.stability_limit())
}

/// ω_max (rad/s) of the string clamped at the top, in O(n) (Sturm bisection).
#[pyfunction]
pub fn omega_max(py: Python<'_>, string: &Bound<'_, PyAny>) -> PyResult<f64> {
    let s: DrillString = from_py(string)?;
    run_detached(py, move || s.omega_max_clamped())
}

/// Natural frequencies (rad/s), mode shapes [dof, mode] and node depths (m) of
/// the string clamped at the top. Ctrl-C returns at once (the dense solver
/// finishes in the background).
#[pyfunction]
pub fn modes<'py>(py: Python<'py>, string: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
    let s: DrillString = from_py(string)?;
    let depths = s.node_depths_m();
    let m = run_abandonable(py, move || s.modes_clamped())?;
    let n = m.omega_rad_s.len();
    // nalgebra is column-major: row-major [dof][mode] is its transpose's storage
    let shapes: Vec<f64> = m.shapes.transpose().as_slice().to_vec();
    let d = PyDict::new(py);
    d.set_item("omega_rad_s", m.omega_rad_s.into_pyarray(py))?;
    d.set_item("shapes", shapes.into_pyarray(py).reshape([n, n])?)?;
    d.set_item("node_depth_m", depths.into_pyarray(py))?;
    Ok(d)
}

/// `d[key] = src.field` as a NumPy array for each field listed, the key the field's own name
/// unless `as "key"` gives another (reshaped where `[dims]` follow): the names are the core's.
macro_rules! set_arrays {
    ($py:ident, $d:ident, $src:ident: $($field:ident $(as $key:literal)? $([$($dim:expr),+])?),+ $(,)?) => {
        $(
            let a = $src.$field.into_pyarray($py);
            $d.set_item(set_arrays!(@key $field $($key)?), a$(.reshape([$($dim),+])?)?)?;
        )+
    };
    (@key $field:ident) => { stringify!($field) };
    (@key $field:ident $key:literal) => { $key };
}

fn events_into<'py>(py: Python<'py>, d: &Bound<'py, PyDict>, e: core::Events) -> PyResult<()> {
    set_arrays!(py, d, e: sample as "event_sample", entering as "event_entering", time_s as "event_time_s",
        displacement_rad as "event_displacement_rad");
    Ok(())
}

/// One sample path from rest; see `stickslip.simulate`. Ctrl-C raises KeyboardInterrupt.
#[pyfunction]
#[pyo3(signature = (params, seed, record_every, min_phase_s, paper_stick_band_rad_s))]
pub fn simulate<'py>(
    py: Python<'py>,
    params: &Bound<'py, PyAny>,
    seed: u64,
    record_every: usize,
    min_phase_s: f64,
    paper_stick_band_rad_s: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let p: Params = from_py(params)?;
    if p.bit_model == core::BitModel::Rgd {
        return simulate_rgd(py, p, seed, record_every);
    }
    let opts = core::SimOptions { record_every, min_phase_s, paper_stick_band_rad_s };
    let tr = run_interruptible(py, |cancel| core::simulate_with(&p, seed, &opts, cancel), |_| Ok(()))?;
    let d = PyDict::new(py);
    set_arrays!(py, d, tr: t_s, bit_displacement_rad, bit_relative_velocity_rad_s, stuck, bit_torque_nm,
        surface_torque_nm);
    events_into(py, &d, tr.events)?;
    Ok(d)
}

/// One coupled (RGD) sample path: the torsional keys of `simulate` (the bit's twist, its rotary
/// speed, stuck, bit and surface torque, the stick events from the stick decisions) and the
/// axial ones.
fn simulate_rgd(py: Python<'_>, p: Params, seed: u64, record_every: usize) -> PyResult<Bound<'_, PyDict>> {
    let tr = run_interruptible(py, |cancel| core::rgd::simulate_rgd_with(&p, seed, record_every, cancel), |_| Ok(()))?;
    let d = PyDict::new(py);
    // under the keys of `simulate`'s paper-bit path
    set_arrays!(py, d, tr: t_s, bit_twist_rad as "bit_displacement_rad",
        bit_speed_rad_s as "bit_relative_velocity_rad_s", stuck, bit_torque_nm, surface_torque_nm);
    // the stick events (every stick decision's change, at its step), in time order
    let mut ev: Vec<(f64, bool, f64)> =
        tr.stick_start_time_s.iter().zip(&tr.stick_start_twist_rad).map(|(&t, &q)| (t, true, q)).collect();
    ev.extend(tr.stick_end_time_s.iter().zip(&tr.stick_end_twist_rad).map(|(&t, &q)| (t, false, q)));
    ev.sort_by(|a, b| a.0.total_cmp(&b.0));
    d.set_item("event_sample", vec![0u32; ev.len()].into_pyarray(py))?;
    d.set_item("event_entering", ev.iter().map(|x| x.1).collect::<Vec<_>>().into_pyarray(py))?;
    d.set_item("event_time_s", ev.iter().map(|x| x.0).collect::<Vec<_>>().into_pyarray(py))?;
    d.set_item("event_displacement_rad", ev.iter().map(|x| x.2).collect::<Vec<_>>().into_pyarray(py))?;
    set_arrays!(py, d, tr: bit_depth_m, bit_axial_speed_m_s, depth_of_cut_m, wob_n, hook_load_n, contact,
        contact_loss_time_s);
    Ok(d)
}

/// Monte Carlo; see `stickslip.monte_carlo`. `progress(done_samples)` is
/// called every 50 ms from the calling thread while the workers run without
/// the GIL; an exception it raises (or Ctrl-C) cancels the run.
/// A Monte Carlo's options as Python passes them: `(n_samples, seed, record_every,
/// snapshot_times_s, pdf_grid, path_window_s, min_phase_s, paper_stick_band_rad_s)`,
/// `pdf_grid` as `(q_min, q_max, n_q, u_min, u_max, n_u)` or None.
pub type McArgs =
    (usize, u64, usize, Vec<f64>, Option<(f64, f64, usize, f64, f64, usize)>, Option<(f64, f64)>, f64, f64);

/// The options of a Monte Carlo run from its [`McArgs`].
fn mc_options(args: McArgs) -> core::McOptions {
    let (n_samples, seed, record_every, snapshot_times_s, pdf_grid, path_window_s, min_phase_s, band) = args;
    core::McOptions {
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
        paper_stick_band_rad_s: band,
    }
}

/// Run `work` on worker threads (progress reported every 50 ms as finished samples).
fn with_progress<'py, T: Send>(
    py: Python<'py>,
    progress: &Option<Bound<'py, PyAny>>,
    work: impl FnOnce(&AtomicUsize, &std::sync::atomic::AtomicBool) -> core::Result<T> + Send,
) -> PyResult<T> {
    let done = AtomicUsize::new(0);
    run_interruptible(
        py,
        |cancel| work(&done, cancel),
        |_| match progress {
            Some(cb) => cb.call1((done.load(Ordering::Relaxed),)).map(|_| ()),
            None => Ok(()),
        },
    )
}

/// Run a Monte Carlo (`options`: [`McArgs`]). `progress(done)` (optional) is
/// called every 50 ms from the calling thread while the workers run without
/// the GIL; an exception it raises (or Ctrl-C) cancels the run.
#[pyfunction]
#[pyo3(signature = (params, options, progress=None))]
pub fn monte_carlo<'py>(
    py: Python<'py>,
    params: &Bound<'py, PyAny>,
    options: McArgs,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let p: Params = from_py(params)?;
    let opts = mc_options(options);
    let res = with_progress(py, &progress, |done, cancel| core::monte_carlo(&p, &opts, done, cancel))?;
    if let Some(cb) = &progress {
        cb.call1((res.n_samples,))?;
    }
    mc_dict(py, res, &opts)
}

/// Run chunks `[first, end)` (of `MC_CHUNK_SAMPLES` samples) of a Monte Carlo:
/// a shard. Returns the fixed reduction tree's nodes that tile the range, each
/// as portable bytes for `monte_carlo_merge`, written straight into the bytes
/// objects (MemoryError, never an abort, when the memory is not there).
#[pyfunction]
#[pyo3(signature = (params, options, first_chunk, end_chunk, progress=None))]
pub fn monte_carlo_chunks<'py>(
    py: Python<'py>,
    params: &Bound<'py, PyAny>,
    options: McArgs,
    first_chunk: usize,
    end_chunk: usize,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Vec<Bound<'py, PyBytes>>> {
    let p: Params = from_py(params)?;
    let opts = mc_options(options);
    let parts = with_progress(py, &progress, |done, cancel| {
        core::monte_carlo_chunks(&p, &opts, (first_chunk, end_chunk), done, cancel)
    })?;
    let mut out = Vec::new();
    out.try_reserve_exact(parts.len()).map_err(|_| PyMemoryError::new_err("out of memory: the partial results"))?;
    for part in parts {
        // each node's data is freed as soon as its bytes are written
        out.push(PyBytes::new_with(py, part.encoded_len(), |buf| {
            py.detach(|| part.write_into(buf));
            Ok(())
        })?);
    }
    Ok(out)
}

/// Combine the nodes (bytes from `monte_carlo_chunks`, in any order) of a run
/// split into shards into the run's result, exactly as `monte_carlo` returns it.
/// The bytes are borrowed, never copied; the checks and the merge run without
/// the GIL, and Ctrl-C stops them.
#[pyfunction]
#[pyo3(signature = (params, options, parts))]
pub fn monte_carlo_merge<'py>(
    py: Python<'py>,
    params: &Bound<'py, PyAny>,
    options: McArgs,
    parts: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    let p: Params = from_py(params)?;
    let opts = mc_options(options);
    let seq = parts
        .cast::<PySequence>()
        .map_err(|_| PyTypeError::new_err("parts must be a list of bytes (the nodes from monte_carlo_chunks)"))?;
    let len = seq.len()?;
    let limit = core::montecarlo::n_chunks(&opts);
    // (a bad n_samples is left to the core, which names it)
    if (1..=core::montecarlo::MAX_SAMPLES).contains(&opts.n_samples) && (len == 0 || len > limit) {
        // refused before anything is read (the core names the same rule)
        return Err(to_py_err(
            py,
            core::Error::invalid(
                "parts",
                len as f64,
                format!("must hold between 1 and {limit} nodes: the run has {limit} chunks, each covered by exactly one node"),
            ),
        ));
    }
    let mut held = Vec::with_capacity(len);
    for i in 0..len {
        let item = seq.get_item(i)?;
        if !item.is_instance_of::<PyBytes>() {
            return Err(PyTypeError::new_err(format!(
                "parts[{i}] must be bytes (a node from monte_carlo_chunks), not {}",
                item.get_type().name()?
            )));
        }
        held.push(item.cast_into::<PyBytes>()?);
    }
    let slices: Vec<&[u8]> = held.iter().map(|b| b.as_bytes()).collect();
    let res = run_interruptible(py, |cancel| core::monte_carlo_merge_bytes(&p, &opts, &slices, cancel), |_| Ok(()))?;
    mc_dict(py, res, &opts)
}

/// The SIMD path this process's kernels run on (`STICKSLIP_SIMD` or the fastest
/// the CPU has), and the paths the CPU supports.
#[pyfunction]
pub fn simd_path(py: Python<'_>) -> PyResult<(&'static str, Vec<&'static str>)> {
    let s = core::kernel::simd().map_err(|e| to_py_err(py, e))?;
    Ok((s.name(), core::kernel::Simd::available()))
}

fn mc_dict<'py>(py: Python<'py>, res: core::McResult, opts: &core::McOptions) -> PyResult<Bound<'py, PyDict>> {
    let n = res.n_samples;
    let ns = res.snapshot_t_s.len();
    let npt = res.path_t_s.len();
    let d = PyDict::new(py);
    d.set_item("n_samples", n)?;
    set_arrays!(py, d, res: t_s, mean_displacement_rad, std_displacement_rad, mean_relative_velocity_rad_s,
        std_relative_velocity_rad_s, stuck_fraction, snapshot_t_s, snapshot_displacement_rad [ns, n],
        snapshot_relative_velocity_rad_s [ns, n], snapshot_stuck [ns, n]);
    if let Some(g) = &opts.pdf_grid {
        set_arrays!(py, d, res: pdf_slip [ns, g.n_q, g.n_u], pdf_stick [ns, g.n_q]);
    }
    events_into(py, &d, res.events)?;
    set_arrays!(py, d, res: path_t_s, path_displacement_rad [n, npt], path_relative_velocity_rad_s [n, npt]);
    // the axial side of each sample (bit_model = "rgd"; empty with the paper's law)
    let axial = res.axial;
    set_arrays!(py, d, axial: rop_m_s, mean_wob_n, contact_loss_count, off_bottom_fraction);
    Ok(d)
}

/// The stick-slip severity index `((max − min)/(2·mean), (max − min)/mean)` of
/// a bit-speed record given its min, max and mean (rad/s); infinite when the
/// mean is not positive. The environment's episode metric uses the same function.
#[pyfunction]
pub fn severity_index(bit_speed_min_rad_s: f64, bit_speed_max_rad_s: f64, bit_speed_mean_rad_s: f64) -> (f64, f64) {
    core::env::severity_index(bit_speed_min_rad_s, bit_speed_max_rad_s, bit_speed_mean_rad_s)
}
