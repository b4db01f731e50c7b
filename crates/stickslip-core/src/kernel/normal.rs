//! The normal sampler: Box–Muller in plain IEEE arithmetic, so that every
//! lane and every SIMD path draws the same bits.

use rand::rngs::Xoshiro256PlusPlus;
use rand::Rng;

use super::pmath::{cos_kernel, ln_portable, sin_kernel};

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

#[cfg(test)]
mod tests {
    use crate::kernel::LaneRng;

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
}
