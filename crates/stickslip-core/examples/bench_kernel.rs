//! Raw stepping speed of the integrator kernel for several SIMD block widths,
//! one thread: `cargo run --release --example bench_kernel`. Prints figures; asserts nothing.
use std::time::Instant;
use stickslip_core::*;

fn rate<const L: usize>(p: &Params, steps: usize) -> f64 {
    let it = Integrator::new(p).unwrap();
    let mut b = Block::<L>::from_rest(&it, 0, 0);
    let t = Instant::now();
    let mut acc = 0.0;
    for _ in 0..steps {
        acc += b.advance(&it).u[0];
    }
    let el = t.elapsed().as_secs_f64();
    std::hint::black_box(acc);
    (steps * L) as f64 / el / 1e6
}

fn main() {
    println!("million sample-steps per second, one thread, paper model (30 elements)");
    for s in [0.0, 15.0] {
        for law in [StickLaw::Paper, StickLaw::Karnopp] {
            let mut p = Params::paper();
            p.bit.noise_intensity = s;
            p.bit.stick_law = law;
            println!(
                "S={s:>4} {:8}: L=1 {:5.1}  L=4 {:5.1}  L=8 {:5.1}  L=16 {:5.1}  L=32 {:5.1}",
                law.name(),
                rate::<1>(&p, 300_000),
                rate::<4>(&p, 150_000),
                rate::<8>(&p, 100_000),
                rate::<16>(&p, 60_000),
                rate::<32>(&p, 30_000)
            );
        }
    }
}
