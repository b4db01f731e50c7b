//! The linear stability boundary of steady drilling of the coupled (RGD) string against
//! simulation (docs/rgd.md, "The linear stability boundary").
use nalgebra::Complex;
use stickslip_core::axial::{AxialString, Hook};
use stickslip_core::model::Tridiag;
use stickslip_core::rgd::Rgd;
use stickslip_core::rgd_stability::{
    boundary_speed, rightmost_root, simulated_growth_rate, simulated_onset_speed, tip_receptance, unstable_roots,
    Linearised,
};
use stickslip_core::Params;

fn params(v0: f64) -> Params {
    let mut p = Params::rgd();
    p.duration_s = 300.0;
    p.bit.noise_intensity = 0.0;
    p.hook = Hook::Speed { speed_m_s: v0 };
    p
}

/// The bit receptances of the FE matrices: static compliance, and poles at the natural
/// frequencies of the Rust eigen solvers (torsional and axial, top clamped).
#[test]
fn receptances_have_the_strings_poles_and_static_compliance() {
    let p = params(0.01);
    let lin = Linearised::new(&p).unwrap();
    for (mck, modes) in
        [(&lin.torsion, p.string.modes_clamped().unwrap()), (&lin.axial, p.axial.modes_clamped(&p.string).unwrap())]
    {
        let k = &mck[2];
        let n = k.len();
        let mut e = vec![0.0; n];
        e[n - 1] = 1.0;
        let static_compliance = k.solve(&e)[n - 1];
        let h0 = tip_receptance(&mck[0], &mck[1], k, Complex::new(0.0, 0.0));
        assert!((h0.re / static_compliance - 1.0).abs() < 1e-12 && h0.im == 0.0, "{h0} vs {static_compliance}");
        let zero = Tridiag::zeros(n);
        for &w in &modes.omega_rad_s[..3] {
            let at = |x: f64| 1.0 / tip_receptance(&mck[0], &zero, k, Complex::new(0.0, x)).norm();
            let r = at(w) / at(1.01 * w);
            assert!(r < 1e-6, "mode {w} rad/s: |1/H| ratio {r:e}");
        }
    }
}

/// The steady state of `Rgd::new_steady` is one of the simulator: without a kick it stays.
#[test]
fn steady_start_is_steady_and_bad_hook_is_refused() {
    let mut p = params(0.01);
    p.rock_speed_rad_s = 20.0;
    let mut m = Rgd::new_steady(&p, 1, 0.0).unwrap();
    let dn0 = 2.0 * std::f64::consts::PI * 0.01 / (4.0 * 20.0);
    for _ in 0..5000 {
        let s = m.advance().unwrap();
        assert!((s.bit_speed_rad_s - 20.0).abs() < 1e-9, "{}", s.bit_speed_rad_s);
        assert!((s.depth_of_cut_m / 4.0 - dn0).abs() < 1e-12 * 1e3, "{} vs {dn0}", s.depth_of_cut_m / 4.0);
    }
    p.hook = Hook::Load { load_n: 1e5 };
    let e = Rgd::new_steady(&p, 1, 0.0).unwrap_err().to_string();
    assert!(e.contains("hook"), "{e}");
    let mut q = params(0.01);
    q.bit.noise_intensity = 1.0;
    let e = simulated_growth_rate(&q, 1e-5, 3.0).unwrap_err().to_string();
    assert!(e.contains("bit.noise_intensity"), "{e}");
}

/// The onset of the oscillation in simulation (a 1e-6·Ω₀ kick from steady drilling, growth
/// against decay) against the linear boundary (the right-half-plane roots of D): within 5 %.
#[test]
fn simulated_onset_falls_on_the_linear_boundary() {
    let p = params(0.01);
    let mut q = p.clone();
    q.rock_speed_rad_s = 11.0;
    assert!(unstable_roots(&q).unwrap().rhp_zeros > 0);
    q.rock_speed_rad_s = 12.0;
    assert_eq!(unstable_roots(&q).unwrap().rhp_zeros, 0);
    let lin = boundary_speed(&p, 11.0, 12.0, 4e-3).unwrap();
    let sim = simulated_onset_speed(&p, 11.0, 12.0, 4e-3, 1e-6, 3.0).unwrap();
    let rel = (sim / lin - 1.0).abs();
    eprintln!("linear boundary {lin:.4} rad/s, simulated onset {sim:.4} rad/s, relative {rel:.2e}");
    assert!(rel < 0.05, "linear {lin} vs simulated {sim}");
    // well inside either side, simulation agrees in sign with the root count
    q.rock_speed_rad_s = 20.0;
    assert!(simulated_growth_rate(&q, 2e-5, 3.0).unwrap() < 0.0);
    q.rock_speed_rad_s = 8.0;
    assert!(simulated_growth_rate(&q, 8e-6, 3.0).unwrap() > 0.0);
}

/// The simulated growth rate of the kicked steady state against the real part of the
/// rightmost root of D (Newton), on the unstable side: far (ω = 10 rad/s) and near (11.7).
#[test]
fn simulated_growth_rate_is_the_rightmost_roots_real_part() {
    for (w, dur) in [(10.0, 20.0), (11.7, 300.0)] {
        let mut p = params(0.01);
        p.rock_speed_rad_s = w;
        p.duration_s = dur;
        let root = rightmost_root(&Linearised::new(&p).unwrap(), 150.0).unwrap();
        let g = simulated_growth_rate(&p, 1e-6 * w, 0.5).unwrap();
        eprintln!("ω {w}: rightmost root {root}, simulated growth {g:.5} /s");
        assert!(root.re > 0.0 && (g / root.re - 1.0).abs() < 0.05, "ω {w}: root {root} vs simulated {g}");
    }
}

/// `stickslip/DragBit-v1`'s mixed axial mass (`axial.mass_lumping` = ½): the linearisation
/// assembles the simulator's mass, so the axial receptance has the mixed mass's poles (and not
/// the consistent mass's, 6e-5 to 1.1e-3 away), and the simulated onset falls on the mixed
/// mass's linear boundary within 5 %.
#[test]
fn with_the_mixed_mass_the_simulated_onset_falls_on_its_linear_boundary() {
    let mut p = params(0.01);
    p.axial.mass_lumping = 0.5;
    let lin = Linearised::new(&p).unwrap();
    let k = &lin.axial[2];
    let zero = Tridiag::zeros(k.len());
    let inv_h = |x: f64| 1.0 / tip_receptance(&lin.axial[0], &zero, k, Complex::new(0.0, x)).norm();
    let mixed = p.axial.modes_clamped(&p.string).unwrap();
    let consistent = AxialString { mass_lumping: 0.0, ..p.axial }.modes_clamped(&p.string).unwrap();
    for j in 0..3 {
        let (wm, wc) = (mixed.omega_rad_s[j], consistent.omega_rad_s[j]);
        let (rm, rc) = (inv_h(wm) / inv_h(1.01 * wm), inv_h(wc) / inv_h(1.01 * wc));
        assert!(
            rm < 1e-6 && rc > 1e-3,
            "mode {}: |1/H| ratio {rm:e} at the mixed mass's pole, {rc:e} at the consistent's",
            j + 1
        );
    }
    let (lo, hi) = (11.0, 12.0);
    let lin_b = boundary_speed(&p, lo, hi, 4e-3).unwrap();
    let sim = simulated_onset_speed(&p, lo, hi, 4e-3, 1e-6, 3.0).unwrap();
    let rel = (sim / lin_b - 1.0).abs();
    // the boundary hardly moves with the lumping (docs/rgd.md quotes this number): to 1e-5
    let mut c = p.clone();
    c.axial.mass_lumping = 0.0;
    let (fine_m, fine_c) = (boundary_speed(&p, lo, hi, 1e-5).unwrap(), boundary_speed(&c, lo, hi, 1e-5).unwrap());
    let shift = fine_m / fine_c - 1.0;
    eprintln!(
        "mixed mass: linear boundary {lin_b:.4} rad/s, simulated onset {sim:.4} rad/s, relative {rel:.2e}; \
         to 1e-5: mixed {fine_m:.5}, consistent {fine_c:.5} rad/s, shift {shift:.2e}"
    );
    assert!(rel < 0.05, "linear {lin_b} vs simulated {sim}");
    assert!(shift.abs() < 1e-2, "the lumping moves the boundary by {shift:e}");
}

/// A hard rock (ε = 90 MPa) has an isolated unstable lobe at high speed (27–31 rad/s with the
/// mixed mass at the default mesh, 27.75–30.25 rad/s at four times the elements with either mass):
/// at 29 rad/s the mixed mass's D has unstable roots and the kicked simulation grows, and so does
/// the refined mesh's linearisation, while the consistent mass at the default mesh misses the lobe
/// (its high axial modes are too stiff). The boundary "above which all is stable" is then the lobe's
/// upper edge, so the map's ε = 90 MPa point is 31.0 rad/s for DragBit-v1's mass and 14.3 for v0's.
#[test]
fn a_hard_rock_has_a_high_speed_lobe_that_the_mixed_mass_resolves() {
    let mut p = params(0.01);
    p.drag_bit.intrinsic_specific_energy_pa = 90e6;
    p.rock_speed_rad_s = 29.0;
    p.axial.mass_lumping = 0.5;
    assert_eq!(unstable_roots(&p).unwrap().rhp_zeros, 2);
    let g = simulated_growth_rate(&p, 1e-6 * 29.0, 3.0).unwrap();
    assert!(g > 0.0, "mixed mass at 29 rad/s: simulated growth {g}");
    let mut fine = p.clone();
    fine.axial.mass_lumping = 0.0;
    for s in fine.string.sections.iter_mut() {
        s.n_elements *= 4;
    }
    fine.dt_s = 0.5e-3;
    assert_eq!(unstable_roots(&fine).unwrap().rhp_zeros, 2, "the refined mesh has the lobe");
    let mut coarse = p.clone();
    coarse.axial.mass_lumping = 0.0;
    assert_eq!(unstable_roots(&coarse).unwrap().rhp_zeros, 0, "the consistent mass at the default mesh misses it");
    p.rock_speed_rad_s = 32.0;
    assert_eq!(unstable_roots(&p).unwrap().rhp_zeros, 0, "stable above the lobe");
}
