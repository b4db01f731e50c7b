//! The Monte Carlo's bits are saved: a digest of every statistic and event of a small paper
//! Monte Carlo (both stick laws), on every SIMD path this CPU has, equals the value computed at
//! 8842ade (before issue 16's Monte Carlo work). A speed change to the kernel (`kernel/`,
//! `sim.rs`'s step, `montecarlo.rs`) must keep it; a change on purpose updates the constants and
//! says so. `cargo run --release --example mc_cost -- 100 2 1 [paper|karnopp]` prints the same digest.

use std::sync::atomic::{AtomicBool, AtomicUsize};

mod common;
use common::mc_digest;
use stickslip_core::kernel::{force_simd_on_this_thread, Simd};
use stickslip_core::*;

#[test]
fn the_monte_carlo_keeps_its_saved_bits_on_every_simd_path() {
    let paths: Vec<Simd> = [Simd::Scalar, Simd::Avx2, Simd::Avx512].into_iter().filter(|s| s.supported()).collect();
    for (law, saved) in [(StickLaw::Paper, 0x27e4_358f_3e9f_58ce_u64), (StickLaw::Karnopp, 0x6152_2b91_ce9d_9750)] {
        let mut p = Params { duration_s: 2.0, ..Params::paper() };
        p.bit.stick_law = law;
        let o = McOptions { n_samples: 100, seed: 2016, ..McOptions::default() };
        for &path in &paths {
            force_simd_on_this_thread(Some(path));
            let r = monte_carlo(&p, &o, &AtomicUsize::new(0), &AtomicBool::new(false)).unwrap();
            force_simd_on_this_thread(None);
            assert!(!r.events.is_empty(), "the run has stick-slip events to hash");
            assert_eq!(mc_digest(&r), saved, "{law:?} law on the {} path: the Monte Carlo's bits changed", path.name());
        }
    }
}
