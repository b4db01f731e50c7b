//! The environment: `EnvBatch`, N earth-frame drill strings stepped in Rust.

use numpy::{PyReadonlyArray1, PyReadonlyArray2, PyReadwriteArray1, PyReadwriteArray2};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use stickslip_core::env::{DriveMode, EnvConfig, IntervalOut, ResetSpec, EPISODE, INFO};
use stickslip_core::Friction;

use crate::convert::from_py;
use crate::errors::invalid;
use crate::work::{run_detached, run_work};

/// Validate an `EnvConfig` completely, including the time step's stability.
#[pyfunction]
pub fn check_env_config(py: Python<'_>, config: &Bound<'_, PyAny>) -> PyResult<()> {
    let c: EnvConfig = from_py(config)?;
    run_detached(py, move || c.validate())
}

/// What `step_one` returns: (observation, reward, clipped action entries, info).
type StepOne<'py> = (Bound<'py, numpy::PyArray1<f32>>, f64, u8, Bound<'py, PyDict>);

fn shared() -> PyErr {
    PyRuntimeError::new_err(
        "this environment is in use by another thread: an env is not shared between threads \
         (give each thread its own env, or step many at once with the vector env)",
    )
}

fn write_row(row: &mut [f64], o: &IntervalOut) {
    for (dst, (_, get)) in row.iter_mut().zip(INFO.iter()) {
        *dst = get(o);
    }
}

/// `num_envs` drilling environments stepped in Rust (one control interval per
/// `step`, all environments in parallel, the GIL released). The Python classes
/// of `stickslip.env` and `stickslip.vector` wrap it. Info columns are in the
/// order of `INFO_KEYS`; long work (warm-ups, large batches) stops on Ctrl-C
/// with KeyboardInterrupt, after which the environments must be reset.
#[pyclass(module = "stickslip._native")]
pub struct EnvBatch {
    inner: stickslip_core::env::EnvBatch,
    num_envs: usize,
    obs_dim: usize,
    max_episode_steps: usize,
    outs: Vec<IntervalOut>,
    actions: Vec<[f64; 2]>,
}

#[pymethods]
impl EnvBatch {
    #[new]
    fn new(py: Python<'_>, config: &Bound<'_, PyAny>, num_envs: &Bound<'_, PyAny>) -> PyResult<Self> {
        let c: EnvConfig = from_py(config)?;
        let n: usize = crate::convert::Field::get(num_envs, "num_envs")?;
        if !(1..=1_000_000).contains(&n) {
            return Err(invalid(py, "num_envs", n as f64, "must be an integer in [1, 1000000]"));
        }
        let obs_dim = c.obs_dim();
        let max_episode_steps = c.max_episode_steps();
        let inner = run_detached(py, move || stickslip_core::env::EnvBatch::new(&c, n))?;
        Ok(EnvBatch {
            inner,
            num_envs: n,
            obs_dim,
            max_episode_steps,
            outs: vec![IntervalOut::default(); n],
            actions: vec![[0.0; 2]; n],
        })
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
    fn max_episode_steps(&self) -> usize {
        self.max_episode_steps
    }
    #[getter]
    fn steps_per_interval(&self) -> usize {
        self.inner.model().steps_per_interval
    }
    /// (speed rad/s, WOB N) commanded by an action.
    fn setpoints(&self, a0: f64, a1: f64) -> (f64, f64) {
        self.inner.model().setpoints([a0, a1])
    }

    /// Reset environments `idx` (warm-ups in parallel, GIL released).
    /// `friction` rows are (mu_static, mu_sb, mu_cb, gamma_b_s_per_rad), checked
    /// as `BitRock` checks them; `starts` rows are (warm-up intervals, -1 for the
    /// config's; the warm-up drive's index in DRIVE_MODES; the cutting-torque factor);
    /// `formations[j]` has rows (interval of the episode, mu_static, mu_sb, mu_cb,
    /// gamma_b_s_per_rad, cutting-torque factor). Writes the first observations into
    /// rows `idx` of `obs` and info into rows of `info`.
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (idx, seeds, warm_actions, friction, obs, info, starts=None, formations=None))]
    fn reset(
        slf: &Bound<'_, Self>,
        py: Python<'_>,
        idx: PyReadonlyArray1<'_, i64>,
        seeds: PyReadonlyArray1<'_, u64>,
        warm_actions: PyReadonlyArray2<'_, f64>,
        friction: PyReadonlyArray2<'_, f64>,
        mut obs: PyReadwriteArray2<'_, f32>,
        mut info: PyReadwriteArray2<'_, f64>,
        starts: Option<PyReadonlyArray2<'_, f64>>,
        formations: Option<Vec<PyReadonlyArray2<'_, f64>>>,
    ) -> PyResult<()> {
        let mut this = slf.try_borrow_mut().map_err(|_| shared())?;
        let this = &mut *this;
        let idx = idx.as_slice()?.to_vec();
        let seeds = seeds.as_slice()?;
        let wa = warm_actions.as_array();
        let fr = friction.as_array();
        let k = idx.len();
        if seeds.len() != k || wa.shape() != [k, 2] || fr.shape() != [k, 4] {
            return Err(PyValueError::new_err("reset: idx, seeds, warm_actions (k, 2) and friction (k, 4) must agree"));
        }
        if obs.as_array().shape() != [this.num_envs, this.obs_dim]
            || info.as_array().shape() != [this.num_envs, INFO.len()]
        {
            return Err(PyValueError::new_err("reset: the obs or info buffer has the wrong shape"));
        }
        let starts = starts.as_ref().map(|a| a.as_array());
        if let Some(st) = &starts {
            if st.shape() != [k, 3] {
                return Err(PyValueError::new_err(format!(
                    "reset: starts must have shape ({k}, 3), got {:?}",
                    st.shape()
                )));
            }
        }
        if let Some(f) = &formations {
            if f.len() != k {
                return Err(PyValueError::new_err(format!("reset: formations must hold {k} arrays, got {}", f.len())));
            }
        }
        let mut specs = Vec::with_capacity(k);
        let mut uidx = Vec::with_capacity(k);
        for j in 0..k {
            let i = idx[j];
            if i < 0 || i as usize >= this.num_envs {
                return Err(PyValueError::new_err(format!("env index {i} is out of range [0, {})", this.num_envs)));
            }
            uidx.push(i as usize);
            let mut spec = ResetSpec::new(
                seeds[j],
                [wa[[j, 0]], wa[[j, 1]]],
                Friction::new(fr[[j, 0]], fr[[j, 1]], fr[[j, 2]], fr[[j, 3]]),
            );
            if let Some(st) = &starts {
                let n = st[[j, 0]];
                if n >= 0.0 {
                    if !(n.fract() == 0.0 && n <= 1e9) {
                        return Err(invalid(py, "starts[:, 0] (warm-up intervals)", n, "must be -1 or a whole number"));
                    }
                    spec.warmup_intervals = Some(n as usize);
                }
                let d = st[[j, 1]];
                spec.warmup_drive = match DriveMode::NAMES.get(d as usize) {
                    Some(name) if d.fract() == 0.0 && d >= 0.0 => {
                        DriveMode::from_name(name).unwrap_or(DriveMode::StiffPi)
                    }
                    _ => {
                        return Err(invalid(
                            py,
                            "starts[:, 1] (warm-up drive)",
                            d,
                            format!("must index {:?}", DriveMode::NAMES),
                        ))
                    }
                };
                spec.cutting_scale = st[[j, 2]];
            }
            if let Some(f) = &formations {
                let a = f[j].as_array();
                if a.ndim() != 2 || (a.shape()[0] > 0 && a.shape()[1] != 6) {
                    return Err(PyValueError::new_err(format!(
                        "reset: formations[{j}] must have shape (n, 6), got {:?}",
                        a.shape()
                    )));
                }
                for r in 0..a.shape()[0] {
                    let at = a[[r, 0]];
                    if !(at >= 0.0 && at.fract() == 0.0 && at < 1e15) {
                        return Err(invalid(py, "formations[:, 0] (interval)", at, "must be a whole number >= 0"));
                    }
                    spec.formations.push((
                        at as u64,
                        Friction::new(a[[r, 1]], a[[r, 2]], a[[r, 3]], a[[r, 4]]),
                        a[[r, 5]],
                    ));
                }
            }
            specs.push(spec);
        }
        let work = k as f64 * this.inner.warmup_work();
        let inner = &mut this.inner;
        let outs = run_work(py, work, |cancel| inner.reset_with(&uidx, &specs, cancel))?;
        let mut obs = obs.as_array_mut();
        let mut info = info.as_array_mut();
        let mut row = vec![0f32; this.obs_dim];
        let mut irow = [0.0; INFO.len()];
        for (j, &i) in uidx.iter().enumerate() {
            this.inner.observe(i, &outs[j], &mut row);
            write_row(&mut irow, &outs[j]);
            for (c, v) in row.iter().enumerate() {
                obs[[i, c]] = *v;
            }
            for (c, v) in irow.iter().enumerate() {
                info[[i, c]] = *v;
            }
            this.outs[i] = outs[j];
        }
        Ok(())
    }

    /// One control interval of every environment with `actions` of shape
    /// exactly (num_envs, 2), finite (clipped to [-1, 1] here). Writes the
    /// observations, rewards, info columns and the number of clipped entries
    /// per environment in place.
    fn step(
        slf: &Bound<'_, Self>,
        py: Python<'_>,
        actions: PyReadonlyArray2<'_, f64>,
        mut obs: PyReadwriteArray2<'_, f32>,
        mut reward: PyReadwriteArray1<'_, f64>,
        mut info: PyReadwriteArray2<'_, f64>,
        mut clipped: PyReadwriteArray1<'_, u8>,
    ) -> PyResult<()> {
        let mut this = slf.try_borrow_mut().map_err(|_| shared())?;
        let this = &mut *this;
        let n = this.num_envs;
        let a = actions.as_array();
        if a.shape() != [n, 2] {
            return Err(PyValueError::new_err(format!("actions must have shape ({n}, 2), got {:?}", a.shape())));
        }
        if obs.as_array().shape() != [n, this.obs_dim]
            || info.as_array().shape() != [n, INFO.len()]
            || reward.as_array().len() != n
            || clipped.as_array().len() != n
        {
            return Err(PyValueError::new_err("step: an output buffer has the wrong shape"));
        }
        let mut clipped = clipped.as_array_mut();
        let mut new_actions = vec![[0.0; 2]; n];
        for i in 0..n {
            let mut c = 0u8;
            for j in 0..2 {
                let x = a[[i, j]];
                if !x.is_finite() {
                    return Err(PyValueError::new_err(format!(
                        "action[{i}] = [{}, {}] is not finite",
                        a[[i, 0]],
                        a[[i, 1]]
                    )));
                }
                let y = x.clamp(-1.0, 1.0);
                c += (y != x) as u8;
                new_actions[i][j] = y;
            }
            clipped[i] = c;
        }
        this.actions = new_actions;
        let work = this.inner.interval_work();
        let (inner, acts, outs) = (&mut this.inner, &this.actions, &mut this.outs);
        run_work(py, work, |cancel| inner.step_with(acts, outs, cancel))?;
        let mut obs = obs.as_array_mut();
        let mut reward = reward.as_array_mut();
        let mut info = info.as_array_mut();
        let mut row = vec![0f32; this.obs_dim];
        let mut irow = [0.0; INFO.len()];
        for i in 0..n {
            this.inner.observe(i, &this.outs[i], &mut row);
            for (c, v) in row.iter().enumerate() {
                obs[[i, c]] = *v;
            }
            reward[i] = this.outs[i].reward;
            write_row(&mut irow, &this.outs[i]);
            for (c, v) in irow.iter().enumerate() {
                info[[i, c]] = *v;
            }
        }
        Ok(())
    }

    /// One control interval of a single environment (num_envs == 1): the fast
    /// path of `DrillStringEnv.step`. Returns (obs, reward, clipped entries, info dict).
    fn step_one<'py>(slf: &Bound<'py, Self>, py: Python<'py>, a0: f64, a1: f64) -> PyResult<StepOne<'py>> {
        let mut this = slf.try_borrow_mut().map_err(|_| shared())?;
        let this = &mut *this;
        if this.num_envs != 1 {
            return Err(PyValueError::new_err("step_one needs num_envs == 1"));
        }
        if !(a0.is_finite() && a1.is_finite()) {
            return Err(PyValueError::new_err(format!("action = [{a0}, {a1}] is not finite")));
        }
        let (b0, b1) = (a0.clamp(-1.0, 1.0), a1.clamp(-1.0, 1.0));
        let clipped = (b0 != a0) as u8 + (b1 != a1) as u8;
        this.actions[0] = [b0, b1];
        let work = this.inner.interval_work();
        let (inner, acts, outs) = (&mut this.inner, &this.actions, &mut this.outs);
        run_work(py, work, |cancel| inner.step_with(acts, outs, cancel))?;
        let mut row = vec![0f32; this.obs_dim];
        this.inner.observe(0, &this.outs[0], &mut row);
        let d = PyDict::new(py);
        for (name, get) in INFO.iter() {
            d.set_item(*name, get(&this.outs[0]))?;
        }
        Ok((numpy::PyArray1::from_vec(py, row), this.outs[0].reward, clipped, d))
    }

    /// The formation environment `i` drills in now: its friction coefficients and the
    /// factor on the cutting torque (read back from the kernel).
    fn formation<'py>(slf: &Bound<'py, Self>, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyDict>> {
        let this = slf.try_borrow().map_err(|_| shared())?;
        if i >= this.num_envs {
            return Err(PyValueError::new_err(format!("env index {i} is out of range [0, {})", this.num_envs)));
        }
        let (f, c) = this.inner.formation(i);
        let d = PyDict::new(py);
        d.set_item("mu_static", f.mu1)?;
        d.set_item("mu_sb", f.mu_sb())?;
        d.set_item("mu_cb", f.mu_cb)?;
        d.set_item("gamma_b_s_per_rad", f.gamma)?;
        d.set_item("cutting_scale", c)?;
        Ok(d)
    }

    /// The episode metrics of environment `i` so far, by name (see `EPISODE_KEYS`).
    fn episode<'py>(slf: &Bound<'py, Self>, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyDict>> {
        let this = slf.try_borrow().map_err(|_| shared())?;
        if i >= this.num_envs {
            return Err(PyValueError::new_err(format!("env index {i} is out of range [0, {})", this.num_envs)));
        }
        let e = this.inner.episode(i);
        let d = PyDict::new(py);
        for (name, get) in EPISODE.iter() {
            d.set_item(*name, get(&e))?;
        }
        Ok(d)
    }
}
