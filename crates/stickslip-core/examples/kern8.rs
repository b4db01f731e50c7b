use stickslip_core::*;
fn main() {
    let mut p = Params::paper(); p.bit.noise_intensity = 15.0; p.bit.stick_law = StickLaw::Karnopp;
    let it = Integrator::new(&p).unwrap();
    let mut b = Block::<16>::from_rest(&it, 0, 0);
    let mut acc = 0.0;
    for _ in 0..2_000_000 { let o = b.advance(&it); acc += o.u[0]; }
    println!("{acc}");
}
