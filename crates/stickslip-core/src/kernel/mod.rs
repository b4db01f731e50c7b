//! The pieces every time loop shares, one module each (all re-exported here):
//!
//! * `rng`: the per-sample random streams (the stream seeds, xoshiro256++ scalar
//!   and `L` lanes side by side);
//! * `normal`: the Box–Muller normal sampler;
//! * `pmath`: portable math, `exp(-x)`, `sin`, `ln` and `sgn`;
//! * `simd`: the choice of SIMD path ([`Simd`], `STICKSLIP_SIMD`);
//! * `sweep`: the fused central-difference sweep over a tridiagonal string
//!   ([`Sweep`]) and the state of a lane block ([`LaneState`]).
//!
//! (The bit-rock law is [`crate::bitrock`]; the tridiagonal algebra is [`crate::tridiag`].)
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
//! chosen once per process ([`simd()`]): the fastest the CPU has, or the one named
//! by the environment variable `STICKSLIP_SIMD` (`scalar`, `avx2`, `avx512`).

mod normal;
mod pmath;
mod rng;
mod simd;
mod sweep;

pub use normal::{normal_pair, standard_normal};
#[cfg(target_arch = "x86_64")]
pub use pmath::exp_neg_avx2;
pub use pmath::{exp_neg, ln_portable, sgn, sin_portable};
pub use rng::{sample_rng, stream_seed, LaneRng};
pub use simd::{force_simd_on_this_thread, simd, Simd, SIMD_ENV};
pub use sweep::{LaneState, Parts, Sweep};
