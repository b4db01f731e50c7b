use stickslip_core::*;
use std::time::Instant;
fn main() {
    for law in [StickLaw::Paper, StickLaw::Karnopp] {
        for w in [10.0, 35.0] {
            let mut p = Params::paper();
            p.rock_speed_rad_s = w;
            p.bit.stick_law = law;
            p.bit.noise_intensity = 0.0;
            let t = Instant::now();
            let tr = simulate(&p, 0, &SimOptions::default()).unwrap();
            let el = t.elapsed().as_secs_f64();
            let n = tr.t_s.len();
            let tail = n * 3 / 4;
            let umax = tr.bit_relative_velocity_rad_s[tail..].iter().cloned().fold(f64::MIN, f64::max);
            let umin = tr.bit_relative_velocity_rad_s[tail..].iter().cloned().fold(f64::MAX, f64::min);
            let sf = tr.stuck[tail..].iter().filter(|&&s| s).count() as f64 / (n - tail) as f64;
            let ev: Vec<_> = tr.events.time_s.iter().zip(&tr.events.entering).filter(|(t, _)| **t > 175.0).map(|(t, e)| format!("{}{:.3}", if *e {"E"} else {"L"}, t)).collect();
            println!("{:?} w={w}: {:.0} steps/s, u in [{umin:.3},{umax:.3}] stuck frac {sf:.3}, events {} ; {:?}", law, n as f64/el, tr.events.len(), ev);
        }
    }
    let (lim, wmax) = Params::paper().stability_limit().unwrap();
    println!("limit {lim} wmax {wmax}");
    let m = DrillString::paper().modes_clamped().unwrap();
    println!("first freqs {:?}", &m.omega_rad_s[..4]);
}
