//! Portable math: `exp(-x)`, `sin`, `ln` and `sgn` built from correctly rounded
//! IEEE operations only (never the platform's libm), so that they vectorise and
//! give the same bits on every CPU and SIMD path.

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

/// The Taylor coefficients 1/k! (k = 0..13) of [`exp_neg`].
const EXP_C: [f64; 14] = [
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
    let mut p = EXP_C[13];
    for c in EXP_C[..13].iter().rev() {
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

/// [`exp_neg`] on 4 lanes in an AVX2 register: the same operations in the same order
/// (the two selects are blends), so the same bits per lane.
///
/// # Safety
/// The CPU must have AVX2 and FMA (a safe `#[target_feature]` function: callers without
/// those features call it in `unsafe`).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
#[allow(clippy::excessive_precision)]
pub fn exp_neg_avx2(x: std::arch::x86_64::__m256d) -> std::arch::x86_64::__m256d {
    use std::arch::x86_64::*;
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    const LN2_HI: f64 = 6.931_471_803_691_238_164_90e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_700_02e-10;
    let big = _mm256_cmp_pd::<_CMP_GE_OQ>(x, _mm256_set1_pd(700.0));
    let xc = _mm256_blendv_pd(_mm256_xor_pd(x, _mm256_set1_pd(-0.0)), _mm256_set1_pd(-700.0), big);
    let kf =
        _mm256_round_pd::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(_mm256_mul_pd(xc, _mm256_set1_pd(LOG2E)));
    let r = _mm256_fmadd_pd(kf, _mm256_set1_pd(-LN2_LO), _mm256_fmadd_pd(kf, _mm256_set1_pd(-LN2_HI), xc));
    let mut p = _mm256_set1_pd(EXP_C[13]);
    for c in EXP_C[..13].iter().rev() {
        p = _mm256_fmadd_pd(p, r, _mm256_set1_pd(*c));
    }
    let bits = _mm256_castpd_si256(_mm256_add_pd(kf, _mm256_set1_pd(1023.0 + 4_503_599_627_370_496.0)));
    let scale = _mm256_castsi256_pd(_mm256_slli_epi64::<52>(bits));
    _mm256_blendv_pd(_mm256_mul_pd(p, scale), _mm256_setzero_pd(), big)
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
pub(super) fn sin_kernel(r: f64, z: f64) -> f64 {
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
pub(super) fn cos_kernel(z: f64) -> f64 {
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

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn exp_neg_avx2_has_the_scalar_bits() {
        use std::arch::x86_64::*;
        if !(is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")) {
            return;
        }
        let mut xs: Vec<f64> = (0..400_000).map(|i| i as f64 * 2.0e-3).collect();
        xs.extend([699.999_999, 700.0, 700.5, 1e300, f64::INFINITY, f64::NAN, -0.0, 1e-310, f64::MIN_POSITIVE]);
        while !xs.len().is_multiple_of(4) {
            xs.push(0.25);
        }
        for x in xs.chunks_exact(4) {
            let mut y = [0.0; 4];
            // SAFETY: the CPU has AVX2 and FMA (checked above)
            unsafe { _mm256_storeu_pd(y.as_mut_ptr(), exp_neg_avx2(_mm256_loadu_pd(x.as_ptr()))) };
            for k in 0..4 {
                assert_eq!(y[k].to_bits(), exp_neg(x[k]).to_bits(), "exp_neg_avx2({}) against exp_neg", x[k]);
            }
        }
    }
}
