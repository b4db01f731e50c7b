//! Monte Carlo simulation: many seeded sample paths run in parallel (rayon),
//! reduced to the statistics of the paper's Section 3.2 and Figs. 5-9.
//!
//! Samples are grouped into fixed chunks of [`CHUNK`] samples, the leaves of a
//! fixed binary tree: node `(level h, index k)` holds chunks `[k·2^h, (k+1)·2^h)`
//! and is the combination of its two children, left then right. Sample `s`
//! always draws its noise from stream `(seed, s)`. The results are therefore
//! bit-identical whatever the number of threads, and whatever the shards a run
//! is split into ([`monte_carlo_chunks`] runs any range of chunks and returns
//! the tree's nodes that tile it, [`monte_carlo_merge`] combines nodes from
//! anywhere: the order of additions is the tree's, never the shards'). A
//! node's bytes carry a format version and a checksum, and every node is
//! checked against the run's plan before it is combined.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use crate::bitrock::BitModel;
use crate::kernel::Simd;
pub use crate::sim::MAX_EVENTS;
use crate::sim::{
    check_min_phase, check_record_every, diverged, min_steps, too_many_events, Block, Events, Integrator, Params,
    Tracker, PAPER_STICK_BAND_RAD_S,
};
use crate::{cancelled, check, try_extend, try_vec, try_with_capacity, Error, Result, CANCEL_CHECK_STEPS};

/// Samples stepped together in SIMD lanes on a path: 8 for AVX2 (16 registers),
/// 16 otherwise. A sample's path never depends on it (see [`crate::kernel`]).
pub fn lanes(simd: Simd) -> usize {
    match simd {
        Simd::Avx2 => 8,
        _ => 16,
    }
}
/// Samples per parallel task (a multiple of every path's [`lanes`]).
pub const CHUNK: usize = 64;

/// A (q, u) grid on which the probability densities of eqs. 14-15 are taken.
#[derive(Clone, Debug, PartialEq)]
pub struct PdfGrid {
    pub q_min_rad: f64,
    pub q_max_rad: f64,
    pub n_q: usize,
    pub u_min_rad_s: f64,
    pub u_max_rad_s: f64,
    pub n_u: usize,
}

#[derive(Clone, Debug)]
pub struct McOptions {
    pub n_samples: usize,
    pub seed: u64,
    /// statistics every `record_every` steps
    pub record_every: usize,
    /// times (s, ascending) at which every sample's state is kept and densities taken
    pub snapshot_times_s: Vec<f64>,
    pub pdf_grid: Option<PdfGrid>,
    /// keep every sample's path (at the `record_every` times) inside this window, s
    pub path_window_s: Option<(f64, f64)>,
    /// shortest stick or slip phase that counts, s
    pub min_phase_s: f64,
    /// the paper law's stick indicator band, rad/s (see `sim::Tracker`)
    pub paper_stick_band_rad_s: f64,
}

impl Default for McOptions {
    fn default() -> Self {
        McOptions {
            n_samples: 2000,
            seed: 0,
            record_every: 5,
            snapshot_times_s: vec![],
            pdf_grid: None,
            path_window_s: None,
            min_phase_s: 0.05,
            paper_stick_band_rad_s: PAPER_STICK_BAND_RAD_S,
        }
    }
}

#[derive(Clone, Debug, Default)]
pub struct McResult {
    pub n_samples: usize,
    pub t_s: Vec<f64>,
    pub mean_displacement_rad: Vec<f64>,
    pub std_displacement_rad: Vec<f64>,
    pub mean_relative_velocity_rad_s: Vec<f64>,
    pub std_relative_velocity_rad_s: Vec<f64>,
    /// share of samples stuck at each time
    pub stuck_fraction: Vec<f64>,
    /// snapshot times actually used (multiples of Δt), s
    pub snapshot_t_s: Vec<f64>,
    /// `[n_snapshots][n_samples]`, row-major
    pub snapshot_displacement_rad: Vec<f64>,
    pub snapshot_relative_velocity_rad_s: Vec<f64>,
    pub snapshot_stuck: Vec<bool>,
    /// eq. 14: `[n_snapshots][n_q][n_u]`, 1/(rad·rad/s)
    pub pdf_slip: Vec<f64>,
    /// eq. 15: `[n_snapshots][n_q]`, 1/rad
    pub pdf_stick: Vec<f64>,
    /// every sample's stick-phase boundaries, ordered by sample then time
    pub events: Events,
    /// times of the kept paths, s
    pub path_t_s: Vec<f64>,
    /// `[n_samples][n_path_times]`, row-major
    pub path_displacement_rad: Vec<f64>,
    pub path_relative_velocity_rad_s: Vec<f64>,
    /// The axial side of every sample with `bit_model = rgd` (`[n_samples]`; empty with the
    /// paper's law, which has no axial motion).
    pub axial: AxialStats,
}

/// What each sample of a drag-bit Monte Carlo did axially over the whole run (steps
/// `0..=n_steps`), the sample's own figures (`[n_samples]` each, samples in order).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AxialStats {
    /// ROP: the bit's mean axial advance rate, `(U(t_end) − U(0))/t_end`, m/s
    pub rop_m_s: Vec<f64>,
    /// the mean weight on bit over every step, N
    pub mean_wob_n: Vec<f64>,
    /// the number of contact losses (bit bounce: the bit leaving the rock), -
    pub contact_loss_count: Vec<u64>,
    /// the share of the steps off bottom (no contact), -
    pub off_bottom_fraction: Vec<f64>,
}

impl AxialStats {
    fn try_with_capacity(m: usize) -> Result<Self> {
        let what = "the Monte Carlo's axial statistics";
        Ok(AxialStats {
            rop_m_s: try_with_capacity(m, what)?,
            mean_wob_n: try_with_capacity(m, what)?,
            contact_loss_count: try_with_capacity(m, what)?,
            off_bottom_fraction: try_with_capacity(m, what)?,
        })
    }
    fn len(&self) -> usize {
        self.rop_m_s.len()
    }
    fn extend(&mut self, o: AxialStats) -> Result<()> {
        let what = "the Monte Carlo's axial statistics";
        try_extend(&mut self.rop_m_s, o.rop_m_s, what)?;
        try_extend(&mut self.mean_wob_n, o.mean_wob_n, what)?;
        try_extend(&mut self.contact_loss_count, o.contact_loss_count, what)?;
        try_extend(&mut self.off_bottom_fraction, o.off_bottom_fraction, what)
    }
}

/// Running mean and sum of squared deviations (Welford; Chan et al. to combine):
/// exact zero spread for identical samples, no cancellation.
#[derive(Clone, Debug, Default)]
struct Moments {
    mean: Vec<f64>,
    m2: Vec<f64>,
}

impl Moments {
    fn new(n: usize) -> Result<Self> {
        Ok(Moments {
            mean: try_vec(n, 0.0, "the Monte Carlo statistics")?,
            m2: try_vec(n, 0.0, "the Monte Carlo statistics")?,
        })
    }
    /// Add `x` at index `r` as the `count`-th value (1-based).
    #[inline(always)]
    fn push(&mut self, r: usize, x: f64, count: f64) {
        let d = x - self.mean[r];
        self.mean[r] += d / count;
        self.m2[r] += d * (x - self.mean[r]);
    }
    /// Combine with `o` (n_a, n_b values each).
    fn merge(&mut self, na: f64, o: &Moments, nb: f64) {
        if na == 0.0 {
            self.mean.clone_from(&o.mean);
            self.m2.clone_from(&o.m2);
            return;
        }
        let n = na + nb;
        for r in 0..self.mean.len() {
            let d = o.mean[r] - self.mean[r];
            self.mean[r] += d * (nb / n);
            self.m2[r] += o.m2[r] + d * d * (na * nb / n);
        }
    }
}

/// The statistics of the samples of one node of the tree.
#[derive(Clone, Debug)]
pub(crate) struct ChunkOut {
    n: usize,
    q: Moments,
    u: Moments,
    n_stuck: Vec<u64>,
    snap_q: Vec<Vec<f64>>, // [snap][sample in chunk]
    snap_u: Vec<Vec<f64>>,
    snap_stuck: Vec<Vec<bool>>,
    events: Events,
    path_q: Vec<f64>, // [sample in chunk][path time]
    path_u: Vec<f64>,
    /// [sample in chunk]; empty with the paper's law
    axial: AxialStats,
}

/// Most samples one Monte Carlo takes.
pub const MAX_SAMPLES: usize = 100_000_000;

/// `monte_carlo`'s `n_samples` range (a row of [`crate::env::FIELD_BOUNDS`]; its other options'
/// are [`crate::sim::bounds`]').
pub const N_SAMPLES: crate::bounds::FieldBound =
    crate::bounds::FieldBound::new("monte_carlo", "n_samples", 1.0, MAX_SAMPLES as f64, "-").also("an integer");
/// Most bins along one axis of the density grid.
pub const MAX_PDF_BINS: usize = 100_000;
/// The density grid's bin counts, `PdfGrid.n_q` and `PdfGrid.n_u` (rows of [`crate::env::FIELD_BOUNDS`]).
pub const PDF_BINS: [crate::bounds::FieldBound; 2] = {
    let q = crate::bounds::FieldBound::new("PdfGrid", "n_q", 1.0, MAX_PDF_BINS as f64, "-")
        .also("an integer; snapshots x n_q x n_u at most 50000000 cells");
    [q, crate::bounds::FieldBound { field: "n_u", ..q }]
};
/// Most cells of all density grids (snapshots × n_q × n_u).
pub const MAX_PDF_CELLS: f64 = 5.0e7;
/// Most kept values of snapshots or of paths (each).
pub const MAX_KEPT_VALUES: f64 = 2.0e8;
/// Most bytes of per-node statistics held at once by the tree's reduction.
pub const MAX_STATS_BYTES: f64 = 4.0e9;
/// Bytes of statistics per record and chunk (two Welford pairs and a stuck count).
const STATS_BYTES_PER_RECORD: f64 = 36.0;

/// The validated shape of a run: everything [`run_chunk`] needs besides the integrator.
pub(crate) struct Plan {
    pub(crate) n: usize,
    pub(crate) n_steps: usize,
    pub(crate) k: usize,
    n_rec: usize,
    pub(crate) dt: f64,
    pub(crate) snap_steps: Vec<u64>,
    /// kept paths: record indices [r0, r1)
    path_rec: Option<(usize, usize)>,
    pub(crate) min_steps: u32,
    n_chunks: usize,
    pub(crate) events_per_chunk: usize,
    /// whether the samples have an axial side (`bit_model = rgd`)
    axial: bool,
}

impl Plan {
    fn new(p: &Params, o: &McOptions, dt: f64) -> Result<Self> {
        N_SAMPLES.check_count("n_samples", o.n_samples)?;
        let n_steps = p.n_steps();
        check_record_every(o.record_every, n_steps)?;
        check_min_phase(o.min_phase_s, p)?;
        crate::sim::bounds::PAPER_STICK_BAND[1].check(o.paper_stick_band_rad_s)?;
        let k = o.record_every;
        let n_rec = n_steps / k + 1;
        let n = o.n_samples;
        let snap_steps = snapshot_steps(&o.snapshot_times_s, dt, n_steps, p.duration_s)?;
        if let Some(g) = &o.pdf_grid {
            check_grid(g)?;
            let cells = snap_steps.len() as f64 * g.n_q as f64 * g.n_u as f64;
            if cells > MAX_PDF_CELLS {
                return Err(Error::invalid(
                    "pdf_grid",
                    cells,
                    format!("snapshots x n_q x n_u must be at most {MAX_PDF_CELLS:e} cells"),
                ));
            }
        }
        let path_rec = match o.path_window_s {
            None => None,
            Some(w) => Some(path_records(w, dt, k, n_rec, n, p.duration_s)?),
        };
        let n_chunks = n.div_ceil(CHUNK);
        // memory: every chunk's statistics are kept until the ordered merge
        // memory: the tree's reduction holds at most two nodes per level on each of
        // (at most 64) threads at once; counted for 64 threads so the limit never depends on the machine
        let live = 2.0 * (height(n_chunks) as f64 + 2.0) * n_chunks.min(64) as f64;
        let stats_bytes = live * n_rec as f64 * STATS_BYTES_PER_RECORD;
        if stats_bytes > MAX_STATS_BYTES {
            return Err(Error::invalid(
                "record_every",
                k as f64,
                format!("{n} samples x {n_rec} records need {:.1} GB of statistics: raise record_every or use fewer samples", stats_bytes / 1e9),
            ));
        }
        if snap_steps.len() as f64 * n as f64 > MAX_KEPT_VALUES {
            return Err(Error::invalid(
                "snapshot_times_s",
                snap_steps.len() as f64,
                format!("{} snapshots x {n} samples is more than {MAX_KEPT_VALUES:e} values", snap_steps.len()),
            ));
        }
        Ok(Plan {
            n,
            n_steps,
            k,
            n_rec,
            dt,
            snap_steps,
            path_rec,
            min_steps: min_steps(o.min_phase_s, dt),
            n_chunks,
            events_per_chunk: (MAX_EVENTS / n_chunks).max(1),
            axial: p.bit_model == BitModel::Rgd,
        })
    }
}

fn snapshot_steps(times: &[f64], dt: f64, n_steps: usize, duration_s: f64) -> Result<Vec<u64>> {
    let mut out = Vec::with_capacity(times.len());
    let mut last = -1i64;
    for (i, &t) in times.iter().enumerate() {
        let field = format!("snapshot_times_s[{i}]");
        check::non_negative(&field, t, "s")?;
        let s = (t / dt).round();
        if s > n_steps as f64 {
            return Err(Error::invalid(&field, t, format!("must be <= duration_s = {duration_s}")));
        }
        let s = s as i64;
        if s <= last {
            return Err(Error::invalid(&field, t, "snapshot times must be strictly increasing (by at least dt_s)"));
        }
        last = s;
        out.push(s as u64);
    }
    Ok(out)
}

fn check_grid(g: &PdfGrid) -> Result<()> {
    for ((min, lo), (max, hi), n, bins) in [
        (("pdf_grid.q_min_rad", g.q_min_rad), ("pdf_grid.q_max_rad", g.q_max_rad), g.n_q, &PDF_BINS[0]),
        (("pdf_grid.u_min_rad_s", g.u_min_rad_s), ("pdf_grid.u_max_rad_s", g.u_max_rad_s), g.n_u, &PDF_BINS[1]),
    ] {
        check::finite(min, lo)?;
        check::finite(max, hi)?;
        if hi <= lo {
            return Err(Error::invalid(max, hi, format!("must be > {min} = {lo}")));
        }
        let width = (hi - lo) / n.max(1) as f64;
        if width.is_nan() || width <= 0.0 {
            return Err(Error::invalid(max, hi, "the bins must have a representable width"));
        }
        bins.check_count(&bins.path(), n)?;
    }
    Ok(())
}

/// The record indices `[r0, r1)` of a path window `(t0, t1)` s.
fn path_records(
    (t0, t1): (f64, f64),
    dt: f64,
    k: usize,
    n_rec: usize,
    n: usize,
    duration_s: f64,
) -> Result<(usize, usize)> {
    check::non_negative("path_window_s[0]", t0, "s")?;
    check::finite("path_window_s[1]", t1)?;
    if t1 < t0 {
        return Err(Error::invalid("path_window_s[1]", t1, format!("must be >= path_window_s[0] = {t0}")));
    }
    let rec = |t: f64| (t / dt / k as f64).clamp(0.0, n_rec as f64);
    let r0 = rec(t0).ceil() as usize;
    let r1 = (rec(t1).floor() as usize + 1).min(n_rec);
    let count = r1.saturating_sub(r0);
    if count == 0 {
        return Err(Error::invalid(
            "path_window_s",
            t0,
            format!(
                "the window [{t0}, {t1}] s holds no recorded time (records every {} s up to {duration_s} s)",
                k as f64 * dt
            ),
        ));
    }
    if (count as f64) * (n as f64) > MAX_KEPT_VALUES {
        return Err(Error::invalid(
            "path_window_s",
            t1 - t0,
            format!("keeping these paths needs more than {MAX_KEPT_VALUES:e} values; narrow the window or raise record_every"),
        ));
    }
    Ok((r0, r0 + count))
}

/// Run chunk `c` (samples `c·CHUNK ..`) block by block.
#[inline(always)]
fn run_chunk<const LANES: usize>(
    simd: Simd,
    it: &Integrator,
    o: &McOptions,
    pl: &Plan,
    c: usize,
    progress: &AtomicUsize,
    cancel: &AtomicBool,
) -> Result<ChunkOut> {
    let s0 = c * CHUNK;
    let s1 = (s0 + CHUNK).min(pl.n);
    let m = s1 - s0;
    let np = pl.path_rec.map(|(a, b)| b - a).unwrap_or(0);
    let ns = pl.snap_steps.len();
    let what = "the Monte Carlo statistics";
    let mut out = ChunkOut {
        n: m,
        q: Moments::new(pl.n_rec)?,
        u: Moments::new(pl.n_rec)?,
        n_stuck: try_vec(pl.n_rec, 0, what)?,
        snap_q: (0..ns).map(|_| try_with_capacity(m, what)).collect::<Result<_>>()?,
        snap_u: (0..ns).map(|_| try_with_capacity(m, what)).collect::<Result<_>>()?,
        snap_stuck: (0..ns).map(|_| try_with_capacity(m, what)).collect::<Result<_>>()?,
        events: Events::default(),
        path_q: try_vec(m * np, 0.0, "the kept paths")?,
        path_u: try_vec(m * np, 0.0, "the kept paths")?,
        axial: AxialStats::default(),
    };
    for b0 in (s0..s1).step_by(LANES) {
        let active = (s1 - b0).min(LANES);
        let mut blk = Block::<LANES>::try_from_rest(it, o.seed, b0 as u64)?;
        let mut tracker = Tracker::<LANES>::new(it, pl.min_steps, o.paper_stick_band_rad_s)?;
        let mut next_snap = 0usize;
        let mut block_events: Vec<Events> = vec![Events::default(); LANES];
        for i in 0..=pl.n_steps {
            if i % CANCEL_CHECK_STEPS == 0 {
                cancelled(cancel)?;
                if block_events.iter().map(Events::len).sum::<usize>() + out.events.len() > pl.events_per_chunk {
                    return Err(too_many_events(o.min_phase_s));
                }
            }
            let q = blk.bit_q();
            let st = blk.advance_on(it, simd);
            let stuck = tracker.update(&q, &st.stuck, i as u64, active, |l, ent, step, qe| {
                block_events[l].push((b0 + l) as u32, ent, step as f64 * pl.dt, qe)
            });
            if i % pl.k == 0 {
                let r = i / pl.k;
                for l in 0..active {
                    if !q[l].is_finite() {
                        return Err(diverged(i as f64 * pl.dt));
                    }
                    let count = (b0 - s0 + l + 1) as f64;
                    out.q.push(r, q[l], count);
                    out.u.push(r, st.u[l], count);
                    out.n_stuck[r] += stuck[l] as u64;
                }
                if let Some((ra, rb)) = pl.path_rec {
                    if r >= ra && r < rb {
                        for l in 0..active {
                            let idx = (b0 - s0 + l) * np + (r - ra);
                            out.path_q[idx] = q[l];
                            out.path_u[idx] = st.u[l];
                        }
                    }
                }
            }
            if next_snap < ns && pl.snap_steps[next_snap] == i as u64 {
                for l in 0..active {
                    out.snap_q[next_snap].push(q[l]);
                    out.snap_u[next_snap].push(st.u[l]);
                    out.snap_stuck[next_snap].push(stuck[l]);
                }
                next_snap += 1;
            }
        }
        // a non-finite state never becomes finite again: checking the end catches any step
        for l in 0..active {
            if !blk.q().iter().chain(blk.v().iter()).all(|x| x[l].is_finite()) {
                return Err(diverged(pl.n_steps as f64 * pl.dt));
            }
        }
        for e in block_events.into_iter().take(active) {
            out.events.extend(e);
        }
        if out.events.len() > pl.events_per_chunk {
            return Err(too_many_events(o.min_phase_s));
        }
        progress.fetch_add(active, Ordering::Relaxed);
    }
    Ok(out)
}

impl ChunkOut {
    /// `self` (the left node) followed by `right`, the samples in order.
    fn combine(mut self, right: ChunkOut) -> Result<ChunkOut> {
        let (na, nb) = (self.n as f64, right.n as f64);
        self.q.merge(na, &right.q, nb);
        self.u.merge(na, &right.u, nb);
        self.n += right.n;
        for (a, b) in self.n_stuck.iter_mut().zip(&right.n_stuck) {
            *a += *b;
        }
        for (s, (q, (u, st))) in
            right.snap_q.into_iter().zip(right.snap_u.into_iter().zip(right.snap_stuck)).enumerate()
        {
            try_extend(&mut self.snap_q[s], q, "the snapshots")?;
            try_extend(&mut self.snap_u[s], u, "the snapshots")?;
            try_extend(&mut self.snap_stuck[s], st, "the snapshots")?;
        }
        try_extend(&mut self.events.sample, right.events.sample, "the events")?;
        try_extend(&mut self.events.entering, right.events.entering, "the events")?;
        try_extend(&mut self.events.time_s, right.events.time_s, "the events")?;
        try_extend(&mut self.events.displacement_rad, right.events.displacement_rad, "the events")?;
        try_extend(&mut self.path_q, right.path_q, "the kept paths")?;
        try_extend(&mut self.path_u, right.path_u, "the kept paths")?;
        self.axial.extend(right.axial)?;
        Ok(self)
    }
}

/// The tree's height for `n_chunks` leaves: the root is node `(height, 0)`.
fn height(n_chunks: usize) -> u32 {
    n_chunks.next_power_of_two().trailing_zeros()
}

/// Chunks `[first, end)` of node `(level, index)`, cut at the last chunk.
fn node_range(level: u32, index: usize, n_chunks: usize) -> (usize, usize) {
    let first = index << level;
    (first, ((index + 1) << level).min(n_chunks))
}

/// Reduce node `(level, index)` from its leaves: the two halves in parallel
/// (rayon's join), then combined left to right.
fn reduce(
    level: u32,
    index: usize,
    leaf: &(dyn Fn(usize) -> Result<ChunkOut> + Sync),
    n_chunks: usize,
) -> Result<ChunkOut> {
    if level == 0 {
        return leaf(index);
    }
    let right_first = (2 * index + 1) << (level - 1);
    if right_first >= n_chunks {
        return reduce(level - 1, 2 * index, leaf, n_chunks);
    }
    let (a, b) = rayon::join(
        || reduce(level - 1, 2 * index, leaf, n_chunks),
        || reduce(level - 1, 2 * index + 1, leaf, n_chunks),
    );
    a?.combine(b?)
}

/// The tree's nodes that exactly tile chunks `[first, end)`, largest first, left to right.
fn tiling(first: usize, end: usize, n_chunks: usize) -> Vec<(u32, usize)> {
    let h = height(n_chunks);
    // past the last chunk the tree's leaves are empty: a range that ends there may use the cut nodes
    let end_p = if end == n_chunks { 1usize << h } else { end };
    let mut out = vec![];
    let mut a = first;
    while a < end_p && a < n_chunks {
        let mut level = 0;
        while level < h && a.is_multiple_of(1 << (level + 1)) && a + (1 << (level + 1)) <= end_p {
            level += 1;
        }
        out.push((level, a >> level));
        a += 1 << level;
    }
    out
}

/// The statistics of a node of the tree, for a run split over processes or
/// machines: made by [`monte_carlo_chunks`], turned into bytes with
/// [`Partial::to_bytes`] (or [`Partial::write_into`]), and combined by
/// [`monte_carlo_merge`] (or [`monte_carlo_merge_bytes`]).
#[derive(Clone, Debug)]
pub struct Partial {
    fingerprint: u64,
    level: u32,
    index: usize,
    out: ChunkOut,
}

/// A stable 64-bit fingerprint (FNV-1a) of everything that shapes a run.
fn fingerprint(p: &Params, o: &McOptions) -> u64 {
    let text = format!("{p:?}|{o:?}|chunk={CHUNK}");
    text.bytes().fold(FNV_OFFSET, |h, b| (h ^ b as u64).wrapping_mul(FNV_PRIME))
}

const FNV_OFFSET: u64 = 0xCBF2_9CE4_8422_2325;
const FNV_PRIME: u64 = 0x0000_0100_0000_01B3;

/// The first 8 bytes of a partial's bytes.
const PARTIAL_MAGIC: &[u8; 8] = b"SSMCPART";
/// The magic of the first format (no version, no checksum).
const PARTIAL_MAGIC_V1: &[u8; 8] = b"SSMCPRT1";
/// The format of [`Partial::to_bytes`] (3: the axial statistics added at the end; 2 had none):
/// the header is the magic, this version,
/// the payload's length (bytes) and its checksum ([`partial_checksum`]), each
/// a little-endian u64 after the magic; the payload follows.
pub const PARTIAL_FORMAT_VERSION: u64 = 3;
/// Bytes of the header.
const HEADER_BYTES: usize = 32;
/// Bytes of the payload's fixed start (fingerprint, level, index, samples).
const FIXED_BYTES: usize = 32;

/// The checksum of a partial's payload: FNV-1a over its little-endian 64-bit
/// words (the last one zero-padded). Each step is a bijection of the running
/// hash, so a change confined to one word (any flipped bit) always changes it.
/// Looks at `cancel` every 8 MB.
pub fn partial_checksum(payload: &[u8], cancel: &AtomicBool) -> Result<u64> {
    let mut h = FNV_OFFSET;
    for block in payload.chunks(1 << 23) {
        cancelled(cancel)?;
        let (words, tail) = block.as_chunks::<8>();
        for w in words {
            h = (h ^ u64::from_le_bytes(*w)).wrapping_mul(FNV_PRIME);
        }
        if !tail.is_empty() {
            let mut last = [0u8; 8];
            last[..tail.len()].copy_from_slice(tail);
            h = (h ^ u64::from_le_bytes(last)).wrapping_mul(FNV_PRIME);
        }
    }
    Ok(h)
}

/// What the fixed start of a partial's bytes says, read without decoding the rest.
#[derive(Clone, Copy, Debug)]
struct NodeId {
    fingerprint: u64,
    level: u64,
    index: u64,
    n: u64,
}

fn not_partial(field: &str, why: impl std::fmt::Display) -> Error {
    Error::invalid(field, f64::NAN, format!("is not a Monte Carlo partial result: {why}"))
}

/// The header and the node of `b` (cheap: no copy, no checksum).
fn read_head(b: &[u8], field: &str) -> Result<NodeId> {
    if b.len() >= 8 && &b[..8] == PARTIAL_MAGIC_V1 {
        return Err(not_partial(
            field,
            format!("format version 1 (an older stickslip); this one reads version {PARTIAL_FORMAT_VERSION}: run the shard again"),
        ));
    }
    if b.len() < 8 || &b[..8] != PARTIAL_MAGIC {
        return Err(not_partial(field, "wrong header"));
    }
    if b.len() < HEADER_BYTES + FIXED_BYTES {
        return Err(not_partial(field, format!("truncated ({} bytes)", b.len())));
    }
    let word = |i: usize| u64::from_le_bytes(b[8 * i..8 * i + 8].try_into().expect("8 bytes"));
    if word(1) != PARTIAL_FORMAT_VERSION {
        return Err(not_partial(
            field,
            format!("format version {} (this stickslip reads version {PARTIAL_FORMAT_VERSION})", word(1)),
        ));
    }
    let payload = (b.len() - HEADER_BYTES) as u64;
    if word(2) != payload {
        return Err(not_partial(
            field,
            format!("its header announces {} payload bytes, {payload} are there (truncated or padded)", word(2)),
        ));
    }
    Ok(NodeId { fingerprint: word(4), level: word(5), index: word(6), n: word(7) })
}

/// The checksum in the header of `b` (already read by [`read_head`]) matches its payload.
fn verify_checksum(b: &[u8], field: &str, cancel: &AtomicBool) -> Result<()> {
    let want = u64::from_le_bytes(b[24..32].try_into().expect("8 bytes"));
    if partial_checksum(&b[HEADER_BYTES..], cancel)? != want {
        return Err(not_partial(field, "its checksum does not match its data (corrupted in transit or storage)"));
    }
    Ok(())
}

impl Partial {
    /// Samples this node holds.
    pub fn n_samples(&self) -> usize {
        self.out.n
    }

    /// Chunks `[first, end)` this node holds.
    pub fn chunks(&self) -> (usize, usize) {
        let first = self.index << self.level;
        (first, first + self.out.n.div_ceil(CHUNK))
    }

    fn id(&self) -> NodeId {
        NodeId {
            fingerprint: self.fingerprint,
            level: self.level as u64,
            index: self.index as u64,
            n: self.out.n as u64,
        }
    }

    /// The length of [`Partial::to_bytes`]'s output, bytes.
    pub fn encoded_len(&self) -> usize {
        let c = &self.out;
        let f = |n: usize| 8 + 8 * n;
        let b = |n: usize| 8 + n;
        let mut len = HEADER_BYTES + FIXED_BYTES;
        len += f(c.q.mean.len()) + f(c.q.m2.len()) + f(c.u.mean.len()) + f(c.u.m2.len()) + f(c.n_stuck.len());
        len += 8;
        for s in 0..c.snap_q.len() {
            len += f(c.snap_q[s].len()) + f(c.snap_u[s].len()) + b(c.snap_stuck[s].len());
        }
        let e = &c.events;
        len += f(e.sample.len()) + b(e.entering.len()) + f(e.time_s.len()) + f(e.displacement_rad.len());
        let a = &c.axial;
        len + f(c.path_q.len())
            + f(c.path_u.len())
            + f(a.rop_m_s.len())
            + f(a.mean_wob_n.len())
            + f(a.contact_loss_count.len())
            + f(a.off_bottom_fraction.len())
    }

    /// Write the node's portable bytes (little-endian; [`PARTIAL_FORMAT_VERSION`])
    /// into `buf`, which must be [`Partial::encoded_len`] bytes long.
    pub fn write_into(&self, buf: &mut [u8]) {
        assert_eq!(buf.len(), self.encoded_len(), "the buffer of a partial must be encoded_len() bytes");
        let c = &self.out;
        let mut w = Writer { b: buf, pos: 0 };
        w.put(PARTIAL_MAGIC);
        w.u64(PARTIAL_FORMAT_VERSION);
        w.u64((w.b.len() - HEADER_BYTES) as u64);
        w.u64(0); // the checksum, below
        w.u64(self.fingerprint);
        w.u64(self.level as u64);
        w.u64(self.index as u64);
        w.u64(c.n as u64);
        for v in [&c.q.mean, &c.q.m2, &c.u.mean, &c.u.m2] {
            w.f64s(v);
        }
        w.u64s(c.n_stuck.iter().copied(), c.n_stuck.len());
        w.u64(c.snap_q.len() as u64);
        for s in 0..c.snap_q.len() {
            w.f64s(&c.snap_q[s]);
            w.f64s(&c.snap_u[s]);
            w.bools(&c.snap_stuck[s]);
        }
        let e = &c.events;
        w.u64s(e.sample.iter().map(|&x| x as u64), e.sample.len());
        w.bools(&e.entering);
        w.f64s(&e.time_s);
        w.f64s(&e.displacement_rad);
        w.f64s(&c.path_q);
        w.f64s(&c.path_u);
        let a = &c.axial;
        w.f64s(&a.rop_m_s);
        w.f64s(&a.mean_wob_n);
        w.u64s(a.contact_loss_count.iter().copied(), a.contact_loss_count.len());
        w.f64s(&a.off_bottom_fraction);
        debug_assert_eq!(w.pos, w.b.len());
        let sum = partial_checksum(&w.b[HEADER_BYTES..], &crate::NEVER).expect("never cancelled");
        w.b[24..32].copy_from_slice(&sum.to_le_bytes());
    }

    /// A portable byte string (little-endian) of the node, allocated fallibly
    /// ([`Error::OutOfMemory`] when the memory is not there).
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        let mut v = try_vec(self.encoded_len(), 0u8, "the bytes of a Monte Carlo partial result")?;
        self.write_into(&mut v);
        Ok(v)
    }

    /// Reads [`Partial::to_bytes`]'s output; anything else (another format, a
    /// wrong checksum, truncated or inconsistent data) is an error.
    pub fn from_bytes(b: &[u8]) -> Result<Partial> {
        Self::read(b, "partial", &crate::NEVER)
    }

    /// [`Partial::from_bytes`], with errors naming `field`; stops on `cancel`.
    fn read(b: &[u8], field: &str, cancel: &AtomicBool) -> Result<Partial> {
        let head = read_head(b, field)?;
        verify_checksum(b, field, cancel)?;
        let bad = |why: &str| not_partial(field, why);
        let mut r = Reader { b, pos: HEADER_BYTES + FIXED_BYTES, failed: false, bad_bool: false };
        let trunc = || bad("truncated");
        let (qm, q2, um, u2) = (r.f64s()?, r.f64s()?, r.f64s()?, r.f64s()?);
        let n_stuck = r.u64s()?;
        let ns = r.u64().ok_or_else(trunc)?;
        // each snapshot takes at least 24 bytes
        if ns > (b.len() / 24) as u64 {
            return Err(bad("corrupt snapshot count"));
        }
        let ns = ns as usize;
        let what = "a Monte Carlo partial result";
        let (mut snap_q, mut snap_u, mut snap_stuck) =
            (try_with_capacity(ns, what)?, try_with_capacity(ns, what)?, try_with_capacity(ns, what)?);
        for _ in 0..ns {
            snap_q.push(r.f64s()?);
            snap_u.push(r.f64s()?);
            snap_stuck.push(r.bools()?);
        }
        let sample64 = r.u64s()?;
        let mut sample = try_with_capacity(sample64.len(), what)?;
        for x in sample64 {
            sample.push(u32::try_from(x).map_err(|_| bad("an event's sample index is out of range"))?);
        }
        let entering = r.bools()?;
        let time_s = r.f64s()?;
        let displacement_rad = r.f64s()?;
        let path_q = r.f64s()?;
        let path_u = r.f64s()?;
        let axial = AxialStats {
            rop_m_s: r.f64s()?,
            mean_wob_n: r.f64s()?,
            contact_loss_count: r.u64s()?,
            off_bottom_fraction: r.f64s()?,
        };
        if r.failed {
            return Err(bad("truncated or corrupt lengths"));
        }
        if r.pos != b.len() {
            return Err(bad("trailing bytes"));
        }
        if r.bad_bool {
            return Err(bad("a flag byte is neither 0 nor 1"));
        }
        let nr = qm.len();
        if [q2.len(), um.len(), u2.len(), n_stuck.len()].iter().any(|&l| l != nr)
            || [entering.len(), time_s.len(), displacement_rad.len()].iter().any(|&l| l != sample.len())
            || snap_q.iter().zip(&snap_u).zip(&snap_stuck).any(|((q, u), s)| u.len() != q.len() || s.len() != q.len())
            || [axial.mean_wob_n.len(), axial.contact_loss_count.len(), axial.off_bottom_fraction.len()]
                .iter()
                .any(|&l| l != axial.rop_m_s.len())
        {
            return Err(bad("inconsistent lengths"));
        }
        if head.level > 63 || head.index > usize::MAX as u64 >> head.level || head.n > MAX_SAMPLES as u64 {
            return Err(bad("not a node of any run's tree"));
        }
        Ok(Partial {
            fingerprint: head.fingerprint,
            level: head.level as u32,
            index: head.index as usize,
            out: ChunkOut {
                n: head.n as usize,
                q: Moments { mean: qm, m2: q2 },
                u: Moments { mean: um, m2: u2 },
                n_stuck,
                snap_q,
                snap_u,
                snap_stuck,
                events: Events { sample, entering, time_s, displacement_rad },
                path_q,
                path_u,
                axial,
            },
        })
    }

    /// Check the node's contents against the run's plan (the layout of the
    /// tree is checked by [`check_layout`]): every length, finite values,
    /// non-negative sums of squared deviations, stuck counts within the
    /// samples, events of the node's own samples in order and in time.
    fn validate(&self, pl: &Plan, field: &str) -> Result<()> {
        let bad = |why: String| not_partial(field, why);
        let c = &self.out;
        let n = c.n;
        for (name, v) in [("q mean", &c.q.mean), ("q m2", &c.q.m2), ("u mean", &c.u.mean), ("u m2", &c.u.m2)] {
            if v.len() != pl.n_rec {
                return Err(bad(format!("{} {name} records where the run has {}", v.len(), pl.n_rec)));
            }
            if let Some(r) = v.iter().position(|x| !x.is_finite()) {
                return Err(bad(format!("its {name} at record {r} is {} (must be finite)", v[r])));
            }
        }
        for (name, v) in [("q m2", &c.q.m2), ("u m2", &c.u.m2)] {
            if let Some(r) = v.iter().position(|&x| x < 0.0) {
                return Err(bad(format!("its {name} at record {r} is {} (a sum of squares must be >= 0)", v[r])));
            }
        }
        if c.n_stuck.len() != pl.n_rec {
            return Err(bad(format!("{} stuck counts where the run has {} records", c.n_stuck.len(), pl.n_rec)));
        }
        if let Some(r) = c.n_stuck.iter().position(|&x| x > n as u64) {
            return Err(bad(format!("{} samples stuck at record {r} of {n}", c.n_stuck[r])));
        }
        let ns = pl.snap_steps.len();
        if c.snap_q.len() != ns {
            return Err(bad(format!("{} snapshots where the run has {ns}", c.snap_q.len())));
        }
        for s in 0..ns {
            if c.snap_q[s].len() != n {
                return Err(bad(format!("snapshot {s} holds {} samples, the node {n}", c.snap_q[s].len())));
            }
            if !c.snap_q[s].iter().chain(&c.snap_u[s]).all(|x| x.is_finite()) {
                return Err(bad(format!("snapshot {s} holds a non-finite value")));
            }
        }
        let np = pl.path_rec.map(|(a, b)| b - a).unwrap_or(0);
        if c.path_q.len() != n * np || c.path_u.len() != n * np {
            return Err(bad(format!("{} kept path values where the node has {n} x {np}", c.path_q.len())));
        }
        if !c.path_q.iter().chain(&c.path_u).all(|x| x.is_finite()) {
            return Err(bad("a kept path holds a non-finite value".into()));
        }
        let a = &c.axial;
        let na = if pl.axial { n } else { 0 };
        if a.len() != na {
            return Err(bad(format!("{} samples' axial statistics where the node has {na}", a.len())));
        }
        if !a.rop_m_s.iter().chain(&a.mean_wob_n).all(|x| x.is_finite())
            || !a.off_bottom_fraction.iter().all(|x| (0.0..=1.0).contains(x))
            || a.contact_loss_count.iter().any(|&x| x > pl.n_steps as u64 + 1)
        {
            return Err(bad("its axial statistics hold a non-finite ROP or WOB, a share outside [0, 1] or more contact losses than steps".into()));
        }
        let e = &c.events;
        let chunks = n.div_ceil(CHUNK);
        if e.len() > pl.events_per_chunk.saturating_mul(chunks) {
            return Err(bad(format!("{} events, more than a run keeps for {chunks} chunks", e.len())));
        }
        let s0 = (self.index << self.level) * CHUNK;
        let t_end = pl.n_steps as f64 * pl.dt;
        let mut last = (s0 as u32, 0.0f64);
        for j in 0..e.len() {
            let (s, t) = (e.sample[j], e.time_s[j]);
            if (s as usize) < s0 || s as usize >= s0 + n {
                return Err(bad(format!("event {j} names sample {s}, outside the node's samples {s0}..{}", s0 + n)));
            }
            if !((0.0..=t_end).contains(&t) && e.displacement_rad[j].is_finite()) {
                return Err(bad(format!("event {j} has time {t} s or a non-finite displacement")));
            }
            if (s, t) < last {
                return Err(bad(format!("event {j} is out of order (events go by sample, then time)")));
            }
            last = (s, t);
        }
        Ok(())
    }
}

struct Writer<'a> {
    b: &'a mut [u8],
    pos: usize,
}
impl Writer<'_> {
    fn put(&mut self, x: &[u8]) {
        self.b[self.pos..self.pos + x.len()].copy_from_slice(x);
        self.pos += x.len();
    }
    fn u64(&mut self, x: u64) {
        self.put(&x.to_le_bytes());
    }
    fn u64s(&mut self, v: impl Iterator<Item = u64>, len: usize) {
        self.u64(len as u64);
        for x in v {
            self.u64(x);
        }
    }
    fn f64s(&mut self, v: &[f64]) {
        self.u64s(v.iter().map(|x| x.to_bits()), v.len());
    }
    fn bools(&mut self, v: &[bool]) {
        self.u64(v.len() as u64);
        for (d, &x) in self.b[self.pos..self.pos + v.len()].iter_mut().zip(v) {
            *d = x as u8;
        }
        self.pos += v.len();
    }
}

/// Reads a payload; a short or inconsistent one sets `failed` (and yields
/// empty arrays), a flag byte other than 0 or 1 sets `bad_bool`.
struct Reader<'a> {
    b: &'a [u8],
    pos: usize,
    failed: bool,
    bad_bool: bool,
}
impl Reader<'_> {
    fn take(&mut self, n: usize) -> Option<&[u8]> {
        let end = self.pos.checked_add(n)?;
        let s = self.b.get(self.pos..end)?;
        self.pos = end;
        Some(s)
    }
    fn u64(&mut self) -> Option<u64> {
        Some(u64::from_le_bytes(self.take(8)?.try_into().ok()?))
    }
    /// The next length prefix, if the bytes it announces (`size` each) are there.
    fn len(&mut self, size: usize) -> Option<usize> {
        if self.failed {
            return None;
        }
        let n = self.u64().and_then(|n| usize::try_from(n).ok());
        let ok = n.and_then(|n| n.checked_mul(size)).is_some_and(|bytes| bytes <= self.b.len() - self.pos);
        if !ok {
            self.failed = true;
            return None;
        }
        n
    }
    /// `n` words read with `f`, allocated fallibly.
    fn words<T>(&mut self, f: impl Fn(u64) -> T) -> Result<Vec<T>> {
        let Some(n) = self.len(8) else { return Ok(vec![]) };
        let mut v = try_with_capacity(n, "a Monte Carlo partial result")?;
        let (words, _) = self.take(8 * n).expect("length checked").as_chunks::<8>();
        v.extend(words.iter().map(|w| f(u64::from_le_bytes(*w))));
        Ok(v)
    }
    fn u64s(&mut self) -> Result<Vec<u64>> {
        self.words(|x| x)
    }
    fn f64s(&mut self) -> Result<Vec<f64>> {
        self.words(f64::from_bits)
    }
    fn bools(&mut self) -> Result<Vec<bool>> {
        let Some(n) = self.len(1) else { return Ok(vec![]) };
        let mut v = try_with_capacity(n, "a Monte Carlo partial result")?;
        let (b, start) = (self.b, self.pos);
        let bytes = &b[start..start + n];
        self.pos += n;
        self.bad_bool |= bytes.iter().any(|&x| x > 1);
        v.extend(bytes.iter().map(|&x| x != 0));
        Ok(v)
    }
}

/// Turn the root node into the result.
fn finish(root: ChunkOut, pl: &Plan, o: &McOptions) -> Result<McResult> {
    let (n, n_snap) = (pl.n, pl.snap_steps.len());
    let what = "the snapshots";
    let mut res = McResult {
        n_samples: n,
        snapshot_displacement_rad: try_with_capacity(n_snap * n, what)?,
        snapshot_relative_velocity_rad_s: try_with_capacity(n_snap * n, what)?,
        snapshot_stuck: try_with_capacity(n_snap * n, what)?,
        ..Default::default()
    };
    for s in 0..n_snap {
        res.snapshot_displacement_rad.extend_from_slice(&root.snap_q[s]);
        res.snapshot_relative_velocity_rad_s.extend_from_slice(&root.snap_u[s]);
        res.snapshot_stuck.extend_from_slice(&root.snap_stuck[s]);
    }
    let nf = n as f64;
    let sd = |m2: &f64| {
        if n > 1 {
            (m2.max(0.0) / (nf - 1.0)).sqrt()
        } else {
            0.0
        }
    };
    res.t_s = (0..pl.n_rec).map(|r| (r * pl.k) as f64 * pl.dt).collect();
    res.std_displacement_rad = root.q.m2.iter().map(sd).collect();
    res.std_relative_velocity_rad_s = root.u.m2.iter().map(sd).collect();
    res.mean_displacement_rad = root.q.mean;
    res.mean_relative_velocity_rad_s = root.u.mean;
    res.stuck_fraction = root.n_stuck.iter().map(|&c| c as f64 / nf).collect();
    res.snapshot_t_s = pl.snap_steps.iter().map(|&s| s as f64 * pl.dt).collect();
    if let Some((ra, rb)) = pl.path_rec {
        res.path_t_s = (ra..rb).map(|r| (r * pl.k) as f64 * pl.dt).collect();
    }
    res.events = root.events;
    res.path_displacement_rad = root.path_q;
    res.path_relative_velocity_rad_s = root.path_u;
    res.axial = root.axial;
    if let Some(g) = &o.pdf_grid {
        let (pdf_slip, pdf_stick) = densities(&res, g)?;
        res.pdf_slip = pdf_slip;
        res.pdf_stick = pdf_stick;
    }
    Ok(res)
}

/// What steps a run's samples: the paper law's lane kernel, or with `bit_model = rgd` the
/// coupled drag bit, one sample at a time ([`crate::rgd_mc`]). Both fill the same nodes.
#[allow(clippy::large_enum_variant)] // one per run
enum Sampler {
    Paper(Integrator),
    Rgd(crate::rgd_mc::RgdSampler),
}

impl Sampler {
    /// Validates `p` for its bit model.
    fn new(p: &Params) -> Result<Self> {
        Ok(match p.bit_model {
            BitModel::Rgd => Sampler::Rgd(crate::rgd_mc::RgdSampler::new(p)?),
            _ => Sampler::Paper(Integrator::new(p)?),
        })
    }
    fn dt(&self) -> f64 {
        match self {
            Sampler::Paper(it) => it.dt,
            Sampler::Rgd(r) => r.dt(),
        }
    }
    /// Chunk `c` of the run.
    fn leaf(
        &self,
        simd: Simd,
        o: &McOptions,
        pl: &Plan,
        c: usize,
        progress: &AtomicUsize,
        cancel: &AtomicBool,
    ) -> Result<ChunkOut> {
        match self {
            Sampler::Paper(it) => leaf(simd, it, o, pl, c, progress, cancel),
            Sampler::Rgd(r) => r.run_chunk(simd, o, pl, c, progress, cancel),
        }
    }
}

impl ChunkOut {
    /// An empty node for `m` samples (filled by [`ChunkOut::record`] and [`ChunkOut::snapshot`]).
    pub(crate) fn try_new(pl: &Plan, m: usize) -> Result<Self> {
        let np = pl.path_rec.map(|(a, b)| b - a).unwrap_or(0);
        let ns = pl.snap_steps.len();
        let what = "the Monte Carlo statistics";
        Ok(ChunkOut {
            n: m,
            q: Moments::new(pl.n_rec)?,
            u: Moments::new(pl.n_rec)?,
            n_stuck: try_vec(pl.n_rec, 0, what)?,
            snap_q: (0..ns).map(|_| try_with_capacity(m, what)).collect::<Result<_>>()?,
            snap_u: (0..ns).map(|_| try_with_capacity(m, what)).collect::<Result<_>>()?,
            snap_stuck: (0..ns).map(|_| try_with_capacity(m, what)).collect::<Result<_>>()?,
            events: Events::default(),
            path_q: try_vec(m * np, 0.0, "the kept paths")?,
            path_u: try_vec(m * np, 0.0, "the kept paths")?,
            axial: AxialStats::try_with_capacity(if pl.axial { m } else { 0 })?,
        })
    }
    /// The node's `j`-th sample (0-based; for every record, samples in order) at record `r`.
    #[inline(always)]
    pub(crate) fn record(&mut self, pl: &Plan, r: usize, j: usize, q: f64, u: f64, stuck: bool) {
        let count = (j + 1) as f64;
        self.q.push(r, q, count);
        self.u.push(r, u, count);
        self.n_stuck[r] += stuck as u64;
        if let Some((ra, rb)) = pl.path_rec {
            if r >= ra && r < rb {
                let idx = j * (rb - ra) + (r - ra);
                self.path_q[idx] = q;
                self.path_u[idx] = u;
            }
        }
    }
    /// The next sample's state at snapshot `s` (samples in order).
    pub(crate) fn snapshot(&mut self, s: usize, q: f64, u: f64, stuck: bool) {
        self.snap_q[s].push(q);
        self.snap_u[s].push(u);
        self.snap_stuck[s].push(stuck);
    }
    pub(crate) fn events_mut(&mut self) -> &mut Events {
        &mut self.events
    }
    /// The next sample's axial figures (samples in order): its ROP (m/s), mean WOB (N), contact
    /// losses and share of steps off bottom.
    pub(crate) fn axial(&mut self, rop_m_s: f64, mean_wob_n: f64, losses: u64, off_bottom: f64) {
        let a = &mut self.axial;
        a.rop_m_s.push(rop_m_s);
        a.mean_wob_n.push(mean_wob_n);
        a.contact_loss_count.push(losses);
        a.off_bottom_fraction.push(off_bottom);
    }
}

/// Run the Monte Carlo. `progress` counts finished samples; setting `cancel`
/// stops the run with [`Error::Cancelled`].
pub fn monte_carlo(p: &Params, o: &McOptions, progress: &AtomicUsize, cancel: &AtomicBool) -> Result<McResult> {
    let it = Sampler::new(p)?;
    let pl = Plan::new(p, o, it.dt())?;
    let simd = crate::kernel::simd()?;
    let leaf = |c: usize| it.leaf(simd, o, &pl, c, progress, cancel);
    let root = reduce(height(pl.n_chunks), 0, &leaf, pl.n_chunks)?;
    finish(root, &pl, o)
}

/// Chunk `c` on the SIMD path `simd`, in blocks of [`lanes`] samples.
fn leaf(
    simd: Simd,
    it: &Integrator,
    o: &McOptions,
    pl: &Plan,
    c: usize,
    progress: &AtomicUsize,
    cancel: &AtomicBool,
) -> Result<ChunkOut> {
    match lanes(simd) {
        8 => simd.run(
            #[inline(always)]
            || run_chunk::<8>(simd, it, o, pl, c, progress, cancel),
        ),
        _ => simd.run(
            #[inline(always)]
            || run_chunk::<16>(simd, it, o, pl, c, progress, cancel),
        ),
    }
}

/// The number of chunks (of [`CHUNK`] samples) a run of `o.n_samples` has.
pub fn n_chunks(o: &McOptions) -> usize {
    o.n_samples.div_ceil(CHUNK)
}

/// Run chunks `[first, end)` of the Monte Carlo `(p, o)` (a shard of it) and
/// return the nodes of the fixed tree that tile them; [`monte_carlo_merge`]
/// of the nodes of shards that together cover every chunk equals
/// [`monte_carlo`] bit for bit.
pub fn monte_carlo_chunks(
    p: &Params,
    o: &McOptions,
    (first, end): (usize, usize),
    progress: &AtomicUsize,
    cancel: &AtomicBool,
) -> Result<Vec<Partial>> {
    let it = Sampler::new(p)?;
    let pl = Plan::new(p, o, it.dt())?;
    if first >= end || end > pl.n_chunks {
        return Err(Error::invalid(
            "chunks",
            end as f64,
            format!(
                "must be a range [first, end) with first < end <= {} (the run's chunks of {CHUNK} samples)",
                pl.n_chunks
            ),
        ));
    }
    let simd = crate::kernel::simd()?;
    let leaf = |c: usize| it.leaf(simd, o, &pl, c, progress, cancel);
    let fp = fingerprint(p, o);
    tiling(first, end, pl.n_chunks)
        .into_iter()
        .map(|(level, index)| {
            Ok(Partial { fingerprint: fp, level, index, out: reduce(level, index, &leaf, pl.n_chunks)? })
        })
        .collect()
}

/// Combine the nodes of a run split into shards (in any order, from any
/// machines) into the run's result, in the fixed tree's order. The nodes must
/// come from the same `(p, o)` and tile every chunk exactly once; each is
/// checked against the run's plan first (see [`monte_carlo_merge_bytes`]).
pub fn monte_carlo_merge(p: &Params, o: &McOptions, parts: Vec<Partial>) -> Result<McResult> {
    let pl = Plan::new(p, o, Sampler::new(p)?.dt())?;
    let ids: Vec<NodeId> = parts.iter().map(Partial::id).collect();
    check_layout(&pl, fingerprint(p, o), &ids, &crate::NEVER).map_err(|(e, _)| e)?;
    for (i, part) in parts.iter().enumerate() {
        part.validate(&pl, &format!("parts[{i}]"))?;
    }
    merge_checked(&pl, o, parts, &crate::NEVER)
}

/// [`monte_carlo_merge`] straight from the nodes' bytes, borrowed. Everything
/// that can be checked without copying is checked first, on the headers
/// alone: the number of nodes, the format, the fingerprint, each node's place
/// in the tree and its sample count, repeats, overlaps and gaps. Then each
/// node's checksum is verified, it is decoded (allocated fallibly) and
/// checked against the run's plan ([`Partial`]'s lengths, finite moments,
/// non-negative sums of squares, events of its own samples), and only then
/// are the nodes combined. An error names the part (`parts[i]`). Looks at
/// `cancel` between nodes and every 8 MB of checksum.
pub fn monte_carlo_merge_bytes(p: &Params, o: &McOptions, parts: &[&[u8]], cancel: &AtomicBool) -> Result<McResult> {
    let pl = Plan::new(p, o, Sampler::new(p)?.dt())?;
    check_count(&pl, parts.len())?;
    let mut ids = try_with_capacity(parts.len(), "the Monte Carlo merge")?;
    for (i, b) in parts.iter().enumerate() {
        ids.push(read_head(b, &format!("parts[{i}]"))?);
    }
    if let Err((e, suspects)) = check_layout(&pl, fingerprint(p, o), &ids, cancel) {
        // a corrupted header (its node, samples or fingerprint) is named as such, not as its twin's
        // fault: the parts the error involves are checked (all of them if it cannot tell)
        if e != Error::Cancelled {
            let all: Vec<usize> = if suspects.is_empty() { (0..parts.len()).collect() } else { suspects };
            for i in all {
                verify_checksum(parts[i], &format!("parts[{i}]"), cancel)?;
            }
        }
        return Err(e);
    }
    let mut nodes = try_with_capacity(parts.len(), "the Monte Carlo merge")?;
    for (i, b) in parts.iter().enumerate() {
        cancelled(cancel)?;
        let field = format!("parts[{i}]");
        let part = Partial::read(b, &field, cancel)?;
        part.validate(&pl, &field)?;
        nodes.push(part);
    }
    merge_checked(&pl, o, nodes, cancel)
}

/// A run of `n_chunks` chunks is tiled by at most `n_chunks` nodes.
fn check_count(pl: &Plan, count: usize) -> Result<()> {
    if count == 0 || count > pl.n_chunks {
        return Err(Error::invalid(
            "parts",
            count as f64,
            format!(
                "must hold between 1 and {} nodes: the run has {} chunks, each covered by exactly one node",
                pl.n_chunks, pl.n_chunks
            ),
        ));
    }
    Ok(())
}

/// The nodes `ids` tile the run's chunks exactly once and each is a node of its
/// tree with the right number of samples (no data is looked at). An error comes
/// with the parts it involves (empty: it cannot tell), whose checksums are worth
/// a look before blaming the layout.
fn check_layout(
    pl: &Plan,
    fp: u64,
    ids: &[NodeId],
    cancel: &AtomicBool,
) -> std::result::Result<(), (Error, Vec<usize>)> {
    check_count(pl, ids.len()).map_err(|e| (e, vec![]))?;
    let n_chunks = pl.n_chunks;
    let h = height(n_chunks) as u64;
    let mut ranges = try_with_capacity(ids.len(), "the Monte Carlo merge").map_err(|e| (e, vec![]))?;
    for (i, id) in ids.iter().enumerate() {
        if i % 4096 == 0 {
            cancelled(cancel).map_err(|e| (e, vec![]))?;
        }
        let field = format!("parts[{i}]");
        if id.fingerprint != fp {
            return Err((
                Error::invalid(
                    &field,
                    f64::NAN,
                    "comes from a run with other parameters or options (its fingerprint differs)",
                ),
                vec![i],
            ));
        }
        let first = if id.level <= h { (id.index as u128) << id.level } else { u128::MAX };
        if first >= n_chunks as u128 {
            return Err((Error::invalid(&field, f64::NAN, "is not a node of this run's tree"), vec![i]));
        }
        let (a, b) = node_range(id.level as u32, id.index as usize, n_chunks);
        let expect = pl.n.min(b * CHUNK).saturating_sub(a * CHUNK);
        if id.n != expect as u64 {
            let why = format!("is not a node of this run's tree: it holds {} samples, its node {expect}", id.n);
            return Err((Error::invalid(&field, f64::NAN, why), vec![i]));
        }
        ranges.push((a, id.level, b, i));
    }
    // by first chunk, the largest node first: a repeat or an overlap sits next to its twin
    ranges.sort_unstable_by_key(|&(a, level, _, i)| (a, std::cmp::Reverse(level), i));
    let mut next = 0usize;
    for w in 0..ranges.len() {
        let (a, level, b, i) = ranges[w];
        if w > 0 && (ranges[w - 1].0, ranges[w - 1].1) == (a, level) {
            let e = Error::invalid(&format!("parts[{i}]"), f64::NAN, "repeats a node already given");
            return Err((e, vec![ranges[w - 1].3, i]));
        }
        if a > next {
            return Err((missing(next), vec![]));
        }
        if a < next {
            let e = Error::invalid(
                "parts",
                ids.len() as f64,
                format!("some nodes overlap others (a chunk is covered twice: parts[{i}] starts at chunk {a})"),
            );
            return Err((e, vec![ranges[w - 1].3, i]));
        }
        next = b;
    }
    if next < n_chunks {
        return Err((missing(next), vec![]));
    }
    Ok(())
}

fn missing(c: usize) -> Error {
    Error::invalid("parts", c as f64, format!("chunk {c} (samples {}..{}) is missing", c * CHUNK, (c + 1) * CHUNK))
}

/// Combine nodes whose layout and contents are checked, in the tree's order.
fn merge_checked(pl: &Plan, o: &McOptions, parts: Vec<Partial>, cancel: &AtomicBool) -> Result<McResult> {
    let mut nodes = std::collections::HashMap::new();
    for part in parts {
        nodes.insert((part.level, part.index), part.out);
    }
    let root = assemble(height(pl.n_chunks), 0, &mut nodes, pl.n_chunks, cancel)?;
    finish(root, pl, o)
}

fn assemble(
    level: u32,
    index: usize,
    nodes: &mut std::collections::HashMap<(u32, usize), ChunkOut>,
    n_chunks: usize,
    cancel: &AtomicBool,
) -> Result<ChunkOut> {
    if let Some(n) = nodes.remove(&(level, index)) {
        return Ok(n);
    }
    cancelled(cancel)?;
    if level == 0 {
        return Err(missing(index));
    }
    let left = assemble(level - 1, 2 * index, nodes, n_chunks, cancel)?;
    if (2 * index + 1) << (level - 1) >= n_chunks {
        return Ok(left);
    }
    let right = assemble(level - 1, 2 * index + 1, nodes, n_chunks, cancel)?;
    left.combine(right)
}

/// The densities of eqs. 14 (slip, per unit area of the (q, u) plane) and
/// 15 (stick, per unit length of q) at every snapshot: counts divided by the
/// number of samples and the cell size. Samples outside the grid are not counted.
fn densities(res: &McResult, g: &PdfGrid) -> Result<(Vec<f64>, Vec<f64>)> {
    let n = res.n_samples;
    let n_snap = res.snapshot_t_s.len();
    let dq = (g.q_max_rad - g.q_min_rad) / g.n_q as f64;
    let du = (g.u_max_rad_s - g.u_min_rad_s) / g.n_u as f64;
    let mut slip = try_vec(n_snap * g.n_q * g.n_u, 0.0, "the densities")?;
    let mut stick = try_vec(n_snap * g.n_q, 0.0, "the densities")?;
    let w1 = 1.0 / (n as f64 * dq * du);
    let w2 = 1.0 / (n as f64 * dq);
    for s in 0..n_snap {
        for i in 0..n {
            let q = res.snapshot_displacement_rad[s * n + i];
            let u = res.snapshot_relative_velocity_rad_s[s * n + i];
            let iq = ((q - g.q_min_rad) / dq).floor();
            if !(iq >= 0.0 && iq < g.n_q as f64) {
                continue;
            }
            let iq = iq as usize;
            if res.snapshot_stuck[s * n + i] {
                stick[s * g.n_q + iq] += w2;
            } else {
                let iu = ((u - g.u_min_rad_s) / du).floor();
                if iu >= 0.0 && iu < g.n_u as f64 {
                    slip[(s * g.n_q + iq) * g.n_u + iu as usize] += w1;
                }
            }
        }
    }
    Ok((slip, stick))
}
