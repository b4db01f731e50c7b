//! Stick-slip map of fixed settings over the action box (development aid).
use std::time::Instant;
use stickslip_core::env::*;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mode = args.get(1).map(|s| s.as_str()).unwrap_or("stiff_pi");
    let mut cfg = EnvConfig::default();
    cfg.drive.mode = DriveMode::from_name(mode).unwrap();
    let m = EnvModel::new(&cfg).unwrap();
    let t = Instant::now();
    println!("mode {mode}: rows = speed action -1..1, cols = wob action -1..1; cell = stick fraction / SSI");
    for i in 0..9 {
        let a0 = -1.0 + 0.25 * i as f64;
        let mut line = String::new();
        for j in 0..9 {
            let a1 = -1.0 + 0.25 * j as f64;
            let r = ResetSpec::new(1, [a0, a1], m.friction());
            let (mut b, _) = warm_up(&m, &r).unwrap();
            let mut o = IntervalOut::default();
            for _ in 0..600 {
                o = b.interval(&m, &[[a0, a1]])[0];
            }
            let e = b.episode(&m, 0);
            let ssi = (e.bit_speed_max - e.bit_speed_min) / (2.0 * e.bit_speed_mean);
            line += &format!(" {:.2}/{:.2}", e.stick_fraction, ssi);
            let _ = o;
        }
        let (w, _) = m.setpoints([a0, 0.0]);
        println!("{w:5.1} rad/s:{line}");
    }
    println!("wob: {:?}", (0..9).map(|j| m.setpoints([0.0, -1.0 + 0.25 * j as f64]).1 / 1e3).collect::<Vec<_>>());
    println!("{:.1} s", t.elapsed().as_secs_f64());
}
