//! The Monte Carlo with the drag bit (`bit_model = rgd`): each sample is the coupled path
//! `simulate_rgd` runs on its own noise stream, the statistics are those of the paper-law Monte
//! Carlo, and the result is bit-identical on 1 and 2 threads and whatever the shards.
//! `cargo test --release -p stickslip-core --test rgd_mc -- --nocapture` prints what it measured.

use std::sync::atomic::{AtomicBool, AtomicUsize};

use stickslip_core::kernel::{force_simd_on_this_thread, Simd};
use stickslip_core::montecarlo::{monte_carlo_chunks, monte_carlo_merge, n_chunks, Partial, CHUNK};
use stickslip_core::rgd::{simulate_rgd, Rgd};
use stickslip_core::*;

/// 6 rad/s on the paper string, hoisting at 10 mm/s: stick-slip from the bit law, with a
/// friction noise strong enough to set the samples apart.
fn params(duration_s: f64) -> Params {
    let mut p = Params { rock_speed_rad_s: 6.0, duration_s, ..Params::rgd() };
    p.bit.noise_intensity = 2.0e5;
    p
}

fn run(p: &Params, o: &McOptions) -> Result<McResult> {
    monte_carlo(p, o, &AtomicUsize::new(0), &AtomicBool::new(false))
}

fn same(a: &McResult, b: &McResult, what: &str) {
    let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.mean_displacement_rad), bits(&b.mean_displacement_rad), "{what}: mean q");
    assert_eq!(bits(&a.std_displacement_rad), bits(&b.std_displacement_rad), "{what}: std q");
    assert_eq!(bits(&a.mean_relative_velocity_rad_s), bits(&b.mean_relative_velocity_rad_s), "{what}: mean u");
    assert_eq!(bits(&a.std_relative_velocity_rad_s), bits(&b.std_relative_velocity_rad_s), "{what}: std u");
    assert_eq!(bits(&a.stuck_fraction), bits(&b.stuck_fraction), "{what}: stuck");
    assert_eq!(bits(&a.snapshot_displacement_rad), bits(&b.snapshot_displacement_rad), "{what}: snapshots");
    assert_eq!(a.snapshot_stuck, b.snapshot_stuck, "{what}: snapshots' stuck");
    assert_eq!(a.events, b.events, "{what}: events");
    assert_eq!(bits(&a.path_displacement_rad), bits(&b.path_displacement_rad), "{what}: paths");
    assert_eq!(bits(&a.pdf_slip), bits(&b.pdf_slip), "{what}: pdf");
    assert_eq!(a.axial, b.axial, "{what}: the axial statistics");
    assert_eq!(bits(&a.axial.rop_m_s), bits(&b.axial.rop_m_s), "{what}: ROP");
}

/// Every SIMD path this CPU runs (the lane kernel runs 16 lanes on the scalar and AVX-512 paths,
/// 8 on AVX2).
fn paths() -> Vec<Simd> {
    [Simd::Scalar, Simd::Avx2, Simd::Avx512].into_iter().filter(|s| s.supported()).collect()
}

/// The samples are stepped in lane blocks (`rgd::lanes::RgdBlock`), yet each sample is the scalar
/// coupled path `Rgd::advance` steps on its own stream, bit for bit: 20 samples span two blocks on
/// every path (8 or 16 lanes, the last block part full), on every SIMD path.
#[test]
fn each_sample_is_the_coupled_path_on_its_own_stream() {
    let p = Params { rock_speed_rad_s: 3.0, ..params(3.0) };
    let n = 20;
    let o = McOptions {
        n_samples: n,
        seed: 9,
        record_every: 10,
        path_window_s: Some((0.0, 3.0)),
        min_phase_s: p.dt_s, // every stick decision is an event, as in simulate
        ..McOptions::default()
    };
    let mut results = vec![];
    for path in paths() {
        force_simd_on_this_thread(Some(path));
        results.push((path, run(&p, &o).unwrap()));
        force_simd_on_this_thread(None);
    }
    let r = results[0].1.clone();
    for (path, other) in &results[1..] {
        same(&r, other, &format!("scalar against {path:?}"));
    }
    println!("the same bits on the paths {:?}", results.iter().map(|x| x.0).collect::<Vec<_>>());
    let np = r.path_t_s.len();
    // sample 0 is simulate_rgd(p, seed): its twist, its bit speed and its stick phases
    let tr = simulate_rgd(&p, o.seed, o.record_every).unwrap();
    assert_eq!(np, tr.t_s.len());
    assert_eq!(&r.path_displacement_rad[..np], &tr.bit_twist_rad[..]);
    assert_eq!(&r.path_relative_velocity_rad_s[..np], &tr.bit_speed_rad_s[..]);
    let starts: Vec<f64> = (0..r.events.len())
        .filter(|&e| r.events.sample[e] == 0 && r.events.entering[e])
        .map(|e| r.events.time_s[e])
        .collect();
    assert!(!starts.is_empty(), "the bit sticks at 3 rad/s");
    assert_eq!(starts, tr.stick_start_time_s, "sample 0's stick phases");
    // its axial side is simulate's summary of the whole run (every step recorded)
    let sm = simulate_rgd(&p, o.seed, 1).unwrap().summary(0.0, p.drag_bit.bit_radius_m);
    assert_eq!(r.axial.rop_m_s.len(), n);
    assert_eq!(r.axial.rop_m_s[0].to_bits(), sm.rop_m_s.to_bits(), "sample 0's ROP");
    assert_eq!(r.axial.mean_wob_n[0].to_bits(), sm.mean_wob_n.to_bits(), "sample 0's mean WOB");
    assert_eq!(r.axial.contact_loss_count[0], sm.contact_loss_count as u64, "sample 0's contact losses");
    // sample s draws from stream (seed, s): a scalar path set to that stream by hand
    for s in 1..n {
        let mut m = Rgd::new(&p, 0).unwrap();
        m.set_stream(o.seed, s as u64);
        let mut q = vec![];
        let (mut u0, mut u1, mut wob, mut contact, mut losses, mut off) = (0.0, 0.0, 0.0, true, 0u64, 0u64);
        for i in 0..=p.n_steps() {
            let qi = m.q()[m.torsion.n - 1];
            let st = m.advance().unwrap();
            if i % o.record_every == 0 {
                q.push(qi);
            }
            (u0, u1) = (if i == 0 { st.bit_depth_m } else { u0 }, st.bit_depth_m);
            wob += st.law.wob_n;
            losses += (contact && !st.law.contact) as u64;
            off += !st.law.contact as u64;
            contact = st.law.contact;
        }
        assert_eq!(&r.path_displacement_rad[s * np..(s + 1) * np], &q[..], "sample {s}");
        let steps = (p.n_steps() + 1) as f64;
        let rop = (u1 - u0) / (p.n_steps() as f64 * p.dt_s);
        assert_eq!(r.axial.rop_m_s[s].to_bits(), rop.to_bits(), "sample {s}'s ROP");
        assert_eq!(r.axial.mean_wob_n[s].to_bits(), (wob / steps).to_bits(), "sample {s}'s WOB");
        assert_eq!(r.axial.contact_loss_count[s], losses, "sample {s}'s contact losses");
        assert_eq!(r.axial.off_bottom_fraction[s], off as f64 / steps, "sample {s}'s share off bottom");
        assert_ne!(
            &r.path_displacement_rad[s * np..(s + 1) * np],
            &tr.bit_twist_rad[..],
            "sample {s} has its own noise"
        );
    }
    // the statistics are those of the kept paths (mean and sample std at every record)
    for rec in (0..np).step_by(17) {
        let x: Vec<f64> = (0..n).map(|s| r.path_relative_velocity_rad_s[s * np + rec]).collect();
        let mean = x.iter().sum::<f64>() / n as f64;
        let sd = (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
        assert!((r.mean_relative_velocity_rad_s[rec] - mean).abs() <= 1e-12 * (1.0 + mean.abs()), "mean at {rec}");
        assert!((r.std_relative_velocity_rad_s[rec] - sd).abs() <= 1e-9 * (1.0 + sd), "std at {rec}");
    }
    let stuck_share = r.stuck_fraction.iter().sum::<f64>() / r.stuck_fraction.len() as f64;
    let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
    println!(
        "{n} samples at 3 rad/s, 3 s: mean stuck share {stuck_share:.3}, {} stick events; mean ROP {:.3e} m/s, \
         mean WOB {:.1} kN, contact losses {}",
        r.events.len(),
        mean(&r.axial.rop_m_s),
        mean(&r.axial.mean_wob_n) / 1e3,
        r.axial.contact_loss_count.iter().sum::<u64>()
    );
    assert!(r.axial.rop_m_s.iter().all(|&v| v > 0.0 && v < 0.1), "the bit drills: {:?}", r.axial.rop_m_s);
    assert!(stuck_share > 0.0);
}

#[test]
fn threads_and_shards_give_the_same_bits() {
    let p = params(0.6);
    let n = 2 * CHUNK + 7; // 3 chunks, the last one short
    let o = McOptions {
        n_samples: n,
        seed: 3,
        record_every: 5,
        snapshot_times_s: vec![0.2, 0.5],
        pdf_grid: Some(PdfGrid {
            q_min_rad: -2.0,
            q_max_rad: 2.0,
            n_q: 8,
            u_min_rad_s: 0.0,
            u_max_rad_s: 20.0,
            n_u: 8,
        }),
        path_window_s: Some((0.4, 0.5)),
        min_phase_s: 0.01,
        ..McOptions::default()
    };
    assert_eq!(n_chunks(&o), 3);
    let on = |threads: usize| {
        rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| run(&p, &o).unwrap())
    };
    let one = on(1);
    assert!(one.std_relative_velocity_rad_s.last().unwrap() > &0.0, "the samples differ");
    same(&one, &on(2), "1 against 2 threads");
    let (done, never) = (AtomicUsize::new(0), AtomicBool::new(false));
    for split in [vec![(0, 1), (1, 3)], vec![(0, 2), (2, 3)], vec![(2, 3), (0, 1), (1, 2)]] {
        let mut parts: Vec<Partial> = vec![];
        for r in &split {
            for part in monte_carlo_chunks(&p, &o, *r, &done, &never).unwrap() {
                // through the portable bytes, as shards travel
                parts.push(Partial::from_bytes(&part.to_bytes().unwrap()).unwrap());
            }
        }
        same(&one, &monte_carlo_merge(&p, &o, parts).unwrap(), &format!("shards {split:?}"));
    }
    // a paper-law partial does not merge into a drag-bit run (the fingerprint differs)
    let paper = Params { bit_model: BitModel::Paper, ..p.clone() };
    let pr = run(&paper, &McOptions { n_samples: 3, ..o.clone() }).unwrap();
    assert!(pr.axial.rop_m_s.is_empty() && pr.axial.contact_loss_count.is_empty(), "the paper law has no axial side");
    let mut parts = monte_carlo_chunks(&p, &o, (0, 2), &done, &never).unwrap();
    parts.extend(monte_carlo_chunks(&paper, &o, (2, 3), &done, &never).unwrap());
    assert!(monte_carlo_merge(&p, &o, parts).is_err());
}

#[test]
fn without_noise_every_sample_is_the_same_path() {
    let mut p = params(1.0);
    p.bit.noise_intensity = 0.0;
    let o = McOptions { n_samples: 3, record_every: 20, ..McOptions::default() };
    let r = run(&p, &o).unwrap();
    let tr = simulate_rgd(&p, 0, 20).unwrap();
    assert_eq!(r.mean_relative_velocity_rad_s, tr.bit_speed_rad_s);
    assert!(r.std_relative_velocity_rad_s.iter().chain(&r.std_displacement_rad).all(|&s| s == 0.0));
}

#[test]
fn bad_input_and_cancel() {
    let p = params(0.5);
    let err = |p: &Params, o: &McOptions| match run(p, o) {
        Err(Error::InvalidParameter { field, .. }) => field,
        other => panic!("expected an invalid parameter, got {other:?}"),
    };
    assert_eq!(err(&p, &McOptions { n_samples: 0, ..McOptions::default() }), "n_samples");
    let mut bad = p.clone();
    bad.drag_bit.history_points = 1;
    assert_eq!(err(&bad, &McOptions { n_samples: 2, ..McOptions::default() }), "drag_bit.history_points");
    // the delay buffer's bound: 8 (N + 2) bytes per lane, N at most 2^20 (8 MiB), named in the error
    bad.drag_bit.history_points = stickslip_core::rgd::MAX_HISTORY_POINTS + 1;
    match run(&bad, &McOptions { n_samples: 2, ..McOptions::default() }) {
        Err(e @ Error::InvalidParameter { .. }) => {
            let text = e.to_string();
            println!("{text}");
            assert!(text.contains("drag_bit.history_points") && text.contains("1048576"), "{text}");
        }
        other => panic!("expected an invalid parameter, got {other:?}"),
    }
    bad.drag_bit.history_points = stickslip_core::rgd::MAX_HISTORY_POINTS;
    assert_eq!(bad.drag_bit.history_bytes(), 8 * (1 << 20) + 16);
    let mut bad = p.clone();
    bad.axial.beta_s = -1.0;
    assert_eq!(err(&bad, &McOptions { n_samples: 2, ..McOptions::default() }), "axial.beta_s");
    let bad = Params { dt_s: 3e-3, ..p.clone() };
    assert!(matches!(
        run(&bad, &McOptions { n_samples: 2, ..McOptions::default() }),
        Err(Error::UnstableTimeStep { .. })
    ));
    let o = McOptions { n_samples: 2, min_phase_s: 1.0, ..McOptions::default() };
    assert_eq!(err(&p, &o), "min_phase_s");
    // a set cancel flag stops the run at its first check
    let done = AtomicUsize::new(0);
    let r =
        monte_carlo(&params(30.0), &McOptions { n_samples: 64, ..McOptions::default() }, &done, &AtomicBool::new(true));
    assert_eq!(r.unwrap_err(), Error::Cancelled);
    assert_eq!(done.into_inner(), 0);
}
