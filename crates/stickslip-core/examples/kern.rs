use stickslip_core::*;
use std::time::Instant;
fn run<const L: usize>(p: &Params, steps: usize) -> f64 {
    let it = Integrator::new(p).unwrap();
    let mut b = Block::<L>::from_rest(&it, 0, 0);
    let t = Instant::now();
    let mut acc = 0.0;
    for _ in 0..steps { let o = b.advance(&it); acc += o.u[0]; }
    let el = t.elapsed().as_secs_f64();
    std::hint::black_box(acc);
    (steps * L) as f64 / el / 1e6
}
fn main() {
    for s in [0.0, 15.0] { for law in [StickLaw::Paper, StickLaw::Karnopp] {
        let mut p = Params::paper(); p.bit.noise_intensity = s; p.bit.stick_law = law;
        println!("S={s} {:?}: L1 {:.1} L4 {:.1} L8 {:.1} L16 {:.1} L32 {:.1} M/s", law, run::<1>(&p, 200000), run::<4>(&p, 100000), run::<8>(&p, 100000), run::<16>(&p, 50000), run::<32>(&p, 30000));
    }}
}
