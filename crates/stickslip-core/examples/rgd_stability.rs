//! The linear stability map of steady drilling of the coupled (RGD) string on the paper
//! string, against simulation, as JSON on stdout (see docs/rgd.md, "The linear stability
//! boundary"; plotted by `benchmarks/plot_rgd_stability.py`).
//!
//! `cargo run --release --example rgd_stability -- PARAM` with PARAM `hook` (the second
//! parameter is the hoisting speed V₀), `eps` (the rock's intrinsic specific energy ε) or
//! `zeta` (the cutting force ratio ζ), the last two hoisting at 10 mm/s. For each value of the second parameter: on the grid ω = 2, 3, …, 40
//! rad/s the number of right-half-plane roots and the simulated growth rate (1/s) of a
//! 1e-6·Ω₀ kick from steady drilling (300 s, 3 s windows); then the linear boundary (the speed
//! above which every root is stable) and the simulated onset, each by bisection to 0.1 %.
//! A second argument sets the axial mass's `mass_lumping` λ (default 0, the consistent mass;
//! `stickslip/DragBit-v1` drills with 0.5): both the linearisation and the simulation use it.
//! The JSON names it and the commit of the work tree (`git describe --always --dirty`).
use stickslip_core::axial::Hook;
use stickslip_core::rgd_stability::{boundary_speed, simulated_growth_rate, simulated_onset_speed, unstable_roots};
use stickslip_core::Params;

const KICK: f64 = 1e-6;
const WINDOW_S: f64 = 3.0;

fn main() {
    let which = std::env::args().nth(1).unwrap_or_else(|| "hook".into());
    let values: Vec<f64> = match which.as_str() {
        "hook" => vec![0.0025, 0.005, 0.0075, 0.01, 0.015, 0.02],
        "eps" => vec![30e6, 45e6, 60e6, 75e6, 90e6],
        "zeta" => vec![0.4, 0.5, 0.6, 0.7, 0.8],
        _ => panic!("PARAM must be hook, eps or zeta"),
    };
    let commit = std::process::Command::new("git")
        .args(["describe", "--always", "--dirty", "--abbrev=7"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map_or_else(|| "unknown".to_string(), |o| String::from_utf8_lossy(&o.stdout).trim().to_string());
    let lumping: f64 = std::env::args().nth(2).map_or(0.0, |a| a.parse().expect("MASS_LUMPING must be a number"));
    let mut rows = Vec::new();
    for &x in &values {
        let mut p = Params::rgd();
        p.duration_s = 300.0;
        p.bit.noise_intensity = 0.0;
        p.axial.mass_lumping = lumping;
        p.hook = Hook::Speed { speed_m_s: 0.01 };
        match which.as_str() {
            "hook" => p.hook = Hook::Speed { speed_m_s: x },
            "eps" => p.drag_bit.intrinsic_specific_energy_pa = x,
            _ => p.drag_bit.cutting_force_ratio = x,
        }
        let mut grid = Vec::new();
        let (mut last_lin, mut last_sim) = (None, None);
        for i in 0..39 {
            let w = 2.0 + i as f64;
            let mut q = p.clone();
            q.rock_speed_rad_s = w;
            let r = unstable_roots(&q).unwrap();
            let g = simulated_growth_rate(&q, KICK * w, WINDOW_S).unwrap();
            if r.rhp_zeros > 0 {
                last_lin = Some(w);
            }
            if g > 0.0 {
                last_sim = Some(w);
            }
            let g = if g.is_finite() { format!("{g:.5}") } else { "1e9".into() };
            grid.push(format!(
                "{{\"omega\": {w}, \"rhp_zeros\": {}, \"growth_per_s\": {g}, \"min_abs_d_at_rad_s\": {:.3}}}",
                r.rhp_zeros, r.min_abs_omega_rad_s
            ));
        }
        let lin = last_lin.map(|w| boundary_speed(&p, w, w + 1.0, 1e-3).unwrap());
        let sim = last_sim.map(|w| simulated_onset_speed(&p, w, w + 1.0, 1e-3, KICK, WINDOW_S).unwrap());
        let f = |v: Option<f64>| v.map_or("null".to_string(), |v| format!("{v:.4}"));
        rows.push(format!(
            "{{\"x\": {x}, \"boundary_rad_s\": {}, \"onset_rad_s\": {}, \"grid\": [{}]}}",
            f(lin),
            f(sim),
            grid.join(", ")
        ));
        eprintln!("{which} {x} (mass_lumping {lumping}): boundary {} onset {}", f(lin), f(sim));
    }
    println!(
        "{{\"param\": \"{which}\", \"mass_lumping\": {lumping}, \"commit\": \"{commit}\", \"rows\": [{}]}}",
        rows.join(",\n")
    );
}
