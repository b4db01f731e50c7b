use stickslip_core::*;
fn lc(p: &Params) -> (f64, f64) {
    let tr = simulate(p, 0, &SimOptions::default()).unwrap();
    let ev = &tr.events; let mut ent = vec![]; let mut lv = vec![];
    for j in 0..ev.len()-1 { if ev.entering[j] && ev.time_s[j+1]-ev.time_s[j] > 0.3 && ev.time_s[j] > 40.0 { ent.push(ev.time_s[j]); lv.push(ev.time_s[j+1]); } }
    let per = (ent[ent.len()-1]-ent[0])/(ent.len()-1) as f64;
    let mut peaks = vec![];
    for c in 0..ent.len()-1 { let (a,b) = (lv[c], ent[c+1]); let m = tr.t_s.iter().zip(&tr.bit_relative_velocity_rad_s).filter(|(t,_)| **t>=a && **t<=b).map(|(_,u)|*u).fold(f64::MIN, f64::max); peaks.push(m); }
    (per, peaks.iter().sum::<f64>()/peaks.len() as f64)
}
fn main() {
    for (name, f) in [("none", 1.0), ("a+1%", 1.01), ("a-1%", 0.99), ("a+0.1%", 1.001), ("a-0.3%", 0.997), ("a+3%", 1.03)] {
        for ripple in [1000.0, 0.0] {
        let mut r = vec![];
        for dt in [0.002, 0.001, 0.0005] {
            let mut p = Params::paper(); p.bit.noise_intensity = 0.0; p.bit.stick_law = StickLaw::Karnopp; p.dt_s = dt; p.duration_s = 100.0;
            p.bit.cutting_torque_nm *= f; p.bit.cutting_ripple_nm = ripple;
            r.push(lc(&p));
        }
        let dp = ((r[0].0-r[1].0).abs(), (r[1].0-r[2].0).abs());
        let du = ((r[0].1-r[1].1).abs(), (r[1].1-r[2].1).abs());
        println!("{name} ripple {ripple}: period d {:.2e} {:.2e} {}  peak d {:.2e} {:.2e} {}", dp.0, dp.1, dp.1<dp.0, du.0, du.1, du.1<du.0);
        }
    }
}
