//! The pieces every time loop shares: the fused central-difference sweep over a
//! tridiagonal string, the portable exponential, sine and logarithm, the
//! per-sample random streams with their normal sampler, and the choice of SIMD
//! path. (The bit-rock law is [`crate::bitrock`].)
//!
//! Arrays of `[f64; L]` hold `L` independent samples (lanes) side by side, so
//! every loop over lanes is a SIMD loop; each lane does exactly the floating
//! point operations a one-lane call would do, so a sample's path never depends
//! on how many lanes it was stepped with.
//!
//! # The same bits on every CPU
//! The kernels use only IEEE-754 operations that are correctly rounded (`+ − × ÷`,
//! `sqrt`, `mul_add`, comparisons and selects) and their own `exp`, `sin`, `cos`
//! and `ln` built from them; nothing calls the platform's libm. Rust never fuses
//! or reorders floating-point operations, so the code compiled for AVX-512, for
//! AVX2+FMA or for the x86-64 baseline (where `mul_add` is the C library's
//! correctly rounded `fma`) computes the same bits; so does aarch64. The path is
//! chosen once per process ([`simd`]): the fastest the CPU has, or the one named
//! by the environment variable `STICKSLIP_SIMD` (`scalar`, `avx2`, `avx512`).

use std::cell::Cell;
use std::sync::OnceLock;

use rand::rngs::Xoshiro256PlusPlus;
use rand::{Rng, SeedableRng};

use crate::model::{Tridiag, TridiagFactor};
use crate::{Error, Result};

/// The seed of sample `sample`'s stream: independent of every other sample's
/// and of the order in which samples run.
pub fn stream_seed(seed: u64, sample: u64) -> u64 {
    splitmix(splitmix(seed) ^ sample.wrapping_mul(0xD1B5_4A32_D192_ED03))
}

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A per-sample random stream (xoshiro256++), for draws outside the lane kernels.
pub fn sample_rng(seed: u64, sample: u64) -> Xoshiro256PlusPlus {
    Xoshiro256PlusPlus::seed_from_u64(stream_seed(seed, sample))
}

/// `L` xoshiro256++ streams side by side (struct of arrays, so a draw of every
/// lane is a few SIMD integer operations). Lane `k` seeded with `s` gives the
/// same numbers as `Xoshiro256PlusPlus::seed_from_u64(s)`.
#[derive(Clone, Debug)]
pub struct LaneRng<const L: usize> {
    s: [[u64; L]; 4],
}

impl<const L: usize> LaneRng<L> {
    /// Lane `k` draws from stream `(seed, first_sample + k)`.
    pub fn new(seed: u64, first_sample: u64) -> Self {
        let mut r = LaneRng { s: [[0; L]; 4] };
        for k in 0..L {
            r.seed_lane(k, stream_seed(seed, first_sample + k as u64));
        }
        r
    }

    /// Re-seed lane `k` as `seed_from_u64(seed)` (SplitMix64 filling the state).
    pub fn seed_lane(&mut self, k: usize, mut seed: u64) {
        for w in 0..4 {
            seed = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = seed;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            self.s[w][k] = z ^ (z >> 31);
        }
    }

    /// Lane `k` takes lane `sk` of `src`'s state.
    pub fn copy_lane<const M: usize>(&mut self, k: usize, src: &LaneRng<M>, sk: usize) {
        for w in 0..4 {
            self.s[w][k] = src.s[w][sk];
        }
    }

    /// The next 64 random bits of every lane.
    #[inline(always)]
    pub fn next_u64(&mut self) -> [u64; L] {
        let mut out = [0u64; L];
        for k in 0..L {
            let (s0, s1, s2, s3) = (self.s[0][k], self.s[1][k], self.s[2][k], self.s[3][k]);
            out[k] = s0.wrapping_add(s3).rotate_left(23).wrapping_add(s0);
            let t = s1 << 17;
            let s2 = s2 ^ s0;
            let s3 = s3 ^ s1;
            self.s[1][k] = s1 ^ s2;
            self.s[0][k] = s0 ^ s3;
            self.s[2][k] = s2 ^ t;
            self.s[3][k] = s3.rotate_left(45);
        }
        out
    }

    /// Two independent standard normal draws per lane ([`normal_pair`]).
    #[inline(always)]
    pub fn normal_pair(&mut self) -> ([f64; L], [f64; L]) {
        let a = self.next_u64();
        let b = self.next_u64();
        let mut z0 = [0.0; L];
        let mut z1 = [0.0; L];
        for k in 0..L {
            (z0[k], z1[k]) = normal_pair(a[k], b[k]);
        }
        (z0, z1)
    }
}

/// One standard normal draw from a scalar stream (the first of [`normal_pair`]).
#[inline]
pub fn standard_normal(r: &mut Xoshiro256PlusPlus) -> f64 {
    let a = r.next_u64();
    let b = r.next_u64();
    normal_pair(a, b).0
}

/// Two independent N(0, 1) draws from 128 random bits, by the Box–Muller
/// transform in plain IEEE arithmetic (vectorisable, the same bits everywhere):
/// `u1 ∈ (0, 1]` and `u2 ∈ [0, 1)` from the top 52 bits of `a` and `b`,
/// `ρ = sqrt(−2 ln u1)`, `(ρ cos 2πu2, ρ sin 2πu2)`. The angle is reduced
/// exactly (quarter turns of `4u2`), so only the kernel polynomials round.
/// The largest draw is `sqrt(2·52 ln 2) = 8.49`.
#[inline(always)]
pub fn normal_pair(a: u64, b: u64) -> (f64, f64) {
    const ONE: u64 = 0x3FF0_0000_0000_0000;
    let u1 = 2.0 - f64::from_bits(ONE | (a >> 12)); // (0, 1]
    let u2 = f64::from_bits(ONE | (b >> 12)) - 1.0; // [0, 1)
    let rho = (-2.0 * ln_portable(u1)).sqrt();
    let t = 4.0 * u2;
    let q = round_small(t); // 0..=4 quarter turns
    let r = (t - q) * std::f64::consts::FRAC_PI_2; // |r| ≤ π/4
    let z = r * r;
    let (s, c) = (sin_kernel(r, z), cos_kernel(z));
    let odd = q == 1.0 || q == 3.0;
    let (x, y) = if odd { (s, c) } else { (c, s) };
    let cos = if q == 1.0 || q == 2.0 { -x } else { x };
    let sin = if q == 2.0 || q == 3.0 { -y } else { y };
    (rho * cos, rho * sin)
}

/// `x` rounded to the nearest integer (ties to even) for `0 ≤ x < 2^51`, by
/// the `2^52` trick: two IEEE additions, vectorisable on every x86-64.
#[inline(always)]
fn round_small(x: f64) -> f64 {
    const BIG: f64 = 4_503_599_627_370_496.0; // 2^52
    (x + BIG) - BIG
}

/// Natural logarithm of a positive normal `x` in plain IEEE arithmetic
/// (fdlibm's `__ieee754_log` without its branches: about 1 ulp). For the
/// normal sampler, where `x ∈ [2^-52, 1]`; no special cases (0, inf, NaN,
/// subnormals) are handled.
#[inline(always)]
#[allow(clippy::excessive_precision)]
pub fn ln_portable(x: f64) -> f64 {
    const LN2_HI: f64 = 6.931_471_803_691_238_164_90e-01;
    const LN2_LO: f64 = 1.908_214_929_270_587_700_02e-10;
    const LG1: f64 = 6.666_666_666_666_735_130e-01;
    const LG2: f64 = 3.999_999_999_940_941_908e-01;
    const LG3: f64 = 2.857_142_874_366_239_149e-01;
    const LG4: f64 = 2.222_219_843_214_978_396e-01;
    const LG5: f64 = 1.818_357_216_161_805_012e-01;
    const LG6: f64 = 1.531_383_769_920_937_332e-01;
    const LG7: f64 = 1.479_819_860_511_658_591e-01;
    const SQRT2: f64 = std::f64::consts::SQRT_2;
    let bits = x.to_bits();
    // the biased exponent as a float, exactly (2^52 + e − 2^52)
    let e = f64::from_bits(0x4330_0000_0000_0000 | (bits >> 52)) - 4_503_599_627_370_496.0 - 1023.0;
    let m = f64::from_bits((bits & 0x000F_FFFF_FFFF_FFFF) | 0x3FF0_0000_0000_0000); // [1, 2)
    let big = m > SQRT2;
    let m = if big { m * 0.5 } else { m }; // [√2/2, √2]
    let k = if big { e + 1.0 } else { e };
    let f = m - 1.0;
    let s = f / (2.0 + f);
    let z = s * s;
    let w = z * z;
    let t1 = w * (LG2 + w * (LG4 + w * LG6));
    let t2 = z * (LG1 + w * (LG3 + w * (LG5 + w * LG7)));
    let r = t2 + t1;
    let hfsq = 0.5 * f * f;
    k * LN2_HI - ((hfsq - (s * (hfsq + r) + k * LN2_LO)) - f)
}

/// The SIMD path the kernels are compiled for. Every path computes the same bits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Simd {
    /// The x86-64 baseline (SSE2), or the target's own baseline elsewhere.
    Scalar,
    /// AVX2 with FMA (x86-64-v3).
    Avx2,
    /// AVX-512 F/DQ/VL with FMA.
    Avx512,
}

/// The environment variable that forces a SIMD path.
pub const SIMD_ENV: &str = "STICKSLIP_SIMD";

impl Simd {
    pub const NAMES: [&'static str; 3] = ["scalar", "avx2", "avx512"];

    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }

    /// Whether this CPU can run the path.
    pub fn supported(self) -> bool {
        match self {
            Simd::Scalar => true,
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma"),
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => {
                Simd::Avx2.supported()
                    && is_x86_feature_detected!("avx512f")
                    && is_x86_feature_detected!("avx512dq")
                    && is_x86_feature_detected!("avx512vl")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The fastest path this CPU supports.
    pub fn best() -> Simd {
        [Simd::Avx512, Simd::Avx2].into_iter().find(|s| s.supported()).unwrap_or(Simd::Scalar)
    }

    /// The path named `name` (`auto` = [`Simd::best`]), if this CPU supports it.
    pub fn from_name(name: &str) -> Result<Simd> {
        let s = match name.trim().to_ascii_lowercase().as_str() {
            "" | "auto" => return Ok(Simd::best()),
            "scalar" => Simd::Scalar,
            "avx2" => Simd::Avx2,
            "avx512" => Simd::Avx512,
            other => {
                return Err(Error::invalid(
                    SIMD_ENV,
                    f64::NAN,
                    format!("{other:?} is not a SIMD path: use one of auto, scalar, avx2, avx512"),
                ))
            }
        };
        if s.supported() {
            Ok(s)
        } else {
            Err(Error::invalid(
                SIMD_ENV,
                f64::NAN,
                format!("this CPU cannot run the {} path (it supports: {})", s.name(), Simd::available().join(", ")),
            ))
        }
    }

    /// The names of the paths this CPU supports.
    pub fn available() -> Vec<&'static str> {
        [Simd::Scalar, Simd::Avx2, Simd::Avx512].into_iter().filter(|s| s.supported()).map(Simd::name).collect()
    }

    /// The path a block of `lanes` lanes runs on: on AVX-512 CPUs a block of 8
    /// lanes runs the AVX2 code, twice as fast there (measured on batches of 8–32
    /// envs); every path computes the same bits.
    pub fn for_lanes(self, lanes: usize) -> Simd {
        if self == Simd::Avx512 && lanes == 8 {
            Simd::Avx2
        } else {
            self
        }
    }

    /// Run `f` compiled for this path: `f`'s body (and whatever it inlines) is
    /// code-generated with the path's instruction set.
    #[inline(always)]
    pub fn run<R>(self, f: impl FnOnce() -> R) -> R {
        match self {
            // SAFETY: a `Simd` other than `Scalar` is only made by `from_name`/`best`,
            // which check that the CPU has the path's features.
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => unsafe { with_avx512(f) },
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => unsafe { with_avx2(f) },
            _ => f(),
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn with_avx2<R>(f: impl FnOnce() -> R) -> R {
    f()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
unsafe fn with_avx512<R>(f: impl FnOnce() -> R) -> R {
    f()
}

thread_local! {
    static FORCED: Cell<Option<Simd>> = const { Cell::new(None) };
}

/// For tests: make [`simd`] return `path` on the calling thread (`None`: the
/// process's path again). Entry points read the path once on the calling thread
/// and hand it to their workers.
#[doc(hidden)]
pub fn force_simd_on_this_thread(path: Option<Simd>) {
    FORCED.with(|f| f.set(path))
}

/// The path of this process: `STICKSLIP_SIMD` if set (an error if this CPU
/// cannot run it), else the fastest the CPU supports. Read once.
pub fn simd() -> Result<Simd> {
    if let Some(s) = FORCED.with(|f| f.get()) {
        return Ok(s);
    }
    static PATH: OnceLock<Result<Simd>> = OnceLock::new();
    PATH.get_or_init(|| Simd::from_name(&std::env::var(SIMD_ENV).unwrap_or_default())).clone()
}

/// One cache line of doubles.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(64))]
struct Line([f64; 8]);

/// `(q, v, y)` of a [`LaneState`], mutable.
pub type Parts<'a, const L: usize> = (&'a mut [[f64; L]], &'a mut [[f64; L]], &'a mut [[f64; L]]);

/// The string state of a block of `L` lanes: the twist `q`, the velocity `v`
/// and the sweep's scratch `y` of every DOF, `[f64; L]` per DOF, in one
/// 64-byte-aligned buffer. Aligned rows never split a cache line, and the three
/// arrays start 21 and 42 lines apart modulo 4 KiB, so that a store to one
/// never aliases a load from another in the store buffer (separately allocated
/// arrays of about 4 KiB each, as before, do).
#[derive(Clone, Debug)]
pub struct LaneState<const L: usize> {
    buf: Vec<Line>,
    n: usize,
    stride: usize,
}

impl<const L: usize> LaneState<L> {
    /// `n` DOFs at zero, allocated fallibly.
    pub fn try_new(n: usize, what: &str) -> Result<Self> {
        // each array padded so that the three start 21 and 42 lines (1344 and 2688 bytes)
        // apart modulo 4 KiB (64 lines): no pair ever shares its low 12 address bits
        let data = (n * L).div_ceil(8);
        let lines = data + (21 + 64 - data % 64) % 64;
        Ok(LaneState { buf: crate::try_vec(3 * lines, Line::default(), what)?, n, stride: 8 * lines })
    }

    /// The number of DOFs.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether the string has no DOF (never, for a validated string).
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    #[inline(always)]
    fn flat(&self) -> &[f64] {
        // SAFETY: `Line` is `repr(C)` around `[f64; 8]` (size 64, no padding)
        unsafe { std::slice::from_raw_parts(self.buf.as_ptr() as *const f64, self.buf.len() * 8) }
    }

    #[inline(always)]
    fn flat_mut(&mut self) -> &mut [f64] {
        // SAFETY: as in `flat`
        unsafe { std::slice::from_raw_parts_mut(self.buf.as_mut_ptr() as *mut f64, self.buf.len() * 8) }
    }

    #[inline(always)]
    fn part(&self, i: usize) -> &[[f64; L]] {
        let a = i * self.stride;
        self.flat()[a..a + self.n * L].as_chunks::<L>().0
    }

    /// q of every DOF (top to bit), rad.
    #[inline(always)]
    pub fn q(&self) -> &[[f64; L]] {
        self.part(0)
    }

    /// v of every DOF, rad/s.
    #[inline(always)]
    pub fn v(&self) -> &[[f64; L]] {
        self.part(1)
    }

    /// `(q, v, y)`, mutable.
    #[inline(always)]
    pub fn parts_mut(&mut self) -> Parts<'_, L> {
        let (n, stride) = (self.n, self.stride);
        let flat = self.flat_mut();
        let (q, rest) = flat.split_at_mut(stride);
        let (v, y) = rest.split_at_mut(stride);
        (q[..n * L].as_chunks_mut::<L>().0, v[..n * L].as_chunks_mut::<L>().0, y[..n * L].as_chunks_mut::<L>().0)
    }
}

/// One row of the fused step: the coefficients of row `j` of (M − Δt/2 C) and
/// (−Δt K) (previous, diagonal, next), the Thomas multiplier and the factor of
/// A = M + Δt/2 C (off-diagonal to the next row times the inverse pivot, inverse pivot).
#[derive(Clone, Copy, Debug, Default)]
struct Row {
    bm_p: f64,
    bk_p: f64,
    bm_d: f64,
    bk_d: f64,
    bm_n: f64,
    bk_n: f64,
    l: f64,
    off_dinv: f64,
    dinv: f64,
}

/// The central difference scheme of `M q̈ + C q̇ + K q = f` in velocity form,
/// `(M + Δt/2 C) v_{i+½} = (M − Δt/2 C) v_{i−½} − Δt K q_i + Δt f_i`,
/// `q_{i+1} = q_i + Δt v_{i+½}`, for a tridiagonal chain of DOFs whose last is the bit.
#[derive(Clone, Debug)]
pub struct Sweep {
    pub n: usize,
    pub dt: f64,
    rows: Vec<Row>,
    /// bit velocity change per unit bit force over one step, `Δt/d_bit`
    pub g: f64,
}

impl Sweep {
    pub fn new(mass: &Tridiag, stiff: &Tridiag, damp: &Tridiag, dt: f64) -> Self {
        let n = mass.len();
        let a = mass.combine(1.0, damp, 0.5 * dt);
        let bm = mass.combine(1.0, damp, -0.5 * dt);
        let bk = stiff.combine(-dt, stiff, 0.0);
        let fa = TridiagFactor::new(&a);
        let rows = (0..n)
            .map(|j| Row {
                bm_p: if j > 0 { bm.off[j - 1] } else { 0.0 },
                bk_p: if j > 0 { bk.off[j - 1] } else { 0.0 },
                bm_d: bm.diag[j],
                bk_d: bk.diag[j],
                bm_n: if j + 1 < n { bm.off[j] } else { 0.0 },
                bk_n: if j + 1 < n { bk.off[j] } else { 0.0 },
                l: fa.l[j],
                off_dinv: if j + 1 < n { fa.off[j] * fa.dinv[j] } else { 0.0 },
                dinv: fa.dinv[j],
            })
            .collect();
        Sweep { n, dt, rows, g: dt * fa.dinv[n - 1] }
    }

    /// Fused right-hand side and forward elimination, top to bit, into `y`:
    /// `y_j = (Bm v)_j + (Bk q)_j − l_j y_{j−1}`, with `top_force` (already
    /// times nothing: a force, N·m) added to the first row's right-hand side.
    /// Returns the bit velocity under zero bit force, `v_free = y_bit · dinv_bit`.
    #[inline(always)]
    pub fn forward<const L: usize>(
        &self,
        q: &[[f64; L]],
        v: &[[f64; L]],
        y: &mut [[f64; L]],
        top_force: Option<&[f64; L]>,
    ) -> [f64; L] {
        let n = self.n;
        // slices of the known length n: the loops below carry no bounds checks
        let (rows, q, v, y) = (&self.rows[..n], &q[..n], &v[..n], &mut y[..n]);
        let zero = [0.0; L];
        let mut ym = zero;
        let (mut qm, mut vm) = (zero, zero);
        let (mut q0, mut v0) = (q[0], v[0]);
        let mut top = top_force;
        for j in 0..n {
            let c = &rows[j];
            let (qp, vp) = if j + 1 < n { (q[j + 1], v[j + 1]) } else { (zero, zero) };
            let mut r = [0.0; L];
            for k in 0..L {
                let mut s = c.bm_d * v0[k];
                s = c.bk_d.mul_add(q0[k], s);
                s = c.bm_p.mul_add(vm[k], s);
                s = c.bk_p.mul_add(qm[k], s);
                s = c.bm_n.mul_add(vp[k], s);
                s = c.bk_n.mul_add(qp[k], s);
                r[k] = (-c.l).mul_add(ym[k], s);
            }
            if let Some(f) = top.take() {
                for k in 0..L {
                    r[k] = self.dt.mul_add(f[k], r[k]);
                }
            }
            y[j] = r;
            ym = r;
            (qm, vm, q0, v0) = (q0, v0, qp, vp);
        }
        let d = rows[n - 1].dinv;
        let mut v_free = [0.0; L];
        for k in 0..L {
            v_free[k] = y[n - 1][k] * d;
        }
        v_free
    }

    /// Back substitution, bit to top, given the bit's new velocity; updates q and v.
    #[inline(always)]
    pub fn back<const L: usize>(&self, q: &mut [[f64; L]], v: &mut [[f64; L]], y: &[[f64; L]], vbit: [f64; L]) {
        let n = self.n;
        let nb = n - 1;
        let dt = self.dt;
        let (rows, q, v, y) = (&self.rows[..n], &mut q[..n], &mut v[..n], &y[..n]);
        v[nb] = vbit;
        for k in 0..L {
            q[nb][k] = dt.mul_add(vbit[k], q[nb][k]);
        }
        let mut xp = vbit;
        for j in (0..nb).rev() {
            let c = &rows[j];
            let yj = &y[j];
            let mut x = [0.0; L];
            for k in 0..L {
                // (y_j − off_j x_{j+1})·dinv_j, the product by dinv off the serial chain
                x[k] = (-c.off_dinv).mul_add(xp[k], yj[k] * c.dinv);
            }
            let qj = &mut q[j];
            for k in 0..L {
                qj[k] = dt.mul_add(x[k], qj[k]);
            }
            v[j] = x;
            xp = x;
        }
    }
}

#[inline(always)]
pub fn sgn(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// `exp(-x)` for `x >= 0`, in plain IEEE arithmetic so that it vectorises and
/// gives the same bits on every machine (unlike the platform's libm).
/// Range reduction `exp(-x) = 2^k e^r`, `|r| ≤ ln2/2`, and a degree-13 Taylor
/// polynomial: relative error below 1e-15. Returns 0 beyond x = 700, NaN for NaN.
#[inline(always)]
pub fn exp_neg(x: f64) -> f64 {
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    // the exact bit patterns of Cody–Waite's split of ln 2 (more digits than f64 shows on purpose)
    #[allow(clippy::excessive_precision)]
    const LN2_HI: f64 = 6.931_471_803_691_238_164_90e-1;
    #[allow(clippy::excessive_precision)]
    const LN2_LO: f64 = 1.908_214_929_270_587_700_02e-10;
    // NaN passes through (both selects keep it), so a non-finite state is never hidden
    let xc = if x >= 700.0 { -700.0 } else { -x };
    let kf = (xc * LOG2E).round_ties_even();
    let r = kf.mul_add(-LN2_LO, kf.mul_add(-LN2_HI, xc));
    const C: [f64; 14] = [
        1.0,
        1.0,
        1.0 / 2.0,
        1.0 / 6.0,
        1.0 / 24.0,
        1.0 / 120.0,
        1.0 / 720.0,
        1.0 / 5040.0,
        1.0 / 40320.0,
        1.0 / 362880.0,
        1.0 / 3628800.0,
        1.0 / 39916800.0,
        1.0 / 479001600.0,
        1.0 / 6227020800.0,
    ];
    let mut p = C[13];
    for c in C[..13].iter().rev() {
        p = p.mul_add(r, *c);
    }
    // 2^kf from the bits of 2^52 + 1023 + kf (kf ∈ [−1010, 0]): no float-to-integer conversion
    let scale = f64::from_bits(((kf + (1023.0 + 4_503_599_627_370_496.0)).to_bits()) << 52);
    let y = p * scale;
    if x >= 700.0 {
        0.0
    } else {
        y
    }
}

/// `sin(x)` in plain IEEE arithmetic (vectorisable, the same bits on every
/// machine): Cody–Waite reduction by π/2 with fused multiply-adds and fdlibm's
/// kernel polynomials; about 1 ulp for |x| up to 1e6.
#[inline(always)]
#[allow(clippy::approx_constant, clippy::excessive_precision)]
pub fn sin_portable(x: f64) -> f64 {
    const TWO_OVER_PI: f64 = std::f64::consts::FRAC_2_PI;
    const P1: f64 = 1.570_796_326_794_896_6;
    const P2: f64 = 6.123_233_995_736_766e-17;
    const P3: f64 = -1.497_384_904_859_169_8e-33;
    let kf = (x * TWO_OVER_PI).round_ties_even();
    let r = (-kf).mul_add(P3, (-kf).mul_add(P2, (-kf).mul_add(P1, x)));
    let z = r * r;
    let s = sin_kernel(r, z);
    let c = cos_kernel(z);
    // the quadrant kf mod 4 as a float (no float-to-integer conversion: vectorisable on AVX2)
    let q = kf - 4.0 * (kf * 0.25).floor();
    let v = if q == 1.0 || q == 3.0 { c } else { s };
    if q >= 2.0 {
        -v
    } else {
        v
    }
}

/// fdlibm's `__kernel_sin` on `|r| ≤ π/4` (`z = r²`), with fused multiply-adds.
#[inline(always)]
#[allow(clippy::excessive_precision)]
fn sin_kernel(r: f64, z: f64) -> f64 {
    let sp = z.mul_add(
        z.mul_add(
            z.mul_add(
                z.mul_add(
                    z.mul_add(1.589_690_995_211_550_1e-10, -2.505_076_025_340_686_3e-8),
                    2.755_731_370_707_006_8e-6,
                ),
                -1.984_126_982_985_795e-4,
            ),
            8.333_333_333_322_49e-3,
        ),
        -1.666_666_666_666_663_2e-1,
    );
    (r * z).mul_add(sp, r)
}

/// fdlibm's `__kernel_cos` on `|r| ≤ π/4` (`z = r²`), with fused multiply-adds.
#[inline(always)]
#[allow(clippy::excessive_precision)]
fn cos_kernel(z: f64) -> f64 {
    let cp = z.mul_add(
        z.mul_add(
            z.mul_add(
                z.mul_add(
                    z.mul_add(-1.135_964_755_778_819_5e-11, 2.087_572_321_298_175e-9),
                    -2.755_731_435_139_066_3e-7,
                ),
                2.480_158_728_947_673e-5,
            ),
            -1.388_888_888_887_411e-3,
        ),
        4.166_666_666_666_660_2e-2,
    );
    (z * z).mul_add(cp, (-0.5f64).mul_add(z, 1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sin_portable_matches_libm() {
        let mut worst = 0.0f64;
        for i in 0..400_000 {
            let x = (i as f64 - 200_000.0) * 0.0173;
            worst = worst.max((sin_portable(x) - x.sin()).abs());
        }
        assert!(worst < 4e-16, "worst absolute error {worst}");
        assert_eq!(sin_portable(0.0), 0.0);
        assert!(sin_portable(f64::NAN).is_nan());
    }

    #[test]
    fn ln_portable_matches_libm() {
        let mut worst = 0.0f64;
        let mut x = 2.0f64.powi(-52);
        while x <= 1.0 {
            for j in 0..64 {
                let y = x * (1.0 + j as f64 / 64.0);
                if y <= 1.0 {
                    let e = y.ln();
                    if e != 0.0 {
                        worst = worst.max(((ln_portable(y) - e) / e).abs());
                    }
                }
            }
            x *= 1.0137;
        }
        assert!(worst < 3e-16, "worst relative error {worst}");
        assert_eq!(ln_portable(1.0), 0.0);
        assert_eq!(ln_portable(0.5), -std::f64::consts::LN_2);
    }

    #[test]
    fn lane_rng_is_xoshiro256plusplus() {
        // lane k of a block equals rand's reference generator seeded the same way
        let mut lanes = LaneRng::<5>::new(2016, 40);
        let mut refs: Vec<_> = (0..5).map(|k| sample_rng(2016, 40 + k)).collect();
        for _ in 0..1000 {
            let x = lanes.next_u64();
            for k in 0..5 {
                assert_eq!(x[k], refs[k].next_u64());
            }
        }
    }

    #[test]
    fn normal_pair_is_standard_normal() {
        // moments and the CDF at a few points against N(0, 1), from 4 M draws
        let mut r = LaneRng::<8>::new(7, 0);
        let (mut n, mut s1, mut s2, mut s3, mut s4) = (0.0f64, 0.0, 0.0, 0.0, 0.0);
        let cuts = [-3.0, -2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 2.0, 3.0];
        let phi = [
            0.001349898,
            0.022750132,
            0.158655254,
            0.308537539,
            0.5,
            0.691462461,
            0.841344746,
            0.977249868,
            0.998650102,
        ];
        let mut below = [0.0f64; 9];
        let (mut prod, mut zmax) = (0.0, 0.0f64);
        for _ in 0..250_000 {
            let (a, b) = r.normal_pair();
            for k in 0..8 {
                prod += a[k] * b[k];
                for z in [a[k], b[k]] {
                    n += 1.0;
                    s1 += z;
                    s2 += z * z;
                    s3 += z * z * z;
                    s4 += z * z * z * z;
                    zmax = zmax.max(z.abs());
                    for (c, bl) in cuts.iter().zip(below.iter_mut()) {
                        *bl += (z <= *c) as u8 as f64;
                    }
                }
            }
        }
        let sd = (1.0 / n).sqrt(); // standard error of the mean
        assert!((s1 / n).abs() < 5.0 * sd, "mean {}", s1 / n);
        assert!((s2 / n - 1.0).abs() < 5.0 * 2f64.sqrt() * sd, "variance {}", s2 / n);
        assert!((s3 / n).abs() < 5.0 * 15f64.sqrt() * sd, "third moment {}", s3 / n);
        assert!((s4 / n - 3.0).abs() < 5.0 * 96f64.sqrt() * sd, "fourth moment {}", s4 / n);
        assert!((prod / (n / 2.0)).abs() < 5.0 * (2.0 / n).sqrt(), "the pair is correlated");
        for (i, c) in cuts.iter().enumerate() {
            let p = phi[i];
            let se = (p * (1.0 - p) / n).sqrt();
            assert!((below[i] / n - p).abs() < 5.0 * se, "P(z <= {c}) = {} against {p}", below[i] / n);
        }
        assert!(zmax < 8.5 && zmax > 4.5, "largest draw {zmax}");
    }

    #[test]
    fn simd_names() {
        assert_eq!(Simd::from_name("scalar"), Ok(Simd::Scalar));
        assert_eq!(Simd::from_name("auto"), Ok(Simd::best()));
        assert!(Simd::from_name("sse9").is_err());
        assert!(Simd::best().supported());
        assert_eq!(Simd::Scalar.run(|| 1 + 1), 2);
    }

    #[test]
    fn exp_neg_matches_libm() {
        let mut worst = 0.0f64;
        for i in 0..200_000 {
            let x = i as f64 * 3.5e-3;
            let e = (-x).exp();
            if e > 0.0 {
                worst = worst.max(((exp_neg(x) - e) / e).abs());
            }
        }
        assert!(worst < 4e-16, "worst relative error {worst}");
        assert_eq!(exp_neg(0.0), 1.0);
        assert_eq!(exp_neg(800.0), 0.0);
        assert!(exp_neg(f64::NAN).is_nan());
    }
}
