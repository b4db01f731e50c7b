use stickslip_core::*;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let t0: f64 = a[1].parse().unwrap(); let t1: f64 = a[2].parse().unwrap(); let every: usize = a[3].parse().unwrap();
    let mut p = Params::paper(); p.bit.noise_intensity = 0.0;
    if a.len() > 4 { p.bit.stick_law = StickLaw::from_name(&a[4]).unwrap(); }
    let tr = simulate(&p, 0, &SimOptions::default()).unwrap();
    for i in (0..tr.t_s.len()).step_by(every) { let t = tr.t_s[i]; if t>=t0 && t<=t1 { println!("{:.3} q={:.4} u={:.4} st={} T={:.0}", t, tr.bit_displacement_rad[i], tr.bit_relative_velocity_rad_s[i], tr.stuck[i] as u8, tr.bit_torque_nm[i]); } }
}
