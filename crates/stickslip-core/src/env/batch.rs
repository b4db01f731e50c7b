//! [`EnvBatch`]: any number of environments over blocks of SIMD lanes, stepped in
//! parallel over blocks (each block's lanes do what one-lane blocks would).
//!
//! A configuration whose episodes draw their pipe length from `pipe_length_buckets` lengths
//! ([`EnvConfig::episode_strings`]) holds one precomputed [`EnvModel`] per length and one group
//! of blocks per model ([`Strings`]): a reset puts the environment in a free lane of its
//! episode's group, and a step runs every block that holds an environment. A lane does what a
//! one-lane block does, so an environment's numbers do not depend on where it sits.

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
    /// Episodes on several strings (`pipe_length_buckets`): one group of blocks per string.
    Strings(Box<Strings>),
}

/// A lane no environment holds.
const FREE: usize = usize::MAX;

/// The environments drilling one string: its model, its blocks and the environment in each
/// lane (`FREE` where none).
struct Group<const L: usize> {
    model: EnvModel,
    blocks: Vec<EnvBlock<L>>,
    envs: Vec<usize>,
}

impl<const L: usize> Group<L> {
    /// A free lane (the lowest), a new block if none is free.
    fn take(&mut self, env: usize) -> Result<usize> {
        let slot = match self.envs.iter().position(|&e| e == FREE) {
            Some(s) => s,
            None => {
                self.blocks.push(EnvBlock::<L>::try_new(&self.model)?);
                self.envs.extend([FREE; L]);
                self.envs.len() - L
            }
        };
        self.envs[slot] = env;
        Ok(slot)
    }

    /// Free lane `slot`, and drop the trailing blocks no environment holds.
    fn free(&mut self, slot: usize) {
        self.envs[slot] = FREE;
        while self.envs.len() >= L && self.envs[self.envs.len() - L..].iter().all(|&e| e == FREE) {
            self.blocks.pop();
            self.envs.truncate(self.envs.len() - L);
        }
    }

    /// Lane-steps of one control interval of its blocks that hold an environment.
    fn lane_steps(&self) -> usize {
        let held = self.envs.chunks(L).filter(|c| c.iter().any(|&e| e != FREE)).count();
        held * L * self.model.steps_per_interval
    }
}

/// The groups of a [`EnvBatch::Strings`], all of one block width.
enum Groups {
    One(Vec<Group<1>>),
    Wide4(Vec<Group<4>>),
    Wide8(Vec<Group<8>>),
    Wide16(Vec<Group<16>>),
}

/// Environments whose episodes drill one of several strings (see the module's docs).
pub struct Strings {
    groups: Groups,
    /// where environment `i` is: (its string, its lane slot in that group)
    place: Vec<(usize, usize)>,
}

/// One control interval of every block of `groups` that holds an environment; lane results
/// go to `out[env]`.
fn step_groups<const L: usize, const A: usize>(
    groups: &mut [Group<L>],
    actions: &[[f64; A]],
    out: &mut [IntervalOut],
    cancel: &AtomicBool,
) -> Result<()> {
    use rayon::prelude::*;
    let lane_steps: usize = groups.iter().map(|g| g.lane_steps()).sum();
    let mut jobs: Vec<(&EnvModel, &mut EnvBlock<L>, &[usize])> = Vec::new();
    for g in groups.iter_mut() {
        let Group { model, blocks, envs } = g;
        for (blk, e) in blocks.iter_mut().zip(envs.chunks(L)) {
            if e.iter().any(|&i| i != FREE && i < actions.len()) {
                jobs.push((&*model, blk, e));
            }
        }
    }
    let one = |(m, blk, envs): &mut (&EnvModel, &mut EnvBlock<L>, &[usize])| -> Result<[IntervalOut; L]> {
        cancelled(cancel)?;
        let mut a = [[0.0; A]; L];
        for (ak, &i) in a.iter_mut().zip(envs.iter()) {
            if let Some(x) = actions.get(i) {
                *ak = *x;
            }
        }
        let r = blk.interval_on(m.simd.for_lanes(L), m, &a);
        match (0..L).find(|&k| envs[k] < actions.len() && !blk.healthy(k, &r[k])) {
            Some(k) => Err(unhealthy(envs[k])),
            None => Ok(r),
        }
    };
    let rs: Vec<[IntervalOut; L]> = if lane_steps < PARALLEL_MIN_LANE_STEPS {
        jobs.iter_mut().map(one).collect::<Result<_>>()?
    } else {
        jobs.par_iter_mut().map(one).collect::<Result<_>>()?
    };
    for ((_, _, envs), r) in jobs.iter().zip(rs) {
        for (k, &i) in envs.iter().enumerate() {
            if let Some(o) = out.get_mut(i) {
                *o = r[k];
            }
        }
    }
    Ok(())
}

/// Below this many lane-steps per control interval a batch steps on one thread.
pub const PARALLEL_MIN_LANE_STEPS: usize = 2048;

fn step_blocks<const L: usize, const A: usize>(
    m: &EnvModel,
    blocks: &mut [EnvBlock<L>],
    actions: &[[f64; A]],
    out: &mut [IntervalOut],
    cancel: &AtomicBool,
) -> Result<()> {
    use rayon::prelude::*;
    let path = m.simd.for_lanes(L);
    let one = |(bi, (blk, o)): (usize, (&mut EnvBlock<L>, &mut [IntervalOut]))| -> Result<()> {
        cancelled(cancel)?;
        let mut a = [[0.0; A]; L];
        for (k, ak) in a.iter_mut().enumerate() {
            if let Some(x) = actions.get(bi * L + k) {
                *ak = *x;
            }
        }
        let r = blk.interval_on(path, m, &a);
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

impl Strings {
    fn new(cfg: &EnvConfig, n: usize) -> Result<Self> {
        let k = cfg.episode_strings().len();
        let models = (0..k)
            .map(|j| EnvModel::new(&cfg.with_episode_string(j).expect("j < the number of strings")))
            .collect::<Result<Vec<_>>>()?;
        // the most lanes the groups can hold: n, each group's last block part-filled
        let width = Self::width(n, k);
        let lanes = (n + k * (width - 1)).min(n * width);
        let dofs = models.iter().map(lane_values).max().unwrap_or(0);
        check_values(n, lanes, dofs, &format!("{n} environments on {k} strings of at most {} DOFs", dofs))?;
        fn groups<const L: usize>(models: Vec<EnvModel>, n: usize) -> Result<Vec<Group<L>>> {
            let mut gs: Vec<Group<L>> =
                models.into_iter().map(|model| Group { model, blocks: Vec::new(), envs: Vec::new() }).collect();
            // before its first reset every environment sits on the first string
            for i in 0..n {
                gs[0].take(i)?;
            }
            Ok(gs)
        }
        let groups = match width {
            1 => Groups::One(groups(models, n)?),
            4 => Groups::Wide4(groups(models, n)?),
            8 => Groups::Wide8(groups(models, n)?),
            _ => Groups::Wide16(groups(models, n)?),
        };
        Ok(Strings { groups, place: (0..n).map(|i| (0, i)).collect() })
    }

    /// The block width: one lane for a single env; 4 lanes while the strings hold up to 4
    /// environments each on average (fewer idle lanes in part-filled blocks), 8 up to 32; 16 beyond.
    fn width(n: usize, strings: usize) -> usize {
        match n {
            1 => 1,
            _ if n <= 4 * strings => 4,
            _ if n <= 32 * strings => 8,
            _ => 16,
        }
    }

    /// Reset (see [`EnvBatch::reset_with`]): each warm-up on its episode's string, then the
    /// environment into a lane of that string's group.
    fn reset_with(&mut self, idx: &[usize], specs: &[ResetSpec], cancel: &AtomicBool) -> Result<Vec<IntervalOut>> {
        fn go<const L: usize>(
            gs: &mut [Group<L>],
            place: &mut [(usize, usize)],
            idx: &[usize],
            specs: &[ResetSpec],
            cancel: &AtomicBool,
        ) -> Result<Vec<IntervalOut>> {
            use rayon::prelude::*;
            if let Some((j, r)) = specs.iter().enumerate().find(|(_, r)| r.string_index >= gs.len()) {
                return Err(Error::invalid(
                    &format!("resets[{j}].string_index"),
                    r.string_index as f64,
                    format!("must be < {}, the number of the config's episode strings", gs.len()),
                ));
            }
            let gs_ro: &[Group<L>] = gs;
            let warm1 = |r: &ResetSpec| warm_up_with(&gs_ro[r.string_index].model, r, cancel);
            let warm: Vec<(EnvBlock<1>, IntervalOut)> = if idx.len() > 1 {
                specs.par_iter().map(warm1).collect::<Result<Vec<_>>>()?
            } else {
                specs.iter().map(warm1).collect::<Result<Vec<_>>>()?
            };
            let mut outs = Vec::with_capacity(idx.len());
            for ((&i, r), (b1, last)) in idx.iter().zip(specs).zip(warm) {
                let (g, slot) = place[i];
                let slot = if g == r.string_index {
                    slot
                } else {
                    gs[g].free(slot);
                    gs[r.string_index].take(i)?
                };
                place[i] = (r.string_index, slot);
                gs[r.string_index].blocks[slot / L].copy_lane_from(slot % L, &b1, 0);
                outs.push(last);
            }
            Ok(outs)
        }
        match &mut self.groups {
            Groups::One(gs) => go(gs, &mut self.place, idx, specs, cancel),
            Groups::Wide4(gs) => go(gs, &mut self.place, idx, specs, cancel),
            Groups::Wide8(gs) => go(gs, &mut self.place, idx, specs, cancel),
            Groups::Wide16(gs) => go(gs, &mut self.place, idx, specs, cancel),
        }
    }
}

/// The values one lane of `m` holds: the string's state, the downhole history and the
/// observation history (its f32 slots count as half a value each).
fn lane_values(m: &EnvModel) -> usize {
    let obs_history = if m.cfg.observation_history > 1 { m.cfg.obs_dim() / 2 } else { 0 };
    3 * m.n + m.history_len() + obs_history + m.sensors.values() + m.extra_values_per_lane()
}

/// Refuse a batch of `lanes` lanes of `dofs` values each beyond [`BATCH_VALUES_MAX`].
fn check_values(n: usize, lanes: usize, dofs: usize, what: &str) -> Result<()> {
    let values = lanes as f64 * dofs as f64;
    if values > BATCH_VALUES_MAX {
        return Err(Error::invalid(
            "num_envs",
            n as f64,
            format!(
                "{what} need {:.1} GB of state (at most {:.1} GB): use fewer environments or elements",
                values * 8.0 / 1e9,
                BATCH_VALUES_MAX * 8.0 / 1e9
            ),
        ));
    }
    Ok(())
}

/// `$body` with `$g` the groups of `$s` (a [`Strings`]) and `L` their width.
macro_rules! with_groups {
    ($s:expr, |$g:ident| $body:expr) => {
        match $s {
            Groups::One($g) => $body,
            Groups::Wide4($g) => $body,
            Groups::Wide8($g) => $body,
            Groups::Wide16($g) => $body,
        }
    };
}

/// `$body` with `$b` the block, `$k` the lane and `$m` the model of environment `$i` of `$s`.
macro_rules! with_lane {
    ($s:expr, $i:expr, |$m:ident, $b:ident, $k:ident| $body:expr) => {{
        let (g, slot) = $s.place[$i];
        match &$s.groups {
            Groups::One(gs) => {
                let ($m, $b, $k) = (&gs[g].model, &gs[g].blocks[slot], 0);
                $body
            }
            Groups::Wide4(gs) => {
                let ($m, $b, $k) = (&gs[g].model, &gs[g].blocks[slot / 4], slot % 4);
                $body
            }
            Groups::Wide8(gs) => {
                let ($m, $b, $k) = (&gs[g].model, &gs[g].blocks[slot / 8], slot % 8);
                $body
            }
            Groups::Wide16(gs) => {
                let ($m, $b, $k) = (&gs[g].model, &gs[g].blocks[slot / 16], slot % 16);
                $body
            }
        }
    }};
}

impl EnvBatch {
    pub fn new(cfg: &EnvConfig, n: usize) -> Result<Self> {
        if n == 0 || n > 1_000_000 {
            return Err(Error::invalid("num_envs", n as f64, "must be an integer in [1, 1000000]"));
        }
        if cfg.bucketed_strings() {
            cfg.validate()?;
            return Ok(EnvBatch::Strings(Box::new(Strings::new(cfg, n)?)));
        }
        let m = EnvModel::new(cfg)?;
        check_values(n, n.next_multiple_of(16), lane_values(&m), &format!("{n} environments of {} DOFs", m.n))?;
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

    /// The model (of the first string, for [`EnvBatch::Strings`]: the strings' models differ
    /// in the string alone).
    pub fn model(&self) -> &EnvModel {
        match self {
            EnvBatch::One(m, _) | EnvBatch::Wide8(m, _) | EnvBatch::Wide16(m, _) => m,
            EnvBatch::Strings(s) => with_groups!(&s.groups, |gs| &gs[0].model),
        }
    }

    fn capacity(&self) -> usize {
        match self {
            EnvBatch::One(_, _) => 1,
            EnvBatch::Wide8(_, b) => b.len() * 8,
            EnvBatch::Wide16(_, b) => b.len() * 16,
            EnvBatch::Strings(s) => s.place.len(),
        }
    }

    /// FE steps × DOFs of one control interval of the whole batch (a measure of its work).
    pub fn interval_work(&self) -> f64 {
        match self {
            EnvBatch::Strings(s) => {
                with_groups!(&s.groups, |gs| gs.iter().map(|g| g.lane_steps() as f64 * g.model.n as f64).sum())
            }
            _ => {
                let m = self.model();
                self.capacity() as f64 * m.steps_per_interval as f64 * m.n as f64
            }
        }
    }

    /// FE steps × DOFs of one environment's warm-up (on the longest string).
    pub fn warmup_work(&self) -> f64 {
        let m = self.model();
        let dofs = match self {
            EnvBatch::Strings(s) => with_groups!(&s.groups, |gs| gs.iter().map(|g| g.model.n).max().unwrap_or(0)),
            _ => m.n,
        };
        m.warmup_intervals.max(1) as f64 * m.steps_per_interval as f64 * dofs as f64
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
        if let EnvBatch::Strings(s) = self {
            return s.reset_with(idx, specs, cancel);
        }
        if let Some((j, r)) = specs.iter().enumerate().find(|(_, r)| r.string_index != 0) {
            return Err(Error::invalid(
                &format!("resets[{j}].string_index"),
                r.string_index as f64,
                "must be 0: the config has one string (pipe_length_buckets draws one of several)",
            ));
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
                EnvBatch::Strings(_) => unreachable!("reset above"),
            }
            outs.push(last);
        }
        Ok(outs)
    }

    /// One control interval of the first `actions.len()` environments (actions
    /// already clipped to [−1, 1]; entries beyond the action interface's dimension are
    /// ignored, missing ones are 0), in parallel over blocks.
    pub fn step<const A: usize>(&mut self, actions: &[[f64; A]], out: &mut [IntervalOut]) -> Result<()> {
        self.step_with(actions, out, &NEVER)
    }

    /// [`EnvBatch::step`] that stops with [`Error::Cancelled`] when `cancel` is
    /// set before a block starts (then every environment must be reset).
    pub fn step_with<const A: usize>(
        &mut self,
        actions: &[[f64; A]],
        out: &mut [IntervalOut],
        cancel: &AtomicBool,
    ) -> Result<()> {
        match self {
            EnvBatch::One(m, b) => {
                let blk = &mut b[0];
                out[0] = blk.interval_on(m.simd, m, &[actions[0]])[0];
                if !b[0].healthy(0, &out[0]) {
                    return Err(unhealthy(0));
                }
                Ok(())
            }
            EnvBatch::Wide8(m, b) => step_blocks(m, b, actions, out, cancel),
            EnvBatch::Wide16(m, b) => step_blocks(m, b, actions, out, cancel),
            EnvBatch::Strings(s) => with_groups!(&mut s.groups, |gs| step_groups(gs, actions, out, cancel)),
        }
    }

    pub fn observe(&self, i: usize, o: &IntervalOut, obs: &mut [f32]) {
        match self {
            EnvBatch::One(m, b) => b[0].observe(m, 0, o, obs),
            EnvBatch::Wide8(m, b) => b[i / 8].observe(m, i % 8, o, obs),
            EnvBatch::Wide16(m, b) => b[i / 16].observe(m, i % 16, o, obs),
            EnvBatch::Strings(s) => with_lane!(s, i, |m, b, k| b.observe(m, k, o, obs)),
        }
    }

    /// The friction and cutting-torque factor environment `i` drills with now.
    pub fn formation(&self, i: usize) -> (Friction, f64) {
        match self {
            EnvBatch::One(_, b) => b[0].formation(0),
            EnvBatch::Wide8(_, b) => b[i / 8].formation(i % 8),
            EnvBatch::Wide16(_, b) => b[i / 16].formation(i % 16),
            EnvBatch::Strings(s) => with_lane!(s, i, |_m, b, k| b.formation(k)),
        }
    }

    /// The string environment `i` drills in this episode (an index into
    /// [`EnvConfig::episode_strings`]; 0 for a fixed string).
    pub fn string_of(&self, i: usize) -> usize {
        match self {
            EnvBatch::Strings(s) => s.place[i].0,
            _ => 0,
        }
    }

    pub fn episode(&self, i: usize) -> EpisodeOut {
        match self {
            EnvBatch::One(m, b) => b[0].episode(m, 0),
            EnvBatch::Wide8(m, b) => b[i / 8].episode(m, i % 8),
            EnvBatch::Wide16(m, b) => b[i / 16].episode(m, i % 16),
            EnvBatch::Strings(s) => with_lane!(s, i, |m, b, k| b.episode(m, k)),
        }
    }
}
