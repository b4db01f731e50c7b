//! The per-sample random streams: the seed of each sample's stream and
//! xoshiro256++ generators, one scalar or `L` lanes side by side.

use rand::rngs::Xoshiro256PlusPlus;
use rand::SeedableRng;

use super::normal::normal_pair;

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
#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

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
}
