//! Raw stepping speed of the paper model's kernel, one thread, for every SIMD
//! path this CPU has and several block widths:
//! `cargo run --release --example bench_kernel [elements]`. Prints figures; asserts nothing.
//!
//! A DOF-step is one degree of freedom of one sample advanced one time step;
//! the paper's 30-element string has 31 DOFs.
use std::time::Instant;
use stickslip_core::kernel::Simd;
use stickslip_core::*;

#[inline(always)]
fn rate<const L: usize>(it: &Integrator, steps: usize) -> f64 {
    let mut b = Block::<L>::from_rest(it, 0, 0);
    let t = Instant::now();
    let mut acc = 0.0;
    for _ in 0..steps {
        acc += b.advance(it).u[0];
    }
    let el = t.elapsed().as_secs_f64();
    std::hint::black_box(acc);
    (steps * L * it.n) as f64 / el / 1e9
}

/// Peak fused multiply-add throughput of one core: `W`-wide lanes in `C`
/// independent chains (enough to cover the FMA latency), GFLOP/s (2 flops per FMA).
#[inline(always)]
fn peak_gflops<const W: usize, const C: usize>(iters: usize) -> f64 {
    let mut acc = [[0.0f64; W]; C];
    let (a, b) = (std::hint::black_box(0.999_999_9), std::hint::black_box(1e-9));
    let t = Instant::now();
    for _ in 0..iters {
        for c in acc.iter_mut() {
            for x in c.iter_mut() {
                *x = x.mul_add(a, b);
            }
        }
    }
    let el = t.elapsed().as_secs_f64();
    std::hint::black_box(acc);
    let sum: f64 = acc.iter().flatten().sum();
    std::hint::black_box(sum);
    (iters * C * W * 2) as f64 / el / 1e9
}

fn main() {
    // the machine's floating-point limit (AVX-512: 2 FMA units × 8 lanes on this kind of core;
    // the AVX2 limit is half of it by construction)
    if Simd::Avx512.supported() {
        let g = Simd::Avx512.run(
            #[inline(always)]
            || peak_gflops::<8, 8>(20_000_000).max(peak_gflops::<8, 12>(20_000_000)),
        );
        println!("peak FMA throughput, one core, avx512: {g:6.1} GFLOP/s");
    }
    let elements: usize = std::env::args().nth(1).map(|s| s.parse().expect("elements")).unwrap_or(30);
    println!("G DOF-steps per second, one thread, paper model ({elements} elements)");
    for s in [0.0, 15.0] {
        let mut p = Params::paper();
        p.bit.noise_intensity = s;
        let ratio = elements as f64 / 30.0;
        for sec in p.string.sections.iter_mut() {
            sec.n_elements = ((sec.n_elements as f64) * ratio).round().max(1.0) as usize;
        }
        p.dt_s = 0.002 / ratio.max(1.0);
        let it = Integrator::new(&p).unwrap();
        let steps = (40_000_000 / it.n).max(1000);
        for simd in [Simd::Scalar, Simd::Avx2, Simd::Avx512].into_iter().filter(|s| s.supported()) {
            let n = if simd == Simd::Scalar { steps / 10 } else { steps };
            let r = simd.run(
                #[inline(always)]
                || [rate::<4>(&it, n * 4), rate::<8>(&it, n * 2), rate::<16>(&it, n), rate::<32>(&it, n / 2)],
            );
            println!(
                "S={s:>4} {:7}: L=4 {:5.2}  L=8 {:5.2}  L=16 {:5.2}  L=32 {:5.2}",
                simd.name(),
                r[0],
                r[1],
                r[2],
                r[3]
            );
        }
    }
}
