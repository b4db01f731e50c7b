//! The exported field ranges (`FIELD_BOUNDS`) against `EnvConfig::validate`, probed just
//! inside and just outside each range: what the docs show is what the check does.

use stickslip_core::env::*;
use stickslip_core::Error;

fn set(c: &mut EnvConfig, path: &str, v: f64) {
    let f: &mut f64 = match path {
        "drive.torque_limit_nm" => &mut c.drive.torque_limit_nm,
        "rop.bit_diameter_m" => &mut c.rop.bit_diameter_m,
        "rop.depth_of_cut_ref_m" => &mut c.rop.depth_of_cut_ref_m,
        "rop.wob_threshold_n" => &mut c.rop.wob_threshold_n,
        "rop.wob_ref_n" => &mut c.rop.wob_ref_n,
        "reward.rop" => &mut c.reward.rop,
        "reward.oscillation" => &mut c.reward.oscillation,
        "reward.stick" => &mut c.reward.stick,
        "reward.action_change" => &mut c.reward.action_change,
        "wob_time_constant_s" => &mut c.wob_time_constant_s,
        "wob_min_n" => &mut c.wob_min_n,
        "wob_max_n" => &mut c.wob_max_n,
        "control_interval_s" => &mut c.control_interval_s,
        "speed_min_rad_s" => &mut c.speed_min_rad_s,
        "speed_max_rad_s" => &mut c.speed_max_rad_s,
        "noise_correlation_s" => &mut c.noise_correlation_s,
        "downhole_delay_s" => &mut c.downhole_delay_s,
        "downhole_period_s" => &mut c.downhole_period_s,
        "warmup_s" => &mut c.warmup_s,
        "episode_s" => &mut c.episode_s,
        "metrics_start_s" => &mut c.metrics_start_s,
        "start_smooth_probability" => &mut c.start_smooth_probability,
        "start_rest_probability" => &mut c.start_rest_probability,
        "formation_change_rate_per_s" => &mut c.formation_change_rate_per_s,
        "surface_speed_noise_rad_s" => &mut c.surface_speed_noise_rad_s,
        "surface_torque_noise_nm" => &mut c.surface_torque_noise_nm,
        "wob_noise_n" => &mut c.wob_noise_n,
        "downhole_noise_rad_s" => &mut c.downhole_noise_rad_s,
        "bit.cutting_torque_nm" => &mut c.bit.cutting_torque_nm,
        "bit.cutting_ripple_nm" => &mut c.bit.cutting_ripple_nm,
        "bit.n_cutters" => &mut c.bit.n_cutters,
        "bit.wob_n" => &mut c.bit.wob_n,
        "bit.bit_radius_m" => &mut c.bit.bit_radius_m,
        "bit.mu_static" => &mut c.bit.mu_static,
        "bit.mu_sb" => &mut c.bit.mu_sb,
        "bit.mu_cb" => &mut c.bit.mu_cb,
        "bit.gamma_b_s_per_rad" => &mut c.bit.gamma_b_s_per_rad,
        "bit.stick_band_rad_s" => &mut c.bit.stick_band_rad_s,
        "bit.noise_intensity" => &mut c.bit.noise_intensity,
        "observation_history" => {
            c.observation_history = v as usize;
            return;
        }
        "pipe_length_buckets" => {
            c.pipe_length_range_m = (1000.0, 1200.0);
            c.pipe_length_buckets = v as usize;
            return;
        }
        _ => panic!("no setter for {path}: add it here"),
    };
    *f = v;
}

fn set_pair(c: &mut EnvConfig, path: &str, v: (f64, f64)) {
    let f: &mut (f64, f64) = match path {
        "warmup_speed_action" => &mut c.warmup_speed_action,
        "warmup_wob_action" => &mut c.warmup_wob_action,
        "smooth_speed_action" => &mut c.smooth_speed_action,
        "smooth_wob_action" => &mut c.smooth_wob_action,
        "mu_static_range" => &mut c.mu_static_range,
        "mu_kinetic_ratio_range" => &mut c.mu_kinetic_ratio_range,
        "gamma_range" => &mut c.gamma_range,
        "formation_mu_static_range" => &mut c.formation_mu_static_range,
        "formation_mu_kinetic_ratio_range" => &mut c.formation_mu_kinetic_ratio_range,
        "formation_gamma_range" => &mut c.formation_gamma_range,
        "formation_cutting_scale_range" => &mut c.formation_cutting_scale_range,
        "pipe_length_range_m" => &mut c.pipe_length_range_m,
        "sensor_noise_scale_range" => &mut c.sensor_noise_scale_range,
        _ => panic!("no setter for the pair {path}: add it here"),
    };
    *f = v;
}

/// The field an error names, if any.
fn named(c: &EnvConfig) -> Option<String> {
    match c.validate() {
        Ok(()) => None,
        Err(Error::InvalidParameter { field, .. }) => Some(field),
        Err(e) => Some(format!("{e:?}")),
    }
}

fn below(x: f64) -> f64 {
    x - (x.abs() * 1e-9).max(1e-12)
}
fn above(x: f64) -> f64 {
    x + (x.abs() * 1e-9).max(1e-12)
}

#[test]
fn every_exported_range_is_what_validate_checks() {
    assert!(EnvConfig::default().validate().is_ok());
    for b in &FIELD_BOUNDS {
        let path = b.path();
        let names_it = |c: &EnvConfig| named(c).is_some_and(|f| f == path || f.starts_with(&format!("{path}[")));
        let with = |v: f64| {
            let mut c = EnvConfig::default();
            set(&mut c, &path, v);
            c
        };
        let with_pair = |v: (f64, f64)| {
            let mut c = EnvConfig::default();
            set_pair(&mut c, &path, v);
            c
        };
        if b.pair {
            // just outside: refused, naming the field
            assert!(names_it(&with_pair((below(b.lo), b.hi))), "{path}: below {} must be refused", b.lo);
            assert!(names_it(&with_pair((b.lo, above(b.hi)))), "{path}: above {} must be refused", b.hi);
            assert!(names_it(&with_pair((b.hi, b.lo))) || b.lo == b.hi, "{path}: a reversed pair must be refused");
            if b.also.is_empty() {
                // the whole range: accepted (nothing wrong with this field)
                assert!(
                    !names_it(&with_pair((b.lo, b.hi))),
                    "{path}: ({}, {}) must be accepted: {:?}",
                    b.lo,
                    b.hi,
                    named(&with_pair((b.lo, b.hi)))
                );
            }
            continue;
        }
        let lo_out = if b.lo_open { b.lo } else { below(b.lo) };
        assert!(names_it(&with(lo_out)), "{path}: {lo_out} (below its range) must be refused");
        if b.hi.is_finite() {
            let integer = path == "pipe_length_buckets" || path == "observation_history";
            let hi_out = if integer { b.hi + 1.0 } else { above(b.hi) };
            assert!(names_it(&with(hi_out)), "{path}: {hi_out} (above its range) must be refused");
        }
        if b.also.is_empty() || path == "pipe_length_buckets" || path == "observation_history" {
            for v in [if b.lo_open { above(b.lo) } else { b.lo }, b.hi] {
                assert!(!names_it(&with(v)), "{path} = {v} must be accepted: {:?}", named(&with(v)));
            }
        }
    }
    // a field's range in the table once
    let mut paths: Vec<String> = FIELD_BOUNDS.iter().map(|b| b.path()).collect();
    paths.sort();
    let n = paths.len();
    paths.dedup();
    assert_eq!(paths.len(), n);
}
