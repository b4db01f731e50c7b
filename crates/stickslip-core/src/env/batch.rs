//! [`EnvBatch`]: any number of environments over blocks of SIMD lanes, stepped in
//! parallel over blocks (each block's lanes do what one-lane blocks would).

use std::sync::atomic::AtomicBool;

use crate::bitrock::Friction;
use crate::{cancelled, Error, Result, NEVER};

use super::block::{warm_up_with, EnvBlock};
use super::config::{limits::BATCH_VALUES_MAX, EnvConfig, ResetSpec};
use super::model::EnvModel;
use super::report::{EpisodeOut, IntervalOut};

/// `n` environments: a one-lane block for a single env, blocks of 8 lanes up
/// to 32 envs (so that small batches still use both cores), of 16 beyond.
/// Environment `i` is lane `i % L` of block `i / L`.
pub enum EnvBatch {
    One(EnvModel, Vec<EnvBlock<1>>),
    Wide8(EnvModel, Vec<EnvBlock<8>>),
    Wide16(EnvModel, Vec<EnvBlock<16>>),
}

/// Below this many lane-steps per control interval a batch steps on one thread.
pub const PARALLEL_MIN_LANE_STEPS: usize = 2048;

fn step_blocks<const L: usize>(
    m: &EnvModel,
    blocks: &mut [EnvBlock<L>],
    actions: &[[f64; 2]],
    out: &mut [IntervalOut],
    cancel: &AtomicBool,
) -> Result<()> {
    use rayon::prelude::*;
    let path = m.simd.for_lanes(L);
    let one = |(bi, (blk, o)): (usize, (&mut EnvBlock<L>, &mut [IntervalOut]))| -> Result<()> {
        cancelled(cancel)?;
        let mut a = [[0.0; 2]; L];
        for (k, ak) in a.iter_mut().enumerate() {
            if let Some(x) = actions.get(bi * L + k) {
                *ak = *x;
            }
        }
        let r = path.run(
            #[inline(always)]
            || blk.interval(m, &a),
        );
        let active = o.len();
        o.copy_from_slice(&r[..active]);
        match (0..active).find(|&k| !blk.healthy(k, &r[k])) {
            Some(k) => Err(unhealthy(bi * L + k)),
            None => Ok(()),
        }
    };
    // Waking the thread pool costs tens of microseconds: small batches run on
    // the calling thread. Blocks are independent, so the results are the same.
    if blocks.len() * L * m.steps_per_interval < PARALLEL_MIN_LANE_STEPS {
        blocks.iter_mut().zip(out.chunks_mut(L)).enumerate().try_for_each(one)
    } else {
        blocks.par_iter_mut().zip(out.par_chunks_mut(L)).enumerate().try_for_each(one)
    }
}

fn unhealthy(i: usize) -> Error {
    Error::Diverged {
        time_s: f64::NAN,
        detail: format!("environment {i} has a non-finite state, observation or reward (reset it)"),
    }
}

impl EnvBatch {
    pub fn new(cfg: &EnvConfig, n: usize) -> Result<Self> {
        if n == 0 || n > 1_000_000 {
            return Err(Error::invalid("num_envs", n as f64, "must be an integer in [1, 1000000]"));
        }
        let m = EnvModel::new(cfg)?;
        // (the observation history's f32 slots count as half a value each)
        let obs_history = if cfg.observation_history > 1 { cfg.obs_dim() / 2 } else { 0 };
        let values =
            n.next_multiple_of(16) as f64 * (3 * m.n + m.history_len() + obs_history + m.sensors.values()) as f64;
        if values > BATCH_VALUES_MAX {
            return Err(Error::invalid(
                "num_envs",
                n as f64,
                format!(
                    "{n} environments of {} DOFs need {:.1} GB of state (at most {:.1} GB): use fewer environments or elements",
                    m.n,
                    values * 8.0 / 1e9,
                    BATCH_VALUES_MAX * 8.0 / 1e9
                ),
            ));
        }
        Ok(match n {
            1 => {
                let b = vec![EnvBlock::<1>::try_new(&m)?];
                EnvBatch::One(m, b)
            }
            2..=32 => {
                let b = (0..n.div_ceil(8)).map(|_| EnvBlock::<8>::try_new(&m)).collect::<Result<_>>()?;
                EnvBatch::Wide8(m, b)
            }
            _ => {
                let b = (0..n.div_ceil(16)).map(|_| EnvBlock::<16>::try_new(&m)).collect::<Result<_>>()?;
                EnvBatch::Wide16(m, b)
            }
        })
    }

    pub fn model(&self) -> &EnvModel {
        match self {
            EnvBatch::One(m, _) | EnvBatch::Wide8(m, _) | EnvBatch::Wide16(m, _) => m,
        }
    }

    fn capacity(&self) -> usize {
        match self {
            EnvBatch::One(_, _) => 1,
            EnvBatch::Wide8(_, b) => b.len() * 8,
            EnvBatch::Wide16(_, b) => b.len() * 16,
        }
    }

    /// FE steps × DOFs of one control interval of the whole batch (a measure of its work).
    pub fn interval_work(&self) -> f64 {
        let m = self.model();
        self.capacity() as f64 * m.steps_per_interval as f64 * m.n as f64
    }

    /// FE steps × DOFs of one environment's warm-up.
    pub fn warmup_work(&self) -> f64 {
        let m = self.model();
        m.warmup_intervals.max(1) as f64 * m.steps_per_interval as f64 * m.n as f64
    }

    /// Reset environments `idx[j]` with `specs[j]` (warm-ups in parallel).
    /// Returns the last warm-up interval of each, for its first observation.
    pub fn reset(&mut self, idx: &[usize], specs: &[ResetSpec]) -> Result<Vec<IntervalOut>> {
        self.reset_with(idx, specs, &NEVER)
    }

    /// [`EnvBatch::reset`] that stops with [`Error::Cancelled`] soon after
    /// `cancel` is set (then the environments `idx` must be reset again).
    pub fn reset_with(&mut self, idx: &[usize], specs: &[ResetSpec], cancel: &AtomicBool) -> Result<Vec<IntervalOut>> {
        use rayon::prelude::*;
        let cap = self.capacity();
        if let Some(&i) = idx.iter().find(|&&i| i >= cap) {
            return Err(Error::invalid("env index", i as f64, format!("must be < {cap}")));
        }
        if idx.len() != specs.len() {
            return Err(Error::invalid("specs", specs.len() as f64, format!("must be one per index ({})", idx.len())));
        }
        let m = self.model();
        let warm: Vec<(EnvBlock<1>, IntervalOut)> = if idx.len() > 1 {
            specs.par_iter().map(|r| warm_up_with(m, r, cancel)).collect::<Result<Vec<_>>>()?
        } else {
            specs.iter().map(|r| warm_up_with(m, r, cancel)).collect::<Result<Vec<_>>>()?
        };
        let mut outs = Vec::with_capacity(idx.len());
        for (&i, (b1, last)) in idx.iter().zip(warm) {
            match self {
                EnvBatch::One(_, b) => b[0] = b1,
                EnvBatch::Wide8(_, b) => b[i / 8].copy_lane_from(i % 8, &b1, 0),
                EnvBatch::Wide16(_, b) => b[i / 16].copy_lane_from(i % 16, &b1, 0),
            }
            outs.push(last);
        }
        Ok(outs)
    }

    /// One control interval of the first `actions.len()` environments (actions
    /// already clipped to [−1, 1]), in parallel over blocks.
    pub fn step(&mut self, actions: &[[f64; 2]], out: &mut [IntervalOut]) -> Result<()> {
        self.step_with(actions, out, &NEVER)
    }

    /// [`EnvBatch::step`] that stops with [`Error::Cancelled`] when `cancel` is
    /// set before a block starts (then every environment must be reset).
    pub fn step_with(&mut self, actions: &[[f64; 2]], out: &mut [IntervalOut], cancel: &AtomicBool) -> Result<()> {
        match self {
            EnvBatch::One(m, b) => {
                let blk = &mut b[0];
                out[0] = m.simd.run(
                    #[inline(always)]
                    || blk.interval(m, &[actions[0]]),
                )[0];
                if !b[0].healthy(0, &out[0]) {
                    return Err(unhealthy(0));
                }
                Ok(())
            }
            EnvBatch::Wide8(m, b) => step_blocks(m, b, actions, out, cancel),
            EnvBatch::Wide16(m, b) => step_blocks(m, b, actions, out, cancel),
        }
    }

    pub fn observe(&self, i: usize, o: &IntervalOut, obs: &mut [f32]) {
        match self {
            EnvBatch::One(m, b) => b[0].observe(m, 0, o, obs),
            EnvBatch::Wide8(m, b) => b[i / 8].observe(m, i % 8, o, obs),
            EnvBatch::Wide16(m, b) => b[i / 16].observe(m, i % 16, o, obs),
        }
    }

    /// The friction and cutting-torque factor environment `i` drills with now.
    pub fn formation(&self, i: usize) -> (Friction, f64) {
        match self {
            EnvBatch::One(_, b) => b[0].formation(0),
            EnvBatch::Wide8(_, b) => b[i / 8].formation(i % 8),
            EnvBatch::Wide16(_, b) => b[i / 16].formation(i % 16),
        }
    }

    pub fn episode(&self, i: usize) -> EpisodeOut {
        match self {
            EnvBatch::One(m, b) => b[0].episode(m, 0),
            EnvBatch::Wide8(m, b) => b[i / 8].episode(m, i % 8),
            EnvBatch::Wide16(m, b) => b[i / 16].episode(m, i % 16),
        }
    }
}
