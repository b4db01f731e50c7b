//! Bit-identity of split runs and of the SIMD paths: a Monte Carlo run in
//! shards (any split, nodes merged in any order, through their bytes) equals
//! the local run, and every SIMD path this CPU has gives the same bits.

use std::sync::atomic::{AtomicBool, AtomicUsize};

use stickslip_core::env::*;
use stickslip_core::kernel::{force_simd_on_this_thread, Simd};
use stickslip_core::montecarlo::{monte_carlo_chunks, monte_carlo_merge, n_chunks, Partial, CHUNK};
use stickslip_core::*;

fn params(duration_s: f64) -> Params {
    Params { duration_s, ..Params::paper() }
}

/// Snapshots at 1/3 and 5/6 of the run, kept paths over its second half.
fn options(n_samples: usize, duration_s: f64) -> McOptions {
    McOptions {
        n_samples,
        seed: 2016,
        snapshot_times_s: vec![0.002 * (duration_s / 0.006).round(), 0.002 * (duration_s * 5.0 / 0.012).round()],
        pdf_grid: Some(PdfGrid {
            q_min_rad: -5.0,
            q_max_rad: 40.0,
            n_q: 30,
            u_min_rad_s: -5.0,
            u_max_rad_s: 25.0,
            n_u: 20,
        }),
        path_window_s: Some((duration_s / 2.0, duration_s)),
        ..McOptions::default()
    }
}

fn run_split(p: &Params, o: &McOptions, shards: &[(usize, usize)]) -> McResult {
    let (done, never) = (AtomicUsize::new(0), AtomicBool::new(false));
    let mut bytes: Vec<Vec<u8>> = vec![];
    for &r in shards {
        for part in monte_carlo_chunks(p, o, r, &done, &never).unwrap() {
            bytes.push(part.to_bytes().unwrap());
        }
    }
    bytes.reverse(); // the order the nodes arrive in does not matter
    let parts = bytes.iter().map(|b| Partial::from_bytes(b).unwrap()).collect();
    monte_carlo_merge(p, o, parts).unwrap()
}

#[test]
fn a_monte_carlo_in_shards_equals_the_local_run_bit_for_bit() {
    let p = params(3.0);
    let o = options(7 * CHUNK - 10, 3.0); // 7 chunks, the last one short
    assert_eq!(n_chunks(&o), 7);
    let local = monte_carlo(&p, &o, &AtomicUsize::new(0), &AtomicBool::new(false)).unwrap();
    let want = format!("{local:?}"); // Debug prints every f64 exactly (shortest round trip)
    assert!(!local.events.is_empty() && !local.path_t_s.is_empty() && local.pdf_slip.iter().any(|&x| x > 0.0));
    for shards in [
        vec![(0, 7)],
        vec![(0, 3), (3, 7)],
        vec![(0, 2), (2, 5), (5, 7)],
        (0..7).map(|c| (c, c + 1)).collect(),
        vec![(0, 6), (6, 7)],
    ] {
        let got = run_split(&p, &o, &shards);
        assert!(format!("{got:?}") == want, "the split {shards:?} differs from the local run");
    }
}

#[test]
fn merging_refuses_missing_repeated_and_foreign_nodes() {
    let p = params(1.0);
    let o = options(3 * CHUNK, 1.0);
    let (done, never) = (AtomicUsize::new(0), AtomicBool::new(false));
    let a = monte_carlo_chunks(&p, &o, (0, 2), &done, &never).unwrap();
    let b = monte_carlo_chunks(&p, &o, (2, 3), &done, &never).unwrap();
    let err = |parts: Vec<Partial>| monte_carlo_merge(&p, &o, parts).unwrap_err().to_string();
    assert!(err(a.clone()).contains("chunk 2 (samples 128..192) is missing"), "{}", err(a.clone()));
    let mut twice = a.clone();
    twice.extend(b.clone());
    twice.extend(b.clone());
    assert!(err(twice).contains("repeats a node"));
    let other = McOptions { seed: 1, ..o.clone() };
    let foreign = monte_carlo_chunks(&p, &other, (2, 3), &done, &never).unwrap();
    let mut mixed = a.clone();
    mixed.extend(foreign);
    assert!(err(mixed).contains("fingerprint differs"));
    // overlapping nodes: chunk 0 alone beside the node holding chunks 0 and 1
    let c0 = monte_carlo_chunks(&p, &o, (0, 1), &done, &never).unwrap();
    let mut overlap = a.clone();
    overlap.extend(b.clone());
    overlap.extend(c0);
    assert!(err(overlap).contains("overlap"));
    assert!(monte_carlo_chunks(&p, &o, (2, 4), &done, &never).is_err());
    assert!(monte_carlo_chunks(&p, &o, (1, 1), &done, &never).is_err());
    // bytes that are not a partial, or truncated ones, are errors (never a panic)
    let good = a[0].to_bytes().unwrap();
    assert!(Partial::from_bytes(b"hello").is_err());
    for cut in [8, 16, good.len() / 2, good.len() - 1] {
        assert!(Partial::from_bytes(&good[..cut]).is_err());
    }
    let mut bad = good.clone();
    bad[40..48].copy_from_slice(&u64::MAX.to_le_bytes()); // an absurd length
    assert!(Partial::from_bytes(&bad).is_err());
    assert_eq!(Partial::from_bytes(&good).unwrap().to_bytes().unwrap(), good);
}

fn env_trajectory() -> String {
    let c = EnvConfig { surface_torque_noise_nm: 300.0, downhole_noise_rad_s: 0.2, ..EnvConfig::default() };
    let m = EnvModel::new(&c).unwrap();
    let mut batch = EnvBatch::new(&c, 3).unwrap();
    let specs: Vec<ResetSpec> = (0..3).map(|i| ResetSpec::new(10 + i, [-0.5, 0.5], m.friction())).collect();
    let mut log = format!("{:?}", batch.reset(&[0, 1, 2], &specs).unwrap());
    let mut out = vec![IntervalOut::default(); 3];
    for step in 0..30 {
        let acts: Vec<[f64; 2]> = (0..3).map(|i| [((step * 5 + i) % 9) as f64 / 4.5 - 1.0, 0.2]).collect();
        batch.step(&acts, &mut out).unwrap();
        log += &format!("{out:?}");
    }
    log
}

#[test]
fn every_simd_path_gives_the_same_bits() {
    let p = params(2.0);
    let o = options(CHUNK + 5, 2.0);
    let paths: Vec<Simd> = [Simd::Scalar, Simd::Avx2, Simd::Avx512].into_iter().filter(|s| s.supported()).collect();
    let mut runs = vec![];
    for &path in &paths {
        force_simd_on_this_thread(Some(path));
        let mc = monte_carlo(&p, &o, &AtomicUsize::new(0), &AtomicBool::new(false)).unwrap();
        let tr = simulate(&params(5.0), 3, &SimOptions::default()).unwrap();
        let karnopp = {
            let mut q = params(2.0);
            q.bit.stick_law = StickLaw::Karnopp;
            monte_carlo(&q, &options(20, 2.0), &AtomicUsize::new(0), &AtomicBool::new(false)).unwrap()
        };
        runs.push((path, format!("{mc:?}"), format!("{tr:?}"), format!("{karnopp:?}"), env_trajectory()));
    }
    force_simd_on_this_thread(None);
    eprintln!("SIMD paths compared: {:?}", paths);
    for r in &runs[1..] {
        assert!(r.1 == runs[0].1, "Monte Carlo: {:?} differs from {:?}", r.0, runs[0].0);
        assert!(r.2 == runs[0].2, "simulate: {:?} differs from {:?}", r.0, runs[0].0);
        assert!(r.3 == runs[0].3, "Karnopp Monte Carlo: {:?} differs from {:?}", r.0, runs[0].0);
        assert!(r.4 == runs[0].4, "env trajectory: {:?} differs from {:?}", r.0, runs[0].0);
    }
}

#[test]
fn shards_computed_on_different_simd_paths_merge_to_the_local_run() {
    // the matrix's off-diagonal: each shard on another path, merged on a third
    let p = params(2.0);
    let o = options(5 * CHUNK, 2.0);
    let paths: Vec<Simd> = [Simd::Scalar, Simd::Avx2, Simd::Avx512].into_iter().filter(|s| s.supported()).collect();
    let (done, never) = (AtomicUsize::new(0), AtomicBool::new(false));
    force_simd_on_this_thread(Some(*paths.last().unwrap()));
    let want = format!("{:?}", monte_carlo(&p, &o, &done, &never).unwrap());
    let ranges = [(0, 2), (2, 3), (3, 5)];
    let mut parts = vec![];
    for (i, &r) in ranges.iter().enumerate() {
        force_simd_on_this_thread(Some(paths[i % paths.len()]));
        parts.extend(monte_carlo_chunks(&p, &o, r, &done, &never).unwrap());
    }
    force_simd_on_this_thread(Some(paths[0]));
    let got = format!("{:?}", monte_carlo_merge(&p, &o, parts).unwrap());
    force_simd_on_this_thread(None);
    assert!(got == want, "shards on {paths:?} differ from the local run");
}
