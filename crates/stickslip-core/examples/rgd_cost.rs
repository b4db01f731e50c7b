//! Wall time of one sample path: the paper model (`simulate`) against the coupled RGD model
//! (`simulate_rgd`), same string, same steps. `cargo run --release --example rgd_cost`
use std::time::Instant;
use stickslip_core::rgd::simulate_rgd;
use stickslip_core::{simulate, Params, SimOptions};
fn main() {
    let mut p = Params::paper();
    p.duration_s = 400.0;
    let r = Params { bit_model: stickslip_core::BitModel::Rgd, ..p.clone() };
    let steps = p.n_steps() as f64;
    for _ in 0..2 {
        let t = Instant::now();
        simulate(&p, 1, &SimOptions { record_every: 100, ..SimOptions::default() }).unwrap();
        let a = t.elapsed().as_secs_f64();
        let t = Instant::now();
        simulate_rgd(&r, 1, 100).unwrap();
        let b = t.elapsed().as_secs_f64();
        println!(
            "{steps} steps: paper {:.1} ns/step, rgd {:.1} ns/step ({:.2}x)",
            a / steps * 1e9,
            b / steps * 1e9,
            b / a
        );
    }
}
