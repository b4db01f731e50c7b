//! The Monte Carlo's fixed reduction tree against an independent reference:
//! every sample stepped alone (a one-lane block on its own stream), Welford
//! within each chunk, and the chunks combined by Chan's formula in the
//! documented order (node `(h, k)` = left child `(h−1, 2k)` then right child
//! `(h−1, 2k+1)`). With several chunks, a tree that combined its children in
//! the other order (or a merge that did) gives other bits and other rows.

use std::sync::atomic::{AtomicBool, AtomicUsize};

use stickslip_core::montecarlo::{monte_carlo_chunks, monte_carlo_merge, n_chunks, CHUNK};
use stickslip_core::*;

/// Per record: (mean, m2) of q and of u of a group of samples.
#[derive(Clone)]
struct Stats {
    n: f64,
    q: Vec<(f64, f64)>,
    u: Vec<(f64, f64)>,
}

fn chan(a: &mut [(f64, f64)], na: f64, b: &[(f64, f64)], nb: f64) {
    let n = na + nb;
    for (x, y) in a.iter_mut().zip(b) {
        let d = y.0 - x.0;
        x.0 += d * (nb / n);
        x.1 += y.1 + d * d * (na * nb / n);
    }
}

/// `left` then `right`, the documented order.
fn combine(mut left: Stats, right: &Stats) -> Stats {
    chan(&mut left.q, left.n, &right.q, right.n);
    chan(&mut left.u, left.n, &right.u, right.n);
    left.n += right.n;
    left
}

/// Node `(level, index)` of the tree over `leaves` (past the last leaf, a node is its left child).
fn node(level: u32, index: usize, leaves: &[Stats]) -> Stats {
    if level == 0 {
        return leaves[index].clone();
    }
    let left = node(level - 1, 2 * index, leaves);
    if (2 * index + 1) << (level - 1) >= leaves.len() {
        return left;
    }
    combine(left, &node(level - 1, 2 * index + 1, leaves))
}

/// One sample alone: its bit displacement and relative speed at every record.
fn sample_path(it: &Integrator, p: &Params, seed: u64, s: u64, k: usize) -> (Vec<f64>, Vec<f64>) {
    let mut blk = Block::<1>::from_rest(it, seed, s);
    let (mut q, mut u) = (vec![], vec![]);
    for i in 0..=p.n_steps() {
        let qi = blk.bit_q()[0];
        let out = blk.advance(it);
        if i % k == 0 {
            q.push(qi);
            u.push(out.u[0]);
        }
    }
    (q, u)
}

#[test]
fn the_tree_combines_chunks_left_then_right_like_an_independent_reference() {
    let p = Params { duration_s: 1.0, ..Params::paper() };
    let n = 4 * CHUNK + 23; // 5 chunks, the last one short: a tree of height 3 with cut nodes
    let o =
        McOptions { n_samples: n, seed: 77, record_every: 25, path_window_s: Some((0.0, 1.0)), ..McOptions::default() };
    assert_eq!(n_chunks(&o), 5);
    let it = Integrator::new(&p).unwrap();
    let k = o.record_every;
    let paths: Vec<_> = (0..n as u64).map(|s| sample_path(&it, &p, o.seed, s, k)).collect();
    let n_rec = paths[0].0.len();
    // Welford within each chunk, samples in order
    let leaves: Vec<Stats> = paths
        .chunks(CHUNK)
        .map(|c| {
            let mut st = Stats { n: c.len() as f64, q: vec![(0.0, 0.0); n_rec], u: vec![(0.0, 0.0); n_rec] };
            for (j, (q, u)) in c.iter().enumerate() {
                let count = (j + 1) as f64;
                for r in 0..n_rec {
                    for (acc, x) in [(&mut st.q[r], q[r]), (&mut st.u[r], u[r])] {
                        let d = x - acc.0;
                        acc.0 += d / count;
                        acc.1 += d * (x - acc.0);
                    }
                }
            }
            st
        })
        .collect();
    let root = node(3, 0, &leaves);
    let sd = |m2: f64| (m2.max(0.0) / (n as f64 - 1.0)).sqrt();
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let want_mean_q: Vec<f64> = root.q.iter().map(|x| x.0).collect();
    let want_sd_q: Vec<f64> = root.q.iter().map(|x| sd(x.1)).collect();
    let want_mean_u: Vec<f64> = root.u.iter().map(|x| x.0).collect();
    let want_sd_u: Vec<f64> = root.u.iter().map(|x| sd(x.1)).collect();
    let want_path: Vec<f64> = paths.iter().flat_map(|x| x.0.clone()).collect();
    // the reversed order would give other bits: the reference is sensitive to it
    let reversed = node(3, 0, &leaves.iter().rev().cloned().collect::<Vec<_>>());
    assert_ne!(bits(&want_mean_q), bits(&reversed.q.iter().map(|x| x.0).collect::<Vec<_>>()));

    let (done, never) = (AtomicUsize::new(0), AtomicBool::new(false));
    let local = monte_carlo(&p, &o, &done, &never).unwrap();
    let mut parts = vec![];
    for r in [(3, 5), (0, 1), (1, 3)] {
        parts.extend(monte_carlo_chunks(&p, &o, r, &done, &never).unwrap());
    }
    parts.reverse();
    let merged = monte_carlo_merge(&p, &o, parts).unwrap();
    for (name, got) in [("local", &local), ("merged shards", &merged)] {
        assert_eq!(got.t_s.len(), n_rec);
        assert!(bits(&got.mean_displacement_rad) == bits(&want_mean_q), "{name}: mean displacement");
        assert!(bits(&got.std_displacement_rad) == bits(&want_sd_q), "{name}: std displacement");
        assert!(bits(&got.mean_relative_velocity_rad_s) == bits(&want_mean_u), "{name}: mean velocity");
        assert!(bits(&got.std_relative_velocity_rad_s) == bits(&want_sd_u), "{name}: std velocity");
        assert!(bits(&got.path_displacement_rad) == bits(&want_path), "{name}: kept paths, sample by sample");
        let order_ok = got.events.sample.windows(2).all(|w| w[0] <= w[1]);
        assert!(order_ok && !got.events.is_empty(), "{name}: events ordered by sample");
    }
}
