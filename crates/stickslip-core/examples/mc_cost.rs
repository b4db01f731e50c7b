//! The paper Monte Carlo's cost per sample-step, for callgrind and for timing:
//! `cargo run --release --example mc_cost -- [samples] [duration_s] [threads] [paper|karnopp|rgd] [noise] [record_every]`
//! (defaults 64, 2 s, 1 thread, the paper's stick law, the paper's noise intensity, records every 5 steps;
//! `rgd`: the same `Params` with `bit_model = rgd`, the coupled string with the drag bit, `docs/rgd.md`).
//! `STICKSLIP_SIMD` picks the path. Prints the wall and CPU time per sample-step and a
//! digest of the result (every statistic's bits), so two builds can be compared bit for bit;
//! under `valgrind --tool=callgrind` divide the instruction count by the printed sample-steps.
//! `mc_cost peak`: this core's FMA rate on the path (GFLOP/s of CPU time), the roofline's peak.
use std::sync::atomic::{AtomicBool, AtomicUsize};
use std::time::Instant;
use stickslip_core::kernel::Simd;
use stickslip_core::{monte_carlo, Block, Integrator, McOptions, Params};

// the tests' helpers: the digest `tests/mc_digest.rs` keeps
#[path = "../tests/common/mod.rs"]
mod common;

/// CPU time of every thread of the process, s (Linux: `/proc/self/task/*/schedstat`, ns; NaN elsewhere).
fn cpu_seconds() -> f64 {
    let Ok(dir) = std::fs::read_dir("/proc/self/task") else { return f64::NAN };
    let mut ns = 0.0;
    for t in dir.flatten() {
        let s = std::fs::read_to_string(t.path().join("schedstat")).unwrap_or_default();
        ns += s.split_whitespace().next().and_then(|x| x.parse::<f64>().ok()).unwrap_or(f64::NAN);
    }
    ns * 1e-9
}

/// This core's fused multiply-add rate on the path, GFLOP/s of CPU time (2 flops per FMA): `W`-wide
/// lanes in `C` independent chains (enough to cover the FMA latency).
#[inline(always)]
fn peak_gflops<const W: usize, const C: usize>(iters: usize) -> f64 {
    let mut acc = [[0.0f64; W]; C];
    let (a, b) = (std::hint::black_box(0.999_999_9), std::hint::black_box(1e-9));
    let c0 = cpu_seconds();
    for _ in 0..iters {
        for c in acc.iter_mut() {
            for x in c.iter_mut() {
                *x = x.mul_add(a, b);
            }
        }
    }
    let el = cpu_seconds() - c0;
    std::hint::black_box(acc);
    (iters * C * W * 2) as f64 / el / 1e9
}

/// CPU ns per sample-step of `Block::advance_on` alone on the path (the Monte Carlo's step without its
/// tracker and records).
#[inline(always)]
fn advance_only<const L: usize>(simd: Simd, it: &Integrator, samples: usize, steps: usize) -> f64 {
    let c0 = cpu_seconds();
    let mut acc = 0.0;
    for b in 0..samples.div_ceil(L) {
        let mut blk = Block::<L>::from_rest(it, 2016, (b * L) as u64);
        for _ in 0..steps {
            acc += blk.advance_on(it, simd).u[0];
        }
    }
    std::hint::black_box(acc);
    (cpu_seconds() - c0) / (samples.div_ceil(L) * L * steps) as f64 * 1e9
}

fn main() {
    if std::env::args().nth(1).as_deref() == Some("advance") {
        let it = Integrator::new(&Params::paper()).expect("the integrator");
        let simd = stickslip_core::kernel::simd().expect("the SIMD path");
        let lanes = stickslip_core::montecarlo::lanes(simd);
        let ns = simd.run(
            #[inline(always)]
            || {
                if lanes == 8 {
                    advance_only::<8>(simd, &it, 128, 10_001)
                } else {
                    advance_only::<16>(simd, &it, 128, 10_001)
                }
            },
        );
        println!("path {} lanes {lanes}: Block::advance alone {ns:.2} ns of CPU per sample-step", simd.name());
        return;
    }
    if std::env::args().nth(1).as_deref() == Some("peak") {
        // the path's FMA peak of one core, in CPU time, as the Monte Carlo below is timed
        let simd = stickslip_core::kernel::simd().expect("the SIMD path");
        let g = simd.run(
            #[inline(always)]
            || match simd {
                stickslip_core::kernel::Simd::Avx512 => peak_gflops::<8, 12>(40_000_000),
                stickslip_core::kernel::Simd::Avx2 => peak_gflops::<4, 12>(40_000_000),
                _ => peak_gflops::<1, 12>(10_000_000),
            },
        );
        println!("path {}: peak FMA rate {g:.1} GFLOP/s per core (CPU time)", simd.name());
        return;
    }
    let arg = |i: usize, d: f64| std::env::args().nth(i).map(|s| s.parse().expect("a number")).unwrap_or(d);
    let (samples, duration, threads) = (arg(1, 64.0) as usize, arg(2, 2.0), arg(3, 1.0) as usize);
    rayon::ThreadPoolBuilder::new().num_threads(threads).build_global().expect("the pool");
    let mut p = Params { duration_s: duration, ..Params::paper() };
    match std::env::args().nth(4).as_deref() {
        Some("karnopp") => p.bit.stick_law = stickslip_core::StickLaw::Karnopp,
        Some("rgd") => p.bit_model = stickslip_core::BitModel::Rgd,
        _ => {}
    }
    if let Some(s) = std::env::args().nth(5) {
        p.bit.noise_intensity = s.parse().expect("the noise intensity");
    }
    let record_every = arg(6, 5.0) as usize;
    let o = McOptions { n_samples: samples, seed: 2016, record_every, ..McOptions::default() };
    let (done, cancel) = (AtomicUsize::new(0), AtomicBool::new(false));
    let (t, c) = (Instant::now(), cpu_seconds());
    let r = monte_carlo(&p, &o, &done, &cancel).expect("the Monte Carlo");
    let (wall, cpu) = (t.elapsed().as_secs_f64(), cpu_seconds() - c);
    let sample_steps = samples as f64 * (p.n_steps() + 1) as f64;
    let h = common::mc_digest(&r);
    println!(
        "path {} model {:?} samples {samples} duration {duration} s threads {threads}: {sample_steps:.0} sample-steps, \
         wall {:.2} ns, cpu {:.2} ns per sample-step, digest {h:016x}",
        stickslip_core::kernel::simd().map(|s| s.name()).unwrap_or("?"),
        p.bit_model,
        wall / sample_steps * 1e9,
        cpu / sample_steps * 1e9,
    );
}
