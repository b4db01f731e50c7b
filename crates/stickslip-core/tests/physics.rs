//! Physics test suite of stickslip-core.
//!
//! Every test checks a physical or numerical property against an independent
//! reference (an analytic solution, an exact discrete identity, a convergence
//! rate, a documented invariant) and prints what it measured, so that
//! `cargo test --release -p stickslip-core --test physics -- --nocapture`
//! doubles as a validation report.

use std::f64::consts::PI;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use stickslip_core::{
    monte_carlo, simulate, Block, DrillString, Error, Integrator, McOptions, McResult, Params, PdfGrid, Section,
    SimOptions, StickLaw, Trajectory,
};

// ---------------------------------------------------------------------------
// helpers
// ---------------------------------------------------------------------------

const RHO: f64 = 7850.0;
const G: f64 = 7.9e10;

/// 1000 m of 5" drill pipe (the paper's pipe) in `n` elements.
fn pipe(length_m: f64, n: usize) -> Section {
    Section {
        length_m,
        outer_diameter_m: 0.127,
        inner_diameter_m: 0.095,
        density_kg_m3: RHO,
        shear_modulus_pa: G,
        n_elements: n,
    }
}

fn uniform_string(n: usize, tip: f64) -> DrillString {
    DrillString { sections: vec![pipe(1000.0, n)], tip_inertia_kg_m2: tip }
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

fn lane0(x: &[[f64; 1]]) -> Vec<f64> {
    x.iter().map(|v| v[0]).collect()
}

fn bits(x: &[f64]) -> Vec<u64> {
    x.iter().map(|v| v.to_bits()).collect()
}

/// Index of the first record at or after `t`.
fn idx_from(tr: &Trajectory, t: f64) -> usize {
    tr.t_s.iter().position(|&s| s >= t).expect("t beyond the trajectory")
}

/// Entering-stick event times at or after `t`.
fn stick_entries_after(tr: &Trajectory, t: f64) -> Vec<f64> {
    tr.events.time_s.iter().zip(&tr.events.entering).filter(|(&s, &e)| e && s >= t).map(|(&s, _)| s).collect()
}

fn run_mc(p: &Params, o: &McOptions) -> McResult {
    let progress = AtomicUsize::new(0);
    let cancel = AtomicBool::new(false);
    let r = monte_carlo(p, o, &progress, &cancel).expect("monte carlo");
    assert_eq!(progress.load(Ordering::Relaxed), o.n_samples, "progress counts every sample once");
    r
}

// ---------------------------------------------------------------------------
// 1. natural frequencies of a uniform clamped-free shaft
// ---------------------------------------------------------------------------

/// omega_k = (2k-1) pi c / (2L) of a clamped-free uniform shaft.
fn fixed_free_exact(k: usize) -> f64 {
    let c = (G / RHO).sqrt();
    (2 * k - 1) as f64 * PI * c / (2.0 * 1000.0)
}

#[test]
fn natural_frequencies_uniform_fixed_free_shaft() {
    // fine mesh: first three within 0.1 %
    let m = uniform_string(200, 0.0).modes_clamped().unwrap();
    assert_eq!(m.omega_rad_s.len(), 200, "one mode per free DOF");
    for k in 1..=3 {
        let e = rel(m.omega_rad_s[k - 1], fixed_free_exact(k));
        println!(
            "uniform shaft, 200 el: mode {k}: FE {:.6} rad/s exact {:.6} rad/s rel err {e:.3e}",
            m.omega_rad_s[k - 1],
            fixed_free_exact(k)
        );
        assert!(e < 1e-3, "mode {k}: relative error {e:e} >= 0.1 %");
    }

    // refinement: monotone, second order, and from above (consistent mass =
    // Rayleigh-Ritz, so the FE frequencies are upper bounds)
    let meshes = [10usize, 20, 40, 80];
    let errs: Vec<Vec<f64>> = meshes
        .iter()
        .map(|&n| {
            let m = uniform_string(n, 0.0).modes_clamped().unwrap();
            (1..=3)
                .map(|k| {
                    let w = m.omega_rad_s[k - 1];
                    let w0 = fixed_free_exact(k);
                    assert!(w > w0, "n={n} mode {k}: FE frequency {w} must be an upper bound of {w0}");
                    rel(w, w0)
                })
                .collect()
        })
        .collect();
    for k in 0..3 {
        let e: Vec<f64> = errs.iter().map(|v| v[k]).collect();
        let ratios: Vec<f64> = e.windows(2).map(|w| w[0] / w[1]).collect();
        let es: Vec<String> = e.iter().map(|x| format!("{x:.3e}")).collect();
        println!("mode {}: errors at {:?} elements = {:?}, ratios per halving = {:.3?}", k + 1, meshes, es, ratios);
        for (j, r) in ratios.iter().enumerate() {
            assert!(
                *r > 3.0 && *r < 5.0,
                "mode {}: error ratio {r} from {} to {} elements is not ~4",
                k + 1,
                meshes[j],
                meshes[j + 1]
            );
        }
    }
    // the leading error term of linear elements with consistent mass: (kh)^2/24
    let h = 1000.0 / 80.0;
    let c = (G / RHO).sqrt();
    for k in 1..=3 {
        let kh = fixed_free_exact(k) / c * h;
        let pred = kh * kh / 24.0;
        let e = errs[3][k - 1];
        println!("mode {k}, 80 el: error {e:.4e}, leading term (kh)^2/24 = {pred:.4e}");
        assert!(rel(e, pred) < 0.02, "mode {k}: error {e:e} vs (kh)^2/24 = {pred:e}");
    }
}

// ---------------------------------------------------------------------------
// 2. tip inertia: (kL) tan(kL) = rho J L / J_t
// ---------------------------------------------------------------------------

/// The k-th root (k >= 1) of x tan x = mu, in ((k-1) pi, (k-1) pi + pi/2).
fn tip_root(k: usize, mu: f64) -> f64 {
    let f = |x: f64| x * x.tan() - mu;
    let mut lo = (k - 1) as f64 * PI + 1e-14;
    let mut hi = (k - 1) as f64 * PI + PI / 2.0 - 1e-12;
    assert!(f(lo) < 0.0 && f(hi) > 0.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if f(mid) < 0.0 {
            lo = mid
        } else {
            hi = mid
        }
    }
    0.5 * (lo + hi)
}

#[test]
fn natural_frequencies_with_tip_inertia() {
    let l = 1000.0;
    let c = (G / RHO).sqrt();
    let string_inertia = pipe(l, 1).inertia_kg_m2(); // rho J L
                                                     // a light, an equal and a heavy tip
    for ratio in [0.1, 1.0, 10.0] {
        let jt = ratio * string_inertia;
        let mu = string_inertia / jt;
        let coarse = uniform_string(25, jt).modes_clamped().unwrap();
        let fine = uniform_string(200, jt).modes_clamped().unwrap();
        for k in 1..=3 {
            let x = tip_root(k, mu);
            assert!((x * x.tan() - mu).abs() < 1e-9 * mu.max(1.0), "bisection did not converge");
            let w = x * c / l;
            let e = rel(fine.omega_rad_s[k - 1], w);
            let ec = rel(coarse.omega_rad_s[k - 1], w);
            println!(
                "J_t = {ratio} rho J L: mode {k}: kL = {x:.6}, exact {w:.6} rad/s, FE(200) {:.6} rel err {e:.3e}, FE(25) rel err {ec:.3e}",
                fine.omega_rad_s[k - 1]
            );
            assert!(e < 1e-3, "tip ratio {ratio}, mode {k}: error {e:e}");
            assert!(
                e < ec / 10.0,
                "tip ratio {ratio}, mode {k}: refining 25 -> 200 elements must cut the error by > 10x"
            );
        }
        // a heavy tip behaves like a spring-mass: omega_1^2 ~ k/(J_t + rhoJL/3)
        if ratio == 10.0 {
            let k_s = pipe(l, 1).stiffness_nm_per_rad();
            let w_sdof = (k_s / (jt + string_inertia / 3.0)).sqrt();
            let e = rel(fine.omega_rad_s[0], w_sdof);
            println!(
                "heavy tip: omega_1 {:.6} vs spring-mass (J_t + rhoJL/3) {w_sdof:.6}, rel diff {e:.2e}",
                fine.omega_rad_s[0]
            );
            assert!(e < 1e-3);
        }
    }
}

// ---------------------------------------------------------------------------
// 3. static twist under a constant bit torque
// ---------------------------------------------------------------------------

fn static_params(string: DrillString, torque: f64) -> Params {
    let mut p = Params::paper();
    p.string = string;
    p.bit.wob_n = 0.0;
    p.bit.cutting_ripple_nm = 0.0;
    p.bit.noise_intensity = 0.0;
    p.bit.cutting_torque_nm = torque;
    p.rock_speed_rad_s = 0.0;
    // over-damp the first mode (zeta_1 ~ 1.2-1.5), beta damps the rest
    let w1 = p.string.modes_clamped().unwrap().omega_rad_s[0];
    p.alpha_per_s = 2.5 * w1;
    p.beta_s = 0.03;
    p.dt_s = 0.002;
    p.duration_s = 60.0;
    p
}

#[test]
fn static_twist_under_constant_bit_torque() {
    let t = 5.0e3;
    let cases: Vec<(&str, DrillString)> = vec![
        ("uniform pipe, 40 el", uniform_string(40, 0.0)),
        ("uniform pipe, 1 el", uniform_string(1, 0.0)),
        ("paper string (pipe + collars)", DrillString::paper()),
        ("paper string + 50 kg m^2 tip", DrillString { tip_inertia_kg_m2: 50.0, ..DrillString::paper() }),
        (
            "three sections, uneven mesh",
            DrillString {
                sections: vec![
                    pipe(700.0, 7),
                    pipe(300.0, 11),
                    Section { n_elements: 3, ..DrillString::paper().sections[1].clone() },
                ],
                tip_inertia_kg_m2: 0.0,
            },
        ),
    ];
    for (name, s) in cases {
        let p = static_params(s, t);
        let expected = t * p.string.compliance_rad_per_nm();
        // the compliance is sum l/(GJ)
        let by_hand: f64 =
            p.string.sections.iter().map(|s| s.length_m / (s.shear_modulus_pa * s.polar_moment_m4())).sum();
        assert!(rel(p.string.compliance_rad_per_nm(), by_hand) < 1e-14);

        let tr = simulate(&p, 0, &SimOptions { record_every: 100, ..Default::default() }).unwrap();
        let q = *tr.bit_displacement_rad.last().unwrap();
        let ts = *tr.surface_torque_nm.last().unwrap();
        let e = rel(q, expected);
        println!("{name}: bit twist {q:.9} rad, T*sum(l/GJ) = {expected:.9} rad, rel err {e:.2e}; surface torque {ts:.6} N m");
        assert!(e < 1e-8, "{name}: static twist error {e:e}");
        // the top element transmits the whole bit torque
        assert!(rel(ts, t) < 1e-8, "{name}: surface torque {ts} != bit torque {t}");
        // the bit torque applied is exactly the cutting torque (no friction)
        assert!(tr.bit_torque_nm.iter().all(|&x| x == t));

        // every node: the twist grows linearly with the compliance from the top
        let it = Integrator::new(&p).unwrap();
        let mut b = Block::<1>::from_rest(&it, 0, 0);
        for _ in 0..p.n_steps() {
            b.advance(&it);
        }
        let q = lane0(b.q());
        let mut acc = 0.0;
        let mut j = 0;
        for sec in &p.string.sections {
            let le = sec.length_m / sec.n_elements as f64;
            for _ in 0..sec.n_elements {
                acc += le / (sec.shear_modulus_pa * sec.polar_moment_m4());
                assert!(rel(q[j], t * acc) < 1e-8, "{name}: node {} twist {} vs {}", j + 1, q[j], t * acc);
                j += 1;
            }
        }
        // and the string is at rest
        let vmax = b.v().iter().map(|v| v[0].abs()).fold(0.0, f64::max);
        assert!(vmax < 1e-9 * expected, "{name}: still moving, max |v| = {vmax:e}");
    }
}

// ---------------------------------------------------------------------------
// 4. discrete energy balance of the central difference
// ---------------------------------------------------------------------------

#[derive(Debug)]
struct EnergyRun {
    /// max over steps of |E+ - E- + dt vc C vc - dt T vc_bit|
    max_resid: f64,
    /// max stored energy E_{i+1/2}
    scale: f64,
    /// cumulative input work, dissipation, stored energy change since E_{1/2}
    work: f64,
    diss: f64,
    d_e: f64,
    /// max |E_{i+1/2} - E_{1/2} - W_i + D_i| over the run
    max_drift: f64,
    min_step_diss: f64,
    n_stuck: usize,
    max_bit_q: f64,
}

fn energy_run(p: &Params, seed: u64) -> EnergyRun {
    let it = Integrator::new(p).unwrap();
    let (m, k, c) = (it.mass().clone(), it.stiffness().clone(), it.damping().clone());
    let nb = it.n - 1;
    let dt = it.dt;
    let mut b = Block::<1>::from_rest(&it, seed, 0);
    // step 0 is the special start
    let mut q_prev = lane0(b.q());
    b.advance(&it);
    let mut q_cur = lane0(b.q());
    let mut v_minus = lane0(b.v());
    let e_half = 0.5 * m.quad(&v_minus, &v_minus) + 0.5 * k.quad(&q_prev, &q_cur);
    let mut r = EnergyRun {
        max_resid: 0.0,
        scale: e_half.abs(),
        work: 0.0,
        diss: 0.0,
        d_e: 0.0,
        max_drift: 0.0,
        min_step_diss: f64::INFINITY,
        n_stuck: 0,
        max_bit_q: 0.0,
    };
    for _ in 1..p.n_steps() {
        assert_eq!(bits(&lane0(b.q())), bits(&q_cur));
        assert_eq!(bits(&lane0(b.v())), bits(&v_minus), "Block.v must be v_(i-1/2)");
        let out = b.advance(&it);
        let q_next = lane0(b.q());
        let v_plus = lane0(b.v());
        let e_minus = 0.5 * m.quad(&v_minus, &v_minus) + 0.5 * k.quad(&q_prev, &q_cur);
        let e_plus = 0.5 * m.quad(&v_plus, &v_plus) + 0.5 * k.quad(&q_cur, &q_next);
        let vc: Vec<f64> = v_plus.iter().zip(&v_minus).map(|(a, b)| 0.5 * (a + b)).collect();
        let diss = dt * c.quad(&vc, &vc);
        let win = dt * out.torque[0] * vc[nb];
        let resid = e_plus - e_minus + diss - win;
        r.max_resid = r.max_resid.max(resid.abs());
        r.scale = r.scale.max(e_plus.abs());
        r.work += win;
        r.diss += diss;
        r.d_e = e_plus - e_half;
        r.max_drift = r.max_drift.max((r.d_e - r.work + r.diss).abs());
        r.min_step_diss = r.min_step_diss.min(diss);
        r.n_stuck += out.stuck[0] as usize;
        r.max_bit_q = r.max_bit_q.max(q_next[nb]);
        q_prev = q_cur;
        q_cur = q_next;
        v_minus = v_plus;
    }
    r
}

#[test]
fn energy_balance_undamped_frictionless() {
    let t = 5.0e3;
    for (name, s) in [("uniform 40 el", uniform_string(40, 0.0)), ("paper string", DrillString::paper())] {
        let mut p = Params::paper();
        p.string = s;
        p.bit.wob_n = 0.0;
        p.bit.cutting_ripple_nm = 0.0;
        p.bit.noise_intensity = 0.0;
        p.bit.cutting_torque_nm = t;
        p.alpha_per_s = 0.0;
        p.beta_s = 0.0;
        p.dt_s = 0.002;
        p.duration_s = 40.0; // 20000 steps
        let r = energy_run(&p, 0);
        let q_static = t * p.string.compliance_rad_per_nm();
        println!(
            "undamped, no friction, {name}: {} steps, max |step residual| = {:.3e} J = {:.3e} of max E ({:.4e} J); \
             max |E - E0 - W| = {:.3e} of max E; work {:.6e} J, dissipation {:.1e} J; peak bit twist {:.4} x static",
            p.n_steps() - 1,
            r.max_resid,
            r.max_resid / r.scale,
            r.scale,
            r.max_drift / r.scale,
            r.work,
            r.diss,
            r.max_bit_q / q_static
        );
        assert_eq!(r.diss, 0.0, "no damping: no dissipation");
        assert!(r.max_resid <= 1e-9 * r.scale, "{name}: step residual {:e}", r.max_resid / r.scale);
        assert!(r.max_drift <= 1e-9 * r.scale, "{name}: energy drift {:e}", r.max_drift / r.scale);
        // a suddenly applied torque on an undamped string twists the bit up to
        // twice its static twist (exactly twice for the continuum; FE dispersion
        // makes the peak a little lower or higher)
        assert!(
            r.max_bit_q > 1.8 * q_static && r.max_bit_q < 2.1 * q_static,
            "peak twist {} x static",
            r.max_bit_q / q_static
        );
    }
}

#[test]
fn energy_balance_damped_with_friction() {
    for law in [StickLaw::Paper, StickLaw::Karnopp] {
        for noise in [0.0, 15.0] {
            let mut p = Params::paper(); // paper damping, full friction law, 10 rad/s: stick-slip
            p.bit.stick_law = law;
            p.bit.noise_intensity = noise;
            p.duration_s = 24.0; // 12000 steps, several stick-slip cycles
            let r = energy_run(&p, 7);
            let bal = r.work - r.diss - r.d_e;
            println!(
                "{law:?}, S = {noise}: max |step residual| = {:.3e} of max E ({:.4e} J); input work {:.6e} J = dissipation {:.6e} J + dE {:.6e} J, \
                 imbalance {:.3e} J ({:.2e} of the work); stuck steps {}",
                r.max_resid / r.scale,
                r.scale,
                r.work,
                r.diss,
                r.d_e,
                bal,
                bal.abs() / r.work.abs(),
                r.n_stuck
            );
            assert!(r.n_stuck > 0, "the run must include stick phases");
            assert!(r.min_step_diss >= 0.0, "C = alpha M + beta K is positive semi-definite");
            assert!(r.diss > 0.1 * r.work.abs(), "damping dissipates a real share of the input work");
            assert!(r.max_resid <= 1e-9 * r.scale, "{law:?} S={noise}: step residual {:e}", r.max_resid / r.scale);
            assert!(bal.abs() <= 1e-9 * r.work.abs().max(r.scale), "{law:?} S={noise}: imbalance {bal:e} J");
        }
    }
}

// ---------------------------------------------------------------------------
// 5. stick-slip at 10 rad/s, none at 35 rad/s
// ---------------------------------------------------------------------------

#[test]
fn stick_slip_at_low_speed_not_at_high_speed() {
    for law in [StickLaw::Paper, StickLaw::Karnopp] {
        for noise in [0.0, Params::paper().bit.noise_intensity] {
            for omega in [10.0, 35.0] {
                let mut p = Params::paper();
                p.bit.stick_law = law;
                p.bit.noise_intensity = noise;
                p.rock_speed_rad_s = omega;
                p.duration_s = 100.0;
                let tr = simulate(&p, 3, &SimOptions::default()).unwrap();
                let i0 = idx_from(&tr, 50.0);
                let tail_n = tr.t_s.len() - i0;
                let frac = tr.stuck[i0..].iter().filter(|&&s| s).count() as f64 / tail_n as f64;
                let entries = stick_entries_after(&tr, 50.0);
                let umin = tr.bit_relative_velocity_rad_s[i0..].iter().cloned().fold(f64::INFINITY, f64::min);
                let umax = tr.bit_relative_velocity_rad_s[i0..].iter().cloned().fold(f64::NEG_INFINITY, f64::max);
                println!(
                    "{law:?} S={noise} omega={omega}: last 50 s: {} stick entries, stick fraction {frac:.3}, u in [{umin:.3}, {umax:.3}] rad/s",
                    entries.len()
                );
                // events alternate enter / leave, starting with an entry
                for (j, &e) in tr.events.entering.iter().enumerate() {
                    assert_eq!(e, j % 2 == 0, "events must alternate enter/leave");
                }
                assert!(tr.events.time_s.windows(2).all(|w| w[0] <= w[1]));
                if omega == 10.0 {
                    assert!(entries.len() >= 5, "{law:?} S={noise}: only {} stick entries in 50 s", entries.len());
                    assert!(frac > 0.1, "{law:?} S={noise}: stick fraction {frac}");
                    // in slip the bit overshoots the rock speed (stick-slip, not a slow creep)
                    assert!(umax > 1.5 * omega, "{law:?} S={noise}: max bit speed {umax}");
                } else {
                    assert!(entries.is_empty(), "{law:?} S={noise}: stick at 35 rad/s");
                    assert!(frac == 0.0);
                    assert!(umin > 0.8 * omega, "{law:?} S={noise}: min relative velocity {umin}");
                }
            }
        }
    }
}

// ---------------------------------------------------------------------------
// 6. Karnopp: exact stick line, bounded static friction, kinetic law in slip
// ---------------------------------------------------------------------------

#[test]
fn karnopp_stick_is_flat_and_static_friction_bounded() {
    let mut p = Params::paper();
    p.bit.stick_law = StickLaw::Karnopp;
    p.bit.noise_intensity = 0.0;
    p.duration_s = 60.0;
    let tr = simulate(&p, 0, &SimOptions::default()).unwrap();
    let b = &p.bit;
    let wr = b.wob_n * b.bit_radius_m;
    let cap = wr * b.mu_static;
    let n_omega = b.n_cutters * p.rock_speed_rad_s;
    let (mut n_stuck, mut n_slip, mut max_hold, mut max_kin_err) = (0usize, 0usize, 0.0f64, 0.0f64);
    for i in 1..tr.t_s.len() {
        let t0 = b.cutting_torque_nm + b.cutting_ripple_nm * (n_omega * tr.t_s[i]).sin();
        let friction = tr.bit_torque_nm[i] - t0;
        let u = tr.bit_relative_velocity_rad_s[i];
        if tr.stuck[i - 1] {
            assert_eq!(u, 0.0, "t = {}: stuck in the previous step but u = {u:e}", tr.t_s[i]);
        }
        if tr.stuck[i] {
            n_stuck += 1;
            max_hold = max_hold.max(friction.abs());
            assert!(
                friction.abs() <= cap * (1.0 + 1e-12),
                "t = {}: holding torque {friction} beyond W r mu1 = {cap}",
                tr.t_s[i]
            );
        } else {
            n_slip += 1;
            let kin = wr * b.mu_kinetic(u);
            let err = (friction.abs() - kin).abs() / kin;
            max_kin_err = max_kin_err.max(err);
            assert!(err < 1e-9, "t = {}: slip friction {friction} vs W r mu2(|u|) = {kin}", tr.t_s[i]);
            if u != 0.0 {
                assert_eq!(friction.signum(), u.signum(), "kinetic friction acts along u");
            }
        }
    }
    let i0 = idx_from(&tr, 30.0);
    let zeros = tr.bit_relative_velocity_rad_s[i0..].iter().filter(|&&u| u == 0.0).count();
    println!(
        "Karnopp: {n_stuck} stuck / {n_slip} slipping steps; max holding friction {max_hold:.3} N m = {:.6} of W r mu1 = {cap:.1}; \
         max kinetic-law error {max_kin_err:.2e}; exact u = 0 on {:.3} of the last 30 s",
        max_hold / cap,
        zeros as f64 / (tr.t_s.len() - i0) as f64
    );
    assert!(n_stuck > 1000 && n_slip > 1000);
    // break-away happens when the static capacity is reached
    assert!(max_hold > 0.99 * cap, "the holding torque never approaches W r mu1: {max_hold} vs {cap}");
    assert!(zeros as f64 > 0.1 * (tr.t_s.len() - i0) as f64, "a flat stick line u = 0");
}

#[test]
fn paper_law_torque_follows_eqs_5_to_7() {
    // eqs. 5-7 as written: inside the band |u| <= e the friction torque is the
    // constant W r mu1; outside it is W r mu2(|u|) sgn(u)
    let mut p = Params::paper();
    p.bit.stick_law = StickLaw::Paper;
    p.bit.noise_intensity = 0.0;
    p.duration_s = 60.0;
    let tr = simulate(&p, 0, &SimOptions::default()).unwrap();
    let b = &p.bit;
    let wr = b.wob_n * b.bit_radius_m;
    let n_omega = b.n_cutters * p.rock_speed_rad_s;
    let (mut n_band, mut n_out, mut n_neg) = (0usize, 0usize, 0usize);
    for i in 1..tr.t_s.len() {
        let t0 = b.cutting_torque_nm + b.cutting_ripple_nm * (n_omega * tr.t_s[i]).sin();
        let friction = tr.bit_torque_nm[i] - t0;
        let u = tr.bit_relative_velocity_rad_s[i];
        let expected = if u.abs() <= b.stick_band_rad_s {
            n_band += 1;
            wr * b.mu_static
        } else {
            n_out += 1;
            n_neg += (u < 0.0) as usize;
            u.signum() * wr * b.mu_kinetic(u)
        };
        assert!(
            (friction - expected).abs() <= 1e-9 * wr,
            "t = {}: u = {u}: friction {friction} vs {expected}",
            tr.t_s[i]
        );
    }
    // the stick indicator (mean |u| over min_phase_s within 2 rad/s) marks stick phases
    let i0 = idx_from(&tr, 30.0);
    let frac = tr.stuck[i0..].iter().filter(|&&s| s).count() as f64 / (tr.t_s.len() - i0) as f64;
    println!("Paper law: {n_band} steps in the band, {n_out} outside ({n_neg} with u < 0: the bit briefly turns backwards); stick indicator on {frac:.3} of the last 30 s");
    assert!(n_band > 100, "the bit enters the stick band");
    assert!(frac > 0.1);
}

// ---------------------------------------------------------------------------
// 7. convergence with the time step
// ---------------------------------------------------------------------------

/// Limit-cycle measures of a Karnopp run after `t0`: (period, mean over
/// cycles of the peak bit speed, max bit speed, mean stick duration, cycles).
/// Only stick phases longer than 0.3 s count as cycle starts: with the cutting
/// ripple the bit sometimes re-sticks for a few tens of ms just after a
/// break-away, which is not a new cycle.
fn limit_cycle(p: &Params, t0: f64) -> (f64, f64, f64, f64, usize) {
    let tr = simulate(p, 0, &SimOptions::default()).unwrap();
    let ev = &tr.events;
    let (mut ent, mut lv) = (vec![], vec![]);
    for j in 0..ev.len().saturating_sub(1) {
        if ev.entering[j] && ev.time_s[j] >= t0 && ev.time_s[j + 1] - ev.time_s[j] > 0.3 {
            ent.push(ev.time_s[j]);
            lv.push(ev.time_s[j + 1]);
        }
    }
    assert!(ent.len() >= 10, "too few stick-slip cycles: {}", ent.len());
    let period = (ent[ent.len() - 1] - ent[0]) / (ent.len() - 1) as f64;
    let spread = ent.windows(2).map(|w| (w[1] - w[0] - period).abs()).fold(0.0, f64::max);
    assert!(spread < 0.05 * period, "not a (quasi-)periodic limit cycle: period {period}, deviation {spread}");
    let mut peaks = vec![];
    for c in 0..ent.len() - 1 {
        let m = tr
            .t_s
            .iter()
            .zip(&tr.bit_relative_velocity_rad_s)
            .filter(|(&t, _)| t >= lv[c] && t <= ent[c + 1])
            .map(|(_, &u)| u)
            .fold(f64::NEG_INFINITY, f64::max);
        peaks.push(m);
    }
    let mean_peak = peaks.iter().sum::<f64>() / peaks.len() as f64;
    let i0 = idx_from(&tr, t0);
    let umax = tr.bit_relative_velocity_rad_s[i0..].iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let stick = ent.iter().zip(&lv).map(|(a, b)| b - a).sum::<f64>() / ent.len() as f64;
    (period, mean_peak, umax, stick, ent.len() - 1)
}

#[test]
fn stick_slip_converges_with_time_step() {
    for (label, ripple, dts) in [
        ("defaults", 1.0e3, vec![0.002, 0.001, 0.0005]),
        ("no ripple (strictly periodic)", 0.0, vec![0.002, 0.001, 0.0005, 0.00025]),
    ] {
        let mut res = vec![];
        for &dt in &dts {
            let mut p = Params::paper();
            p.bit.stick_law = StickLaw::Karnopp;
            p.bit.noise_intensity = 0.0;
            p.bit.cutting_ripple_nm = ripple;
            p.dt_s = dt;
            p.duration_s = 100.0;
            let r = limit_cycle(&p, 40.0);
            println!(
                "{label}, dt = {dt}: period {:.6} s over {} cycles, mean peak bit speed {:.5} rad/s, max bit speed {:.5} rad/s, mean stick phase {:.5} s",
                r.0, r.4, r.1, r.2, r.3
            );
            res.push(r);
        }
        for (name, v) in [
            ("period", res.iter().map(|r| r.0).collect::<Vec<_>>()),
            ("mean peak bit speed", res.iter().map(|r| r.1).collect()),
        ] {
            let d: Vec<f64> = v.windows(2).map(|w| (w[0] - w[1]).abs()).collect();
            let ratios: Vec<f64> = d.windows(2).map(|w| w[0] / w[1]).collect();
            let spread = (v[0] - v[v.len() - 1]).abs() / v[v.len() - 1];
            let ds: Vec<String> = d.iter().map(|x| format!("{x:.3e}")).collect();
            println!(
                "{label}: {name}: successive differences {ds:?}, ratios {ratios:.3?}, coarsest vs finest {spread:.2e}"
            );
            assert!(spread < 0.03, "{label}: {name}: {} vs {}", v[0], v[v.len() - 1]);
            // With the cutting ripple the limit cycle is only quasi-periodic
            // (the ripple phase at stick differs from cycle to cycle), so the
            // cycle-mean peak speed carries an O(1e-3) sampling jitter that a
            // 0.1 % change of any parameter reshuffles; its differences need
            // not shrink strictly. The period (a mean over ~14 cycles) does.
            if ripple == 0.0 || name == "period" {
                for w in d.windows(2) {
                    assert!(w[1] < w[0], "{label}: {name}: differences do not shrink: {d:?}");
                }
            } else {
                let fine = d[d.len() - 1] / v[v.len() - 1];
                assert!(fine < 3e-3, "{label}: {name}: dt 0.001 vs 0.0005 differ by {fine:e}");
            }
            if ripple == 0.0 {
                // a clean limit cycle converges at a steady rate (first order:
                // the stick/slip switching is resolved to one step)
                for r in &ratios {
                    assert!(*r > 1.5, "{label}: {name}: convergence ratio {r}");
                }
            }
        }
        // the overall maximum bit speed (a single extreme over ~15 cycles) agrees too
        let umax: Vec<f64> = res.iter().map(|r| r.2).collect();
        assert!(
            (umax[0] - umax[umax.len() - 1]).abs() < 0.03 * umax[umax.len() - 1],
            "{label}: max bit speed {umax:?}"
        );
    }
}

// ---------------------------------------------------------------------------
// 8. determinism
// ---------------------------------------------------------------------------

fn small_mc(seed: u64, n: usize) -> (Params, McOptions) {
    let mut p = Params::paper();
    p.duration_s = 20.0;
    let o = McOptions {
        n_samples: n,
        seed,
        record_every: 5,
        snapshot_times_s: (0..=40).map(|i| 0.5 * i as f64).collect(),
        pdf_grid: Some(PdfGrid {
            q_min_rad: 0.0,
            q_max_rad: 40.0,
            n_q: 20,
            u_min_rad_s: -5.0,
            u_max_rad_s: 30.0,
            n_u: 14,
        }),
        path_window_s: Some((0.0, 20.0)),
        ..Default::default()
    };
    (p, o)
}

fn assert_mc_identical(a: &McResult, b: &McResult) {
    let pairs: [(&str, &Vec<f64>, &Vec<f64>); 12] = [
        ("t_s", &a.t_s, &b.t_s),
        ("mean_q", &a.mean_displacement_rad, &b.mean_displacement_rad),
        ("std_q", &a.std_displacement_rad, &b.std_displacement_rad),
        ("mean_u", &a.mean_relative_velocity_rad_s, &b.mean_relative_velocity_rad_s),
        ("std_u", &a.std_relative_velocity_rad_s, &b.std_relative_velocity_rad_s),
        ("stuck_fraction", &a.stuck_fraction, &b.stuck_fraction),
        ("snap_q", &a.snapshot_displacement_rad, &b.snapshot_displacement_rad),
        ("snap_u", &a.snapshot_relative_velocity_rad_s, &b.snapshot_relative_velocity_rad_s),
        ("pdf_slip", &a.pdf_slip, &b.pdf_slip),
        ("pdf_stick", &a.pdf_stick, &b.pdf_stick),
        ("path_q", &a.path_displacement_rad, &b.path_displacement_rad),
        ("path_u", &a.path_relative_velocity_rad_s, &b.path_relative_velocity_rad_s),
    ];
    for (name, x, y) in pairs {
        assert!(!x.is_empty(), "{name} empty");
        assert_eq!(bits(x), bits(y), "{name} differs");
    }
    assert_eq!(a.snapshot_stuck, b.snapshot_stuck);
    assert_eq!(a.events, b.events);
    assert_eq!(bits(&a.events.time_s), bits(&b.events.time_s));
    assert_eq!(bits(&a.events.displacement_rad), bits(&b.events.displacement_rad));
}

#[test]
fn monte_carlo_is_deterministic_across_thread_counts() {
    let (p, o) = small_mc(42, 70); // two chunks of 64 + 6, partial last lane block
    let pool1 = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let pool2 = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    let r1 = pool1.install(|| run_mc(&p, &o));
    let r2 = pool2.install(|| run_mc(&p, &o));
    let r2b = pool2.install(|| run_mc(&p, &o));
    assert_mc_identical(&r1, &r2);
    assert_mc_identical(&r2, &r2b);
    println!(
        "MC 70 samples x 20 s: 1 and 2 threads bit-identical ({} records, {} events)",
        r1.t_s.len(),
        r1.events.len()
    );
    assert!(r1.events.len() > 70, "samples stick-slip");

    // a different seed gives different paths
    let (_, o3) = small_mc(43, 70);
    let r3 = pool2.install(|| run_mc(&p, &o3));
    let n_diff =
        r1.mean_relative_velocity_rad_s.iter().zip(&r3.mean_relative_velocity_rad_s).filter(|(a, b)| a != b).count();
    println!("seed 42 vs 43: mean u differs at {n_diff} of {} records", r1.t_s.len());
    assert!(n_diff > r1.t_s.len() / 2);
    assert_ne!(bits(&r1.path_relative_velocity_rad_s), bits(&r3.path_relative_velocity_rad_s));
    // and so do two samples of one seed
    let np = r1.path_t_s.len();
    assert_ne!(bits(&r1.path_relative_velocity_rad_s[..np]), bits(&r1.path_relative_velocity_rad_s[np..2 * np]));
}

#[test]
fn monte_carlo_sample_equals_simulate() {
    let (p, o) = small_mc(11, 20);
    let mc = run_mc(&p, &o);
    let np = mc.path_t_s.len();
    assert_eq!(mc.path_relative_velocity_rad_s.len(), 20 * np);
    for k in [1usize, 5] {
        let tr = simulate(&p, 11, &SimOptions { record_every: k, ..Default::default() }).unwrap();
        if k == o.record_every {
            assert_eq!(np, tr.t_s.len());
            assert_eq!(bits(&mc.path_t_s), bits(&tr.t_s));
            assert_eq!(
                bits(&mc.path_relative_velocity_rad_s[..np]),
                bits(&tr.bit_relative_velocity_rad_s),
                "sample 0 u"
            );
            assert_eq!(bits(&mc.path_displacement_rad[..np]), bits(&tr.bit_displacement_rad), "sample 0 q");
            // sample 0's events
            let mut ev = mc.events.clone();
            let keep: Vec<bool> = ev.sample.iter().map(|&s| s == 0).collect();
            let f = |v: &mut Vec<f64>| *v = v.iter().zip(&keep).filter(|(_, &k)| k).map(|(x, _)| *x).collect();
            f(&mut ev.time_s);
            f(&mut ev.displacement_rad);
            let ent: Vec<bool> = ev.entering.iter().zip(&keep).filter(|(_, &k)| k).map(|(x, _)| *x).collect();
            assert_eq!(bits(&ev.time_s), bits(&tr.events.time_s));
            assert_eq!(bits(&ev.displacement_rad), bits(&tr.events.displacement_rad));
            assert_eq!(ent, tr.events.entering);
        } else {
            // the record_every = 1 path, decimated, is the same path
            let dec: Vec<f64> = tr.bit_relative_velocity_rad_s.iter().step_by(o.record_every).cloned().collect();
            assert_eq!(bits(&mc.path_relative_velocity_rad_s[..np]), bits(&dec));
        }
    }
    // a sample deep in a lane block (sample 17: not in the first block of
    // 8 or 16 lanes) equals a one-lane block of that sample
    let it = Integrator::new(&p).unwrap();
    let mut b = Block::<1>::from_rest(&it, 11, 17);
    let mut u = vec![];
    for i in 0..=p.n_steps() {
        let out = b.advance(&it);
        if i % o.record_every == 0 {
            u.push(out.u[0]);
        }
    }
    assert_eq!(bits(&mc.path_relative_velocity_rad_s[17 * np..18 * np]), bits(&u), "sample 17");
    println!("MC samples 0 and 17 equal simulate / Block<1> bit for bit over {np} records");
}

// ---------------------------------------------------------------------------
// 9. bad input
// ---------------------------------------------------------------------------

fn expect_invalid(name: &str, p: &Params, field: &str) {
    let r = std::panic::catch_unwind(|| simulate(p, 0, &SimOptions::default()));
    let r = r.unwrap_or_else(|_| panic!("{name}: panicked instead of returning an error"));
    match r {
        Err(ref e @ Error::InvalidParameter { field: ref f, .. }) => {
            assert_eq!(f, field, "{name}: wrong field");
            let msg = e.to_string();
            assert!(msg.contains(field), "{name}: message '{msg}' does not name {field}");
        }
        other => panic!("{name}: expected InvalidParameter({field}), got {other:?}"),
    }
    // every entry point refuses it too
    assert!(Integrator::new(p).is_err(), "{name}: Integrator::new accepted it");
    let mc = monte_carlo(
        p,
        &McOptions { n_samples: 1, ..Default::default() },
        &AtomicUsize::new(0),
        &AtomicBool::new(false),
    );
    assert!(matches!(mc, Err(Error::InvalidParameter { .. })), "{name}: monte_carlo accepted it");
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    type Edit = Box<dyn Fn(&mut Params)>;
    let s0 = "string.sections[0].";
    let s1 = "string.sections[1].";
    let mut cases: Vec<(String, Edit, String)> = vec![];
    let mut add = |name: &str, e: Edit, field: &str| cases.push((name.to_string(), e, field.to_string()));
    for v in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        add(&format!("length {v}"), Box::new(move |p| p.string.sections[0].length_m = v), &format!("{s0}length_m"));
        add(
            &format!("outer diameter {v}"),
            Box::new(move |p| p.string.sections[1].outer_diameter_m = v),
            &format!("{s1}outer_diameter_m"),
        );
        add(
            &format!("density {v}"),
            Box::new(move |p| p.string.sections[0].density_kg_m3 = v),
            &format!("{s0}density_kg_m3"),
        );
        add(
            &format!("shear modulus {v}"),
            Box::new(move |p| p.string.sections[1].shear_modulus_pa = v),
            &format!("{s1}shear_modulus_pa"),
        );
        add(&format!("bit radius {v}"), Box::new(move |p| p.bit.bit_radius_m = v), "bit.bit_radius_m");
        add(&format!("stick band {v}"), Box::new(move |p| p.bit.stick_band_rad_s = v), "bit.stick_band_rad_s");
        add(&format!("dt {v}"), Box::new(move |p| p.dt_s = v), "dt_s");
        add(&format!("duration {v}"), Box::new(move |p| p.duration_s = v), "duration_s");
    }
    for v in [-1.0, f64::NAN, f64::NEG_INFINITY] {
        add(&format!("tip inertia {v}"), Box::new(move |p| p.string.tip_inertia_kg_m2 = v), "string.tip_inertia_kg_m2");
        add(&format!("ripple {v}"), Box::new(move |p| p.bit.cutting_ripple_nm = v), "bit.cutting_ripple_nm");
        add(&format!("cutters {v}"), Box::new(move |p| p.bit.n_cutters = v), "bit.n_cutters");
        add(&format!("wob {v}"), Box::new(move |p| p.bit.wob_n = v), "bit.wob_n");
        add(&format!("mu1 {v}"), Box::new(move |p| p.bit.mu_static = v), "bit.mu_static");
        add(&format!("mu_sb {v}"), Box::new(move |p| p.bit.mu_sb = v), "bit.mu_sb");
        add(&format!("mu_cb {v}"), Box::new(move |p| p.bit.mu_cb = v), "bit.mu_cb");
        add(&format!("gamma {v}"), Box::new(move |p| p.bit.gamma_b_s_per_rad = v), "bit.gamma_b_s_per_rad");
        add(&format!("noise {v}"), Box::new(move |p| p.bit.noise_intensity = v), "bit.noise_intensity");
        add(&format!("rock speed {v}"), Box::new(move |p| p.rock_speed_rad_s = v), "rock_speed_rad_s");
        add(&format!("alpha {v}"), Box::new(move |p| p.alpha_per_s = v), "alpha_per_s");
        add(&format!("beta {v}"), Box::new(move |p| p.beta_s = v), "beta_s");
    }
    for v in [f64::NAN, f64::INFINITY] {
        add(&format!("cutting torque {v}"), Box::new(move |p| p.bit.cutting_torque_nm = v), "bit.cutting_torque_nm");
    }
    add("noise -1e-300", Box::new(|p| p.bit.noise_intensity = -1e-300), "bit.noise_intensity");
    add("inner = outer", Box::new(|p| p.string.sections[0].inner_diameter_m = 0.127), &format!("{s0}inner_diameter_m"));
    add("inner > outer", Box::new(|p| p.string.sections[1].inner_diameter_m = 0.3), &format!("{s1}inner_diameter_m"));
    add("inner < 0", Box::new(|p| p.string.sections[0].inner_diameter_m = -0.01), &format!("{s0}inner_diameter_m"));
    add("inner NaN", Box::new(|p| p.string.sections[0].inner_diameter_m = f64::NAN), &format!("{s0}inner_diameter_m"));
    add("zero elements", Box::new(|p| p.string.sections[1].n_elements = 0), &format!("{s1}n_elements"));
    add("no sections", Box::new(|p| p.string.sections.clear()), "string.sections");
    add(
        "too many steps",
        Box::new(|p| {
            p.dt_s = 1e-6;
            p.duration_s = 1e4;
        }),
        "duration_s",
    );
    for (name, e, field) in &cases {
        let mut p = Params::paper();
        e(&mut p);
        expect_invalid(name, &p, field);
    }
    println!("{} invalid parameter sets rejected with the right field", cases.len());

    // the geometry checks also guard the modal analysis
    let mut s = DrillString::paper();
    s.sections[0].length_m = f64::NAN;
    assert!(matches!(s.modes_clamped(), Err(Error::InvalidParameter { .. })));
    let mut p = Params::paper();
    p.string = s;
    assert!(matches!(p.stability_limit(), Err(Error::InvalidParameter { .. })));
    assert!(StickLaw::from_name("coulomb").is_none());
    assert_eq!(StickLaw::from_name("karnopp").unwrap(), StickLaw::Karnopp);

    // unstable time step: just above, and exactly at, the limit
    let p0 = Params::paper();
    let (limit, wmax) = p0.stability_limit().unwrap();
    let modes = p0.string.modes_clamped().unwrap();
    let dense = *modes.omega_rad_s.last().unwrap();
    assert!((wmax / dense - 1.0).abs() < 1e-12, "bisection {wmax} vs dense {dense}");
    assert_eq!(limit, 2.0 / wmax);
    println!("paper string: omega_max = {wmax:.6} rad/s, dt limit = {limit:.6e} s");
    for dt in [limit * (1.0 + 1e-9), limit, 2.0 * limit] {
        let mut p = Params::paper();
        p.dt_s = dt;
        match simulate(&p, 0, &SimOptions::default()) {
            Err(ref e @ Error::UnstableTimeStep { dt_s, limit_s, omega_max_rad_s }) => {
                assert_eq!(dt_s, dt);
                assert_eq!(limit_s, limit);
                assert_eq!(omega_max_rad_s, wmax);
                let msg = e.to_string();
                let states_limit = msg.contains(&format!("{limit}")) || msg.contains(&format!("{limit:.6e}"));
                assert!(states_limit && msg.contains("dt_s"), "message '{msg}' must state the limit {limit}");
            }
            other => panic!("dt = {dt}: expected UnstableTimeStep, got {other:?}"),
        }
    }
    // just below the limit is accepted and stays bounded (undamped, no friction)
    let mut p = Params::paper();
    p.dt_s = limit * 0.999;
    p.duration_s = 10.0;
    p.alpha_per_s = 0.0;
    p.beta_s = 0.0;
    p.bit.wob_n = 0.0;
    p.bit.noise_intensity = 0.0;
    let tr = simulate(&p, 0, &SimOptions::default()).unwrap();
    let qmax = tr.bit_displacement_rad.iter().cloned().fold(0.0, f64::max);
    assert!(qmax < 3.0 * 6.0e3 * p.string.compliance_rad_per_nm(), "dt just below the limit: bit twist {qmax}");

    // options
    let p = Params::paper();
    let bad_sim = [
        (SimOptions { record_every: 0, ..Default::default() }, "record_every"),
        (SimOptions { min_phase_s: f64::NAN, ..Default::default() }, "min_phase_s"),
        (SimOptions { min_phase_s: -1.0, ..Default::default() }, "min_phase_s"),
        (SimOptions { paper_stick_band_rad_s: 0.0, ..Default::default() }, "paper_stick_band_rad_s"),
        (SimOptions { paper_stick_band_rad_s: f64::NAN, ..Default::default() }, "paper_stick_band_rad_s"),
    ];
    for (o, field) in bad_sim {
        match simulate(&p, 0, &o) {
            Err(ref e @ Error::InvalidParameter { field: ref f, .. }) => {
                assert_eq!(f, field);
                assert!(e.to_string().contains(field));
            }
            other => panic!("{field}: got {other:?}"),
        }
    }
    let mut short = Params::paper();
    short.duration_s = 1.0;
    let grid = PdfGrid { q_min_rad: 0.0, q_max_rad: 1.0, n_q: 4, u_min_rad_s: 0.0, u_max_rad_s: 1.0, n_u: 4 };
    let bad_mc: Vec<(McOptions, &str)> = vec![
        (McOptions { n_samples: 0, ..Default::default() }, "n_samples"),
        (McOptions { record_every: 0, ..Default::default() }, "record_every"),
        (McOptions { min_phase_s: f64::NAN, ..Default::default() }, "min_phase_s"),
        (McOptions { snapshot_times_s: vec![0.5, f64::NAN], ..Default::default() }, "snapshot_times_s[1]"),
        (McOptions { snapshot_times_s: vec![-0.5], ..Default::default() }, "snapshot_times_s[0]"),
        (McOptions { snapshot_times_s: vec![0.5, 0.5], ..Default::default() }, "snapshot_times_s[1]"),
        (McOptions { snapshot_times_s: vec![2.0], ..Default::default() }, "snapshot_times_s[0]"),
        (
            McOptions { pdf_grid: Some(PdfGrid { q_max_rad: f64::NAN, ..grid.clone() }), ..Default::default() },
            "pdf_grid.q_max_rad",
        ),
        (
            McOptions { pdf_grid: Some(PdfGrid { u_max_rad_s: -1.0, ..grid.clone() }), ..Default::default() },
            "pdf_grid.u_max_rad_s",
        ),
        (McOptions { pdf_grid: Some(PdfGrid { n_q: 0, ..grid.clone() }), ..Default::default() }, "pdf_grid.n_q"),
        (McOptions { path_window_s: Some((0.5, 0.2)), ..Default::default() }, "path_window_s[1]"),
        (McOptions { path_window_s: Some((f64::NAN, 0.2)), ..Default::default() }, "path_window_s[0]"),
    ];
    for (mut o, field) in bad_mc {
        o.n_samples = if field == "n_samples" { 0 } else { 8 };
        let r = std::panic::catch_unwind(|| monte_carlo(&short, &o, &AtomicUsize::new(0), &AtomicBool::new(false)))
            .unwrap_or_else(|_| panic!("{field}: monte_carlo panicked"));
        match r {
            Err(ref e @ Error::InvalidParameter { field: ref f, .. }) => {
                assert_eq!(f, field);
                assert!(e.to_string().contains(field));
            }
            other => panic!("{field}: got {:?}", other.map(|_| ())),
        }
    }
    // cancellation is reported as such
    let cancel = AtomicBool::new(true);
    let r = monte_carlo(&short, &McOptions { n_samples: 8, ..Default::default() }, &AtomicUsize::new(0), &cancel);
    assert!(matches!(r, Err(Error::Cancelled)));
}

// ---------------------------------------------------------------------------
// 10. Monte Carlo statistics sanity
// ---------------------------------------------------------------------------

#[test]
fn monte_carlo_statistics_without_noise_are_the_deterministic_path() {
    for law in [StickLaw::Paper, StickLaw::Karnopp] {
        let (mut p, mut o) = small_mc(5, 70);
        p.bit.noise_intensity = 0.0;
        p.bit.stick_law = law;
        o.path_window_s = None;
        let mc = run_mc(&p, &o);
        let tr = simulate(&p, 5, &SimOptions { record_every: o.record_every, ..Default::default() }).unwrap();
        assert_eq!(mc.t_s.len(), tr.t_s.len());
        let max_std_q = mc.std_displacement_rad.iter().cloned().fold(0.0, f64::max);
        let max_std_u = mc.std_relative_velocity_rad_s.iter().cloned().fold(0.0, f64::max);
        let max_mean_err_q = mc
            .mean_displacement_rad
            .iter()
            .zip(&tr.bit_displacement_rad)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let max_mean_err_u = mc
            .mean_relative_velocity_rad_s
            .iter()
            .zip(&tr.bit_relative_velocity_rad_s)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let n_nonzero =
            mc.std_displacement_rad.iter().chain(&mc.std_relative_velocity_rad_s).filter(|&&s| s != 0.0).count();
        println!(
            "{law:?}, S = 0, 70 samples: max std q {max_std_q:.3e} rad, max std u {max_std_u:.3e} rad/s ({n_nonzero} of {} std values not exactly 0); \
             max |mean - path| q {max_mean_err_q:.3e}, u {max_mean_err_u:.3e}",
            2 * mc.t_s.len()
        );
        // stuck fraction is all-or-nothing and follows the path's indicator
        for (f, s) in mc.stuck_fraction.iter().zip(&tr.stuck) {
            assert_eq!(*f, if *s { 1.0 } else { 0.0 });
        }
        assert!(max_mean_err_q <= 1e-13 * 40.0 && max_mean_err_u <= 1e-13 * 30.0, "the mean is the deterministic path");
        // identical samples: the standard deviation is exactly 0 (a one-pass
        // sum-of-squares variance gave ~3 sqrt(eps)|mean| here, 1.5e-6 rad)
        assert_eq!(max_std_q, 0.0, "identical samples, std of q must be 0");
        assert_eq!(max_std_u, 0.0, "identical samples, std of u must be 0");
    }
}

// ---------------------------------------------------------------------------
// 11. white-noise intensity: linear response at 35 rad/s
// ---------------------------------------------------------------------------

/// Response of the bit of the discrete scheme (built here from the public
/// matrices, independently of the integrator) to a unit bit torque applied
/// over one step from rest: returns (bit velocity v_{m+1/2}, bit displacement
/// q_{m+1}) for m = 0..n after the pulse. `start`: the pulse is at step 0 and
/// also enters the special start v_{-1/2} = qdot_0 - dt/2 M^{-1}(T_0 e_bit ...).
fn impulse_response(it: &Integrator, n: usize, start: bool) -> (Vec<f64>, Vec<f64>) {
    let (m, k, c) = (it.mass(), it.stiffness(), it.damping());
    let dt = it.dt;
    let nd = it.n;
    let a = m.combine(1.0, c, 0.5 * dt);
    let b = m.combine(1.0, c, -0.5 * dt);
    let mut e = vec![0.0; nd];
    e[nd - 1] = 1.0;
    let mut v: Vec<f64> = if start { m.solve(&e).iter().map(|x| -0.5 * dt * x).collect() } else { vec![0.0; nd] };
    let mut q = vec![0.0; nd];
    let (mut hv, mut hq) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for step in 0..n {
        let bv = b.mul_vec(&v);
        let kq = k.mul_vec(&q);
        let mut rhs: Vec<f64> = bv.iter().zip(&kq).map(|(x, y)| x - dt * y).collect();
        if step == 0 {
            rhs[nd - 1] += dt;
        }
        v = a.solve(&rhs);
        for j in 0..nd {
            q[j] += dt * v[j];
        }
        hv.push(v[nd - 1]);
        hq.push(q[nd - 1]);
    }
    (hv, hq)
}

#[test]
fn noise_intensity_gives_the_linear_response_variance() {
    // At 35 rad/s the bit always slides with u ~ 35 rad/s, where the kinetic
    // friction is constant (exp(-gamma u) ~ 2e-14): the system is linear and
    // the spread across samples is the linear response to the white torque
    // xi_i = sqrt(2 pi S / dt) U_i: var u_i = (2 pi S/dt) sum_{m<i} h_m^2.
    let mut prev_pred = None;
    for dt in [0.002, 0.001] {
        let mut p = Params::paper();
        p.rock_speed_rad_s = 35.0;
        p.dt_s = dt;
        p.duration_s = 12.0;
        let o = McOptions { n_samples: 1024, seed: 21, record_every: 10, ..Default::default() };
        let mc = run_mc(&p, &o);
        let it = Integrator::new(&p).unwrap();
        let n_steps = p.n_steps();
        let (hv0, hq0) = impulse_response(&it, n_steps, true);
        let (hv, hq) = impulse_response(&it, n_steps, false);
        let sigma2 = 2.0 * PI * p.bit.noise_intensity / dt;
        // cv[i] = sum of the squared responses at v_{i-1/2} (and q_i) to the
        // pulses of steps 0..i-1: step 0 through the start, the others plain
        let mut cv = vec![0.0; n_steps + 1];
        let mut cq = vec![0.0; n_steps + 1];
        let (mut sv, mut sq) = (0.0, 0.0);
        for i in 1..=n_steps {
            cv[i] = sv + hv0[i - 1] * hv0[i - 1];
            cq[i] = sq + hq0[i - 1] * hq0[i - 1];
            sv += hv[i - 1] * hv[i - 1];
            sq += hq[i - 1] * hq[i - 1];
        }
        let (mut rv, mut rq, mut cnt) = (0.0, 0.0, 0.0);
        for (r, &t) in mc.t_s.iter().enumerate() {
            if t < 1.0 {
                continue;
            }
            let i = r * o.record_every;
            // u_i reads v_{i-1/2} (noise of steps 0..i-1); q_i likewise
            rv += mc.std_relative_velocity_rad_s[r].powi(2) / (sigma2 * cv[i]);
            rq += mc.std_displacement_rad[r].powi(2) / (sigma2 * cq[i]);
            cnt += 1.0;
        }
        let (rv, rq) = (rv / cnt, rq / cnt);
        let i_end = n_steps;
        let pred = ((sigma2 * cv[i_end]).sqrt(), (sigma2 * cq[i_end]).sqrt());
        println!(
            "dt = {dt}: S = {}: predicted std at 12 s: u {:.5} rad/s, q {:.5} rad; MC(1024) var / predicted var over 1-12 s: u {rv:.4}, q {rq:.4}",
            p.bit.noise_intensity, pred.0, pred.1
        );
        assert!((rv - 1.0).abs() < 0.1, "dt = {dt}: velocity variance ratio {rv}");
        assert!((rq - 1.0).abs() < 0.1, "dt = {dt}: displacement variance ratio {rq}");
        // white noise: the response spread does not depend on the time step
        if let Some((pu, pq)) = prev_pred {
            println!("predicted std, dt 0.002 vs 0.001: u {:.3e}, q {:.3e} relative", rel(pu, pred.0), rel(pq, pred.1));
            assert!(rel(pu, pred.0) < 0.02 && rel(pq, pred.1) < 0.02);
        }
        prev_pred = Some(pred);
    }
}

// ---------------------------------------------------------------------------
// Regression: the Monte Carlo standard deviation was formed by the one-pass
// formula (sum x^2 - (sum x)^2/n)/(n-1), which cancels catastrophically when
// the spread is small against the mean (identical samples got 1.5e-6 rad; a
// true spread of 2.6e-10 rad was reported as 3.2e-8 rad, 120x too large).
// Fixed in the library by Welford/Chan moments; this guards it.
// ---------------------------------------------------------------------------

#[test]
fn mc_std_of_a_small_spread_matches_two_pass() {
    // weak noise: a real but small spread of the paths
    let (mut p, o) = small_mc(5, 70);
    p.bit.noise_intensity = 1e-12;
    let mc = run_mc(&p, &o);
    let (n, np) = (o.n_samples, mc.path_t_s.len());
    let mut worst = (0.0f64, 0.0, 0.0, 0.0);
    for r in 1..np {
        let x: Vec<f64> = (0..n).map(|s| mc.path_displacement_rad[s * np + r]).collect();
        let m = x.iter().sum::<f64>() / n as f64;
        let sd = (x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1) as f64).sqrt();
        let e = rel(mc.std_displacement_rad[r], sd);
        if e > worst.0 {
            worst = (e, mc.t_s[r], mc.std_displacement_rad[r], sd);
        }
    }
    println!(
        "S = 1e-12: worst std q: MC {:.4e} rad vs two-pass {:.4e} rad at t = {} s (relative error {:.3e})",
        worst.2, worst.3, worst.1, worst.0
    );
    assert!(worst.0 < 1e-5, "MC std of q is off by {:.1}% at t = {}", 100.0 * worst.0, worst.1);
}

#[test]
fn monte_carlo_statistics_with_noise() {
    let (p, o) = small_mc(9, 70);
    let mc = run_mc(&p, &o);
    let n = o.n_samples;
    let np = mc.path_t_s.len();
    assert_eq!(np, mc.t_s.len());
    assert_eq!(mc.std_displacement_rad[0], 0.0, "all samples start at rest");
    assert_eq!(mc.std_relative_velocity_rad_s[0], 0.0);
    assert!(mc.std_displacement_rad[1..].iter().all(|&s| s > 0.0), "noise spreads the displacement");
    assert!(mc.std_relative_velocity_rad_s[1..].iter().all(|&s| s > 0.0), "noise spreads the velocity");
    // the statistics are those of the kept sample paths (two-pass reference)
    let mut worst = (0.0f64, 0.0f64);
    for r in 0..np {
        for (paths, mean, std, w) in [
            (&mc.path_displacement_rad, &mc.mean_displacement_rad, &mc.std_displacement_rad, &mut worst.0),
            (
                &mc.path_relative_velocity_rad_s,
                &mc.mean_relative_velocity_rad_s,
                &mc.std_relative_velocity_rad_s,
                &mut worst.1,
            ),
        ] {
            let x: Vec<f64> = (0..n).map(|s| paths[s * np + r]).collect();
            let m = x.iter().sum::<f64>() / n as f64;
            let sd = (x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1) as f64).sqrt();
            assert!((mean[r] - m).abs() <= 1e-12 * m.abs().max(1.0));
            if r > 0 {
                *w = w.max(rel(std[r], sd));
            }
        }
    }
    let i_end = np - 1;
    println!(
        "S = 15, 70 samples: at t = 20 s std q {:.4} rad, std u {:.4} rad/s; mean stuck fraction {:.3}; \
         max rel. diff of std vs two-pass: q {:.2e}, u {:.2e}",
        mc.std_displacement_rad[i_end],
        mc.std_relative_velocity_rad_s[i_end],
        mc.stuck_fraction.iter().sum::<f64>() / np as f64,
        worst.0,
        worst.1
    );
    assert!(worst.0 < 1e-6 && worst.1 < 1e-6, "MC std differs from the two-pass std of its own paths");
    // snapshots are the sample states at those times, and the densities of
    // eqs. 14-15 integrate to the share of (slipping / stuck) samples on the grid
    let g = o.pdf_grid.as_ref().unwrap();
    let dq = (g.q_max_rad - g.q_min_rad) / g.n_q as f64;
    let du = (g.u_max_rad_s - g.u_min_rad_s) / g.n_u as f64;
    let (mut max_stick, mut min_slip) = (0.0f64, 1.0f64);
    for s in 0..mc.snapshot_t_s.len() {
        let r = mc.path_t_s.iter().position(|&t| t == mc.snapshot_t_s[s]).expect("snapshot on a record time");
        let mut n_slip_in = 0usize;
        let mut n_stick_in = 0usize;
        for i in 0..n {
            let q = mc.snapshot_displacement_rad[s * n + i];
            let u = mc.snapshot_relative_velocity_rad_s[s * n + i];
            assert_eq!(q.to_bits(), mc.path_displacement_rad[i * np + r].to_bits());
            assert_eq!(u.to_bits(), mc.path_relative_velocity_rad_s[i * np + r].to_bits());
            let q_in = q >= g.q_min_rad && q < g.q_max_rad;
            let u_in = u >= g.u_min_rad_s && u < g.u_max_rad_s;
            if mc.snapshot_stuck[s * n + i] {
                n_stick_in += q_in as usize;
            } else {
                n_slip_in += (q_in && u_in) as usize;
            }
        }
        let slip: f64 = mc.pdf_slip[s * g.n_q * g.n_u..(s + 1) * g.n_q * g.n_u].iter().sum::<f64>() * dq * du;
        let stick: f64 = mc.pdf_stick[s * g.n_q..(s + 1) * g.n_q].iter().sum::<f64>() * dq;
        assert!((slip - n_slip_in as f64 / n as f64).abs() < 1e-12, "t = {}: slip mass {slip}", mc.snapshot_t_s[s]);
        assert!((stick - n_stick_in as f64 / n as f64).abs() < 1e-12, "t = {}: stick mass {stick}", mc.snapshot_t_s[s]);
        assert!(mc.pdf_slip.iter().chain(&mc.pdf_stick).all(|&d| d >= 0.0));
        max_stick = max_stick.max(stick);
        min_slip = min_slip.min(slip);
    }
    println!("{} snapshots: densities integrate to the sample shares; largest stick mass {max_stick:.3}, smallest slip mass {min_slip:.3}", mc.snapshot_t_s.len());
    assert!(max_stick > 0.2, "some snapshot must catch samples stuck");
}

// The stability limit needs only the largest eigenvalue of the tridiagonal
// pencil (K, M): Sturm bisection on the inertia of K − λM, O(n). It must agree
// with the dense eigen-solution, and work for meshes far beyond what a dense
// solve could take (20000 elements: a dense matrix would be 3.2 GB).
#[test]
fn stability_limit_by_bisection_matches_dense_and_scales() {
    for (n_pipe, tip) in [(20, 0.0), (290, 0.0), (290, 50.0)] {
        let mut s = DrillString::paper();
        s.sections[0].n_elements = n_pipe;
        s.tip_inertia_kg_m2 = tip;
        let dense = *s.modes_clamped().unwrap().omega_rad_s.last().unwrap();
        let fast = s.omega_max_clamped().unwrap();
        assert!((fast / dense - 1.0).abs() < 1e-12, "{n_pipe} pipe elements: {fast} vs {dense}");
    }
    let mut p = Params::paper();
    p.string.sections[0].n_elements = 19_990;
    p.string.sections[1].n_elements = 10;
    let (limit, wmax) = p.stability_limit().unwrap();
    // the pipe elements are now 5 cm long: the bound 2*sqrt(3)*c/l of the shortest element
    let c = (7.9e10f64 / 7850.0).sqrt();
    let bound = 2.0 * 3f64.sqrt() * c / (1000.0 / 19_990.0);
    assert!(wmax < bound && wmax > 0.5 * bound, "omega_max {wmax} vs element bound {bound}");
    assert_eq!(limit, 2.0 / wmax);
}
