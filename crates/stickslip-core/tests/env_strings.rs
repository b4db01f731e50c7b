//! Per-episode strings in one batch (`pipe_length_buckets`): every environment, wherever its
//! lane sits and whichever string it moves to at a reset, does bit for bit what a one-lane
//! block of its episode's string does; the per-lane sensor-noise factor is the old
//! per-episode configuration's scaled levels, bit for bit.

use stickslip_core::env::*;
use stickslip_core::{Error, Friction};

/// The paper's string with its pipe drawn from `k` lengths over 1–3 km, sensor noise with a
/// per-episode factor, the telemetry channel; short warm-ups.
fn config(k: usize) -> EnvConfig {
    EnvConfig {
        pipe_length_range_m: (1000.0, 3000.0),
        pipe_length_buckets: k,
        sensor_noise_scale_range: (0.5, 2.0),
        surface_speed_noise_rad_s: 0.05,
        surface_torque_noise_nm: 300.0,
        wob_noise_n: 5.0e3,
        downhole_noise_rad_s: 0.2,
        observation: Observation::Telemetry,
        downhole_period_s: 1.0,
        downhole_delay_s: 0.5,
        warmup_s: 1.0,
        metrics_start_s: 0.5,
        ..EnvConfig::default()
    }
}

fn spec(i: usize, episode: usize, k: usize) -> ResetSpec {
    ResetSpec {
        string_index: (3 * i + episode) % k,
        sensor_noise_scale: 0.5 + 0.1 * ((i + episode) % 16) as f64,
        warmup_intervals: Some([0, 7, 10][i % 3]),
        formations: vec![(4 + i as u64, Friction::new(0.35, 0.35, 0.22, 1.2), 1.3)],
        ..ResetSpec::new(
            1000 * episode as u64 + i as u64,
            [-0.8 + 0.05 * (i % 30) as f64, 0.5],
            Friction::new(0.3, 0.3, 0.2, 0.9),
        )
    }
}

fn action(step: usize, i: usize) -> [f64; 2] {
    [((step * 7 + i) % 13) as f64 / 6.5 - 1.0, 0.3 - 0.1 * ((step + i) % 5) as f64]
}

#[test]
fn the_strings_are_the_range_in_k_lengths_meshed_as_a_drawn_length() {
    let c = config(5);
    let s = c.episode_strings();
    let lengths: Vec<f64> = s.iter().map(|s| s.sections[0].length_m).collect();
    assert_eq!(lengths, [1000.0, 1500.0, 2000.0, 2500.0, 3000.0]);
    // the paper's pipe: 1000 m in 20 elements of 50 m; the collars unchanged
    let n: Vec<usize> = s.iter().map(|s| s.sections[0].n_elements).collect();
    assert_eq!(n, [20, 30, 40, 50, 60]);
    assert!(s.iter().all(|x| x.sections[1] == c.string.sections[1]));
    // a fixed string, or a continuous draw: the configured string alone
    assert_eq!(EnvConfig::default().episode_strings(), [EnvConfig::default().string]);
    assert_eq!(config(0).episode_strings().len(), 1);
    // bad counts name the field
    for (k, range) in [(1, (1000.0, 3000.0)), (257, (1000.0, 3000.0)), (4, (0.0, 0.0))] {
        let c = EnvConfig { pipe_length_buckets: k, pipe_length_range_m: range, ..config(0) };
        match c.validate() {
            Err(Error::InvalidParameter { field, .. }) => assert_eq!(field, "pipe_length_buckets"),
            other => panic!("k = {k}: expected an error, got {other:?}"),
        }
    }
}

/// `n` environments over `k` strings, two episodes (the second moves some environments to
/// another string while the rest go on), against one-lane blocks of each episode's string.
fn batch_matches_one_lane_blocks(k: usize, n: usize) {
    let c = config(k);
    let models: Vec<EnvModel> = (0..k).map(|j| EnvModel::new(&c.with_episode_string(j).unwrap()).unwrap()).collect();
    let mut batch = EnvBatch::new(&c, n).unwrap();
    let dim = c.obs_dim();
    let mut singles: Vec<(usize, EnvBlock<1>)> = Vec::new();
    let idx: Vec<usize> = (0..n).collect();
    let specs: Vec<ResetSpec> = (0..n).map(|i| spec(i, 0, k)).collect();
    let first = batch.reset(&idx, &specs).unwrap();
    for (i, r) in specs.iter().enumerate() {
        let (b, o) = warm_up(&models[r.string_index], r).unwrap();
        assert_eq!(o, first[i], "n = {n}: env {i}'s warm-up");
        singles.push((r.string_index, b));
    }
    let mut out = vec![IntervalOut::default(); n];
    let (mut ob, mut o1) = (vec![0f32; dim], vec![0f32; dim]);
    for step in 0..40 {
        if step == 15 {
            // every third env starts episode 1, on another string (lanes change groups)
            let idx: Vec<usize> = (0..n).filter(|i| i % 3 == 1).collect();
            let specs: Vec<ResetSpec> = idx.iter().map(|&i| spec(i, 1, k)).collect();
            let first = batch.reset(&idx, &specs).unwrap();
            for (j, (&i, r)) in idx.iter().zip(&specs).enumerate() {
                let (b, o) = warm_up(&models[r.string_index], r).unwrap();
                assert_eq!(o, first[j]);
                singles[i] = (r.string_index, b);
            }
        }
        let acts: Vec<[f64; 2]> = (0..n).map(|i| action(step, i)).collect();
        batch.step(&acts, &mut out).unwrap();
        for i in 0..n {
            let (j, b) = &mut singles[i];
            let o = b.interval(&models[*j], &[acts[i]])[0];
            assert_eq!(o, out[i], "n = {n}, step {step}: env {i} on string {j}");
            assert_eq!(batch.string_of(i), *j);
            batch.observe(i, &out[i], &mut ob);
            b.observe(&models[*j], 0, &o, &mut o1);
            assert_eq!(
                ob.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                o1.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
            );
        }
    }
    for (i, (j, b)) in singles.iter().enumerate() {
        assert_eq!(batch.episode(i), b.episode(&models[*j], 0), "env {i}'s episode");
        assert_eq!(batch.formation(i), b.formation(0));
    }
}

#[test]
fn a_batch_over_strings_is_bit_identical_to_one_lane_blocks() {
    batch_matches_one_lane_blocks(5, 1); // one lane per string
    batch_matches_one_lane_blocks(5, 13); // blocks of 4, part-filled
    batch_matches_one_lane_blocks(2, 13); // blocks of 8
    batch_matches_one_lane_blocks(2, 70); // blocks of 16
}

#[test]
fn a_string_index_beyond_the_strings_is_refused() {
    let mut b = EnvBatch::new(&config(3), 2).unwrap();
    let r = ResetSpec { string_index: 3, ..spec(0, 0, 3) };
    match b.reset(&[0], &[r]) {
        Err(Error::InvalidParameter { field, .. }) => assert_eq!(field, "resets[0].string_index"),
        other => panic!("expected an error, got {:?}", other.map(|_| ())),
    }
    let mut fixed = EnvBatch::new(&EnvConfig::default(), 2).unwrap();
    let r = ResetSpec { string_index: 1, ..ResetSpec::new(1, [0.0, 0.0], Friction::new(0.3, 0.3, 0.2, 0.9)) };
    assert!(fixed.reset(&[1], &[r]).is_err());
    // a factor outside the config's range
    let r = ResetSpec { sensor_noise_scale: 2.5, ..spec(0, 0, 3) };
    assert!(b.reset(&[0], &[r]).is_err());
}

#[test]
fn the_lane_sensor_noise_factor_equals_scaled_levels_bit_for_bit() {
    // before: the episode's configuration carried level × factor; now the lane carries the factor
    let base = EnvConfig { pipe_length_range_m: (0.0, 0.0), pipe_length_buckets: 0, ..config(0) };
    for factor in [0.5, 0.7, 1.3, 2.0] {
        let scaled = EnvConfig {
            surface_speed_noise_rad_s: factor * base.surface_speed_noise_rad_s,
            surface_torque_noise_nm: factor * base.surface_torque_noise_nm,
            wob_noise_n: factor * base.wob_noise_n,
            downhole_noise_rad_s: factor * base.downhole_noise_rad_s,
            sensor_noise_scale_range: (1.0, 1.0),
            ..base.clone()
        };
        let (m0, m1) = (EnvModel::new(&base).unwrap(), EnvModel::new(&scaled).unwrap());
        let r1 = ResetSpec::new(9, [0.2, 0.4], m0.friction());
        let r0 = ResetSpec { sensor_noise_scale: factor, ..r1.clone() };
        let (mut b0, _) = warm_up(&m0, &r0).unwrap();
        let (mut b1, _) = warm_up(&m1, &r1).unwrap();
        let (mut b2, _) = warm_up(&m0, &r1).unwrap(); // the factor 1
        let (mut x0, mut x1, mut x2) =
            (vec![0f32; base.obs_dim()], vec![0f32; base.obs_dim()], vec![0f32; base.obs_dim()]);
        let mut differs_from_unscaled = false;
        for step in 0..30 {
            let a = [action(step, 3)];
            let (o0, o1) = (b0.interval(&m0, &a)[0], b1.interval(&m1, &a)[0]);
            b0.observe(&m0, 0, &o0, &mut x0);
            b1.observe(&m1, 0, &o1, &mut x1);
            assert_eq!(
                x0.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                x1.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
            );
            let o2 = b2.interval(&m0, &a)[0];
            b2.observe(&m0, 0, &o2, &mut x2);
            differs_from_unscaled |= x2 != x0;
        }
        assert!(differs_from_unscaled);
    }
}
