//! The Monte Carlo of the coupled axial–torsional string with the drag bit
//! (`Params.bit_model = rgd`): the sampler [`crate::montecarlo`] dispatches to.
//!
//! Each sample is one coupled path ([`crate::rgd::Rgd`], the path `simulate` runs), started at
//! rest from one validated template and drawing its friction noise from stream `(seed, s)`. The
//! samples of a chunk are stepped in blocks of [`lanes`] side by side ([`RgdBlock`], inside
//! [`Simd::run`]: the sweeps and the bit law run in SIMD over the lanes, the delay buffers lane by
//! lane); each lane does the scalar step's floating-point operations in the same order, so sample
//! `s` is the scalar path on stream `(seed, s)` bit for bit and sample 0 is `simulate_rgd(p, seed)`,
//! on every SIMD path. The chunks run in parallel under rayon and are reduced by the Monte Carlo's
//! fixed tree, so the result is bit-identical whatever the thread count and the shards.
//!
//! What a sample contributes is what a paper-law sample does, in the same frame: `q` the
//! string's twist at the bit (rad), `u = ω − q̇_bit` the bit's rotary speed Ω (rad/s), the
//! stick indicator the law's exact decision (Ω = 0), debounced into stick phases by
//! `min_phase_s` as with the Karnopp law. The axial side, per sample over the whole run
//! ([`crate::montecarlo::AxialStats`]): the ROP `(U(t_end) − U(0))/t_end`, the mean WOB over every
//! step, the contact losses and the share of steps off bottom (sample 0's are those of
//! `simulate_rgd(p, seed, 1).summary(0.0, a)`).
//!
//! Cost and memory (`docs/rgd.md`, "The Monte Carlo's cost per SIMD path"): 2.4–5.3× the paper
//! law's CPU time per sample-step (scalar, AVX2, AVX-512), most of the excess in the delay
//! buffers' writes; one delay buffer of `8·(history_points + 2)` bytes per sample of a block.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use crate::kernel::Simd;
use crate::montecarlo::{lanes, ChunkOut, McOptions, Plan, CHUNK};
use crate::rgd::lanes::RgdBlock;
use crate::rgd::Rgd;
use crate::sim::{too_many_events, Events, Params, Tracker};
use crate::{cancelled, Result, CANCEL_CHECK_STEPS};

/// A run's validated template path (at rest, the string hanging in static equilibrium).
pub(crate) struct RgdSampler {
    template: Rgd,
}

impl RgdSampler {
    /// Validates `p` (every drag-bit, axial and hook field, the time step against both strings).
    pub(crate) fn new(p: &Params) -> Result<Self> {
        Ok(RgdSampler { template: Rgd::new(p, 0)? })
    }

    pub(crate) fn dt(&self) -> f64 {
        self.template.dt
    }

    /// Chunk `c` (samples `c·CHUNK ..`), in blocks of [`lanes`] samples stepped side by side.
    pub(crate) fn run_chunk(
        &self,
        simd: Simd,
        o: &McOptions,
        pl: &Plan,
        c: usize,
        progress: &AtomicUsize,
        cancel: &AtomicBool,
    ) -> Result<ChunkOut> {
        match lanes(simd) {
            8 => simd.run(
                #[inline(always)]
                || self.chunk::<8>(o, pl, c, progress, cancel),
            ),
            _ => simd.run(
                #[inline(always)]
                || self.chunk::<16>(o, pl, c, progress, cancel),
            ),
        }
    }

    #[inline(always)]
    fn chunk<const L: usize>(
        &self,
        o: &McOptions,
        pl: &Plan,
        c: usize,
        progress: &AtomicUsize,
        cancel: &AtomicBool,
    ) -> Result<ChunkOut> {
        let s0 = c * CHUNK;
        let s1 = (s0 + CHUNK).min(pl.n);
        let mut out = ChunkOut::try_new(pl, s1 - s0)?;
        let ns = pl.snap_steps.len();
        let t = &self.template;
        for b0 in (s0..s1).step_by(L) {
            let active = (s1 - b0).min(L);
            let mut blk = RgdBlock::<L>::try_new(t, o.seed, b0 as u64, active)?;
            let mut tracker = Tracker::<L>::exact(pl.min_steps);
            let mut next_snap = 0usize;
            let mut block_events: Vec<Events> = vec![Events::default(); active];
            // the axial side: the depth at the start, the WOB's sum over the steps (in step
            // order, as `RgdTrajectory::summary` sums), the contact losses and the steps off bottom
            let mut u_start = [0.0; L];
            let mut u_end = [0.0; L];
            let mut wob_sum = [0.0; L];
            let mut contact = [true; L];
            let mut losses = [0u64; L];
            let mut off = [0u64; L];
            for i in 0..=pl.n_steps {
                if i % CANCEL_CHECK_STEPS == 0 {
                    cancelled(cancel)?;
                    if block_events.iter().map(Events::len).sum::<usize>() + out.events_mut().len()
                        > pl.events_per_chunk
                    {
                        return Err(too_many_events(o.min_phase_s));
                    }
                }
                // a non-finite state is an error of `advance` (Error::Diverged)
                let st = blk.advance(t)?;
                let q = st.bit_twist_rad;
                let stuck = tracker.update(&q, &st.law.stuck, i as u64, active, |l, ent, step, qe| {
                    block_events[l].push((b0 + l) as u32, ent, step as f64 * pl.dt, qe)
                });
                for k in 0..L {
                    wob_sum[k] += st.law.wob_n[k];
                    losses[k] += (contact[k] & !st.law.contact[k]) as u64;
                    off[k] += !st.law.contact[k] as u64;
                }
                contact = st.law.contact;
                if i == 0 {
                    u_start = st.bit_depth_m;
                }
                if i == pl.n_steps {
                    u_end = st.bit_depth_m;
                }
                let u = st.bit_speed_rad_s;
                if i % pl.k == 0 {
                    for l in 0..active {
                        out.record(pl, i / pl.k, b0 - s0 + l, q[l], u[l], stuck[l]);
                    }
                }
                if next_snap < ns && pl.snap_steps[next_snap] == i as u64 {
                    for l in 0..active {
                        out.snapshot(next_snap, q[l], u[l], stuck[l]);
                    }
                    next_snap += 1;
                }
            }
            for e in block_events {
                out.events_mut().extend(e);
            }
            let (steps, t_end) = ((pl.n_steps + 1) as f64, pl.n_steps as f64 * pl.dt);
            for l in 0..active {
                out.axial(
                    (u_end[l] - u_start[l]) / (t_end - 0.0),
                    wob_sum[l] / steps,
                    losses[l],
                    off[l] as f64 / steps,
                );
            }
            if out.events_mut().len() > pl.events_per_chunk {
                return Err(too_many_events(o.min_phase_s));
            }
            progress.fetch_add(active, Ordering::Relaxed);
        }
        Ok(out)
    }
}
