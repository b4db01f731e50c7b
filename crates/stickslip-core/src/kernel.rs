//! The pieces every time loop shares: the fused central-difference sweep over a
//! tridiagonal string, the portable exponential and sine, and the per-sample
//! random streams. (The bit-rock law is [`crate::bitrock`].)
//!
//! Arrays of `[f64; L]` hold `L` independent samples (lanes) side by side, so
//! every loop over lanes is a SIMD loop; each lane does exactly the floating
//! point operations a one-lane call would do, so a sample's path never depends
//! on how many lanes it was stepped with.

use rand::rngs::Xoshiro256PlusPlus;
use rand::SeedableRng;

use crate::model::{Tridiag, TridiagFactor};

/// A per-sample random stream: independent of every other sample's and of the
/// order in which samples run.
pub fn sample_rng(seed: u64, sample: u64) -> Xoshiro256PlusPlus {
    fn splitmix(mut z: u64) -> u64 {
        z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    Xoshiro256PlusPlus::seed_from_u64(splitmix(splitmix(seed) ^ sample.wrapping_mul(0xD1B5_4A32_D192_ED03)))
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
        let zero = [0.0; L];
        let mut ym = zero;
        let (mut qm, mut vm) = (zero, zero);
        let (mut q0, mut v0) = (q[0], v[0]);
        for j in 0..n {
            let c = &self.rows[j];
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
            if j == 0 {
                if let Some(f) = top_force {
                    for k in 0..L {
                        r[k] = self.dt.mul_add(f[k], r[k]);
                    }
                }
            }
            y[j] = r;
            ym = r;
            (qm, vm, q0, v0) = (q0, v0, qp, vp);
        }
        let d = self.rows[n - 1].dinv;
        let mut v_free = [0.0; L];
        for k in 0..L {
            v_free[k] = y[n - 1][k] * d;
        }
        v_free
    }

    /// Back substitution, bit to top, given the bit's new velocity; updates q and v.
    #[inline(always)]
    pub fn back<const L: usize>(&self, q: &mut [[f64; L]], v: &mut [[f64; L]], y: &[[f64; L]], vbit: [f64; L]) {
        let nb = self.n - 1;
        let dt = self.dt;
        v[nb] = vbit;
        for k in 0..L {
            q[nb][k] = dt.mul_add(vbit[k], q[nb][k]);
        }
        let mut xp = vbit;
        for j in (0..nb).rev() {
            let c = &self.rows[j];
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
    let scale = f64::from_bits(((kf as i64 + 1023) as u64) << 52);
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
    let s = (r * z).mul_add(sp, r);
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
    let c = (z * z).mul_add(cp, (-0.5f64).mul_add(z, 1.0));
    let q = (kf as i64) & 3;
    let v = if q & 1 == 0 { s } else { c };
    if q & 2 == 0 {
        v
    } else {
        -v
    }
}

#[cfg(test)]
mod tests {
    use super::{exp_neg, sin_portable};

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
