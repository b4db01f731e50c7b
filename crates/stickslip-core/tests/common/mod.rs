//! Helpers shared by the test files (each says `mod common;`): the FNV-1a hash of the
//! recorded fingerprints (and the Monte Carlo's digest, which `examples/mc_cost.rs` prints: it
//! takes this file in by `#[path]`), what an interval reports of the physics, and the lane-copy
//! harness (one-lane against wide blocks bit for bit, lanes copied mid-episode).

// each test file is its own crate and uses some of these
#![allow(dead_code)]

use stickslip_core::env::{warm_up, EnvBatch, EnvBlock, EnvModel, IntervalOut, ResetSpec};
use stickslip_core::McResult;

/// FNV-1a's offset basis: the hash of nothing.
pub const FNV_START: u64 = 0xcbf29ce484222325;

/// FNV-1a over the little-endian bytes of `bits`.
pub fn fnv_bits(h: &mut u64, bits: u64) {
    for b in bits.to_le_bytes() {
        *h ^= b as u64;
        *h = h.wrapping_mul(0x100000001b3);
    }
}

/// FNV-1a over the bits of `xs`.
pub fn fnv(h: &mut u64, xs: &[f64]) {
    for x in xs {
        fnv_bits(h, x.to_bits());
    }
}

/// FNV-1a over the bits of a Monte Carlo's moments, stuck fractions and events: the digest
/// `tests/mc_digest.rs` keeps and `mc_cost` prints.
pub fn mc_digest(r: &McResult) -> u64 {
    let mut h = FNV_START;
    for v in [
        &r.mean_displacement_rad,
        &r.std_displacement_rad,
        &r.mean_relative_velocity_rad_s,
        &r.std_relative_velocity_rad_s,
        &r.stuck_fraction,
        &r.events.time_s,
        &r.events.displacement_rad,
    ] {
        fnv(&mut h, v);
    }
    r.events.sample.iter().for_each(|&s| fnv_bits(&mut h, s as u64));
    r.events.entering.iter().for_each(|&e| fnv_bits(&mut h, e as u64));
    h
}

/// The interval's physics (everything but the reward and the commanded values), in the order
/// the recorded fingerprints hash them.
pub fn physics(o: &IntervalOut) -> [f64; 15] {
    [
        o.surface_speed_mean,
        o.surface_speed_min,
        o.surface_speed_max,
        o.surface_torque_mean,
        o.surface_torque_min,
        o.surface_torque_max,
        o.motor_torque_mean,
        o.bit_speed_mean,
        o.bit_speed_min,
        o.bit_speed_max,
        o.bit_torque_mean,
        o.stuck_fraction,
        o.wob,
        o.rop_m_s,
        o.mse_pa,
    ]
}

/// A batch of `specs.len()` envs (blocks of 8) against one-lane runs, `steps` steps of
/// `action(step, env)`: reports, observations, episode metrics and formations bit for bit.
/// Beside them a wide block of 8 takes its lanes over from the one-lane warm-ups with
/// `copy_lane_from` (as the batch does), and from step `from` on its lane 6 takes over, every
/// 10 steps, the state of lane 1 or lane 4 (alternately) mid-episode, so any state
/// `copy_lane_from` misses changes what follows. `each` sees every one-lane report; the batch
/// is returned for further checks.
pub fn lanes_against_batch(
    m: &EnvModel,
    specs: &[ResetSpec],
    steps: usize,
    from: usize,
    action: impl Fn(usize, usize) -> [f64; 2],
    tag: &str,
    mut each: impl FnMut(&IntervalOut),
) -> EnvBatch {
    let n = specs.len();
    let dst = 6;
    assert!(n > 8, "the batch needs more than one block");
    let mut batch = EnvBatch::new(&m.cfg, n).unwrap();
    let idx: Vec<usize> = (0..n).collect();
    let first = batch.reset(&idx, specs).unwrap();
    let mut singles: Vec<EnvBlock<1>> = Vec::new();
    for (i, r) in specs.iter().enumerate() {
        let (b, o) = warm_up(m, r).unwrap();
        assert_eq!(o, first[i], "{tag}: env {i}'s warm-up differs");
        singles.push(b);
    }
    let mut wide = EnvBlock::<8>::new(m);
    for (k, one) in singles.iter().take(8).enumerate() {
        wide.copy_lane_from(k, one, 0);
    }
    let mut copy = singles[dst].clone();
    let dim = m.cfg.obs_dim();
    let mut out = vec![IntervalOut::default(); n];
    for step in 0..steps {
        let src = if step < from { dst } else { [1, 4][(step - from) / 10 % 2] };
        if step >= from && step % 10 == 0 {
            let before = wide.clone();
            wide.copy_lane_from(dst, &before, src);
            copy = singles[src].clone();
        }
        let acts: Vec<[f64; 2]> = (0..n).map(|i| action(step, i)).collect();
        batch.step(&acts, &mut out).unwrap();
        // lane dst follows its source's actions from the source's state
        let wa: [[f64; 2]; 8] = std::array::from_fn(|k| if k == dst { acts[src] } else { acts[k] });
        let wo = wide.interval(m, &wa);
        let oc = copy.interval(m, &[acts[src]])[0];
        for i in 0..n {
            let o1 = singles[i].interval(m, &[acts[i]])[0];
            assert_eq!(o1, out[i], "{tag}: env {i} differs from the batch at step {step}");
            each(&o1);
            let (mut a, mut b) = (vec![f32::NAN; dim + 2], vec![f32::NAN; dim + 2]);
            singles[i].observe(m, 0, &o1, &mut a);
            batch.observe(i, &out[i], &mut b);
            assert_eq!(a[..dim], b[..dim], "{tag}: env {i}'s observation differs at step {step}");
            if i >= 8 {
                continue;
            }
            let (one, o1) = if i == dst { (&copy, oc) } else { (&singles[i], o1) };
            assert_eq!(o1, wo[i], "{tag}: wide lane {i} differs at step {step}");
            one.observe(m, 0, &o1, &mut a);
            wide.observe(m, i, &wo[i], &mut b);
            assert_eq!(a[..dim], b[..dim], "{tag}: wide lane {i}'s observation differs at step {step}");
            assert_eq!(one.episode(m, 0), wide.episode(m, i), "{tag}: lane {i}'s episode at step {step}");
            assert_eq!(one.formation(0), wide.formation(i), "{tag}: lane {i}'s formation at step {step}");
        }
    }
    for (i, one) in singles.iter().enumerate() {
        assert_eq!(one.episode(m, 0), batch.episode(i), "{tag}: env {i}'s episode metrics");
        assert_eq!(one.formation(0), batch.formation(i), "{tag}: env {i}'s formation");
    }
    batch
}
