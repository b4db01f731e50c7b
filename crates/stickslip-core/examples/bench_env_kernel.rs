//! Raw stepping speed of the environment kernel (one thread, fixed action) on
//! this process's SIMD path (`STICKSLIP_SIMD` forces one):
//! `cargo run --release --example bench_env_kernel`. Prints figures; asserts nothing.
use std::time::Instant;
use stickslip_core::env::*;

#[inline(always)]
fn run<const L: usize>(m: &EnvModel, intervals: usize) -> f64 {
    let mut b = EnvBlock::<L>::new(m);
    let a = [[0.2, 0.3]; L];
    b.interval(m, &a);
    let t = Instant::now();
    let mut acc = 0.0;
    for _ in 0..intervals {
        acc += b.interval(m, &a)[0].reward;
    }
    std::hint::black_box(acc);
    (intervals * L) as f64 / t.elapsed().as_secs_f64()
}

fn main() {
    for mode in DriveMode::NAMES {
        let mut cfg = EnvConfig::default();
        cfg.drive.mode = DriveMode::from_name(mode).unwrap();
        let m = EnvModel::new(&cfg).unwrap();
        let r = m.simd.run(
            #[inline(always)]
            || [run::<1>(&m, 4000), run::<4>(&m, 2000), run::<8>(&m, 1000), run::<16>(&m, 500)],
        );
        println!(
            "{mode:16} ({}): env steps/s (x{} FE steps)  L=1 {:8.0}  L=4 {:8.0}  L=8 {:8.0}  L=16 {:8.0}",
            m.simd.name(),
            m.steps_per_interval,
            r[0],
            r[1],
            r[2],
            r[3]
        );
    }
}
