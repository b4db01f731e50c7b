//! The exported field ranges (`FIELD_BOUNDS`) against the checks (`EnvConfig::validate`, and the
//! paper frame's `Params::validate` and its parts'), probed just inside and just outside each
//! range: what the docs show is what the check does.

use stickslip_core::axial::Hook;
use stickslip_core::env::*;
use stickslip_core::{Error, Params, Result};

/// The classes `EnvConfig::validate` checks (the earth frame), and the paper frame's.
const ENV_CLASSES: [&str; 5] = ["EnvConfig", "TopDrive", "RateOfPenetration", "RewardWeights", "BitRock"];
const PAPER_CLASSES: [&str; 6] = ["Params", "Section", "DrillString", "DragBit", "AxialString", "Hook"];
/// The classes probed by their own tests below: the sensors, an episode's start, the options
/// (`monte_carlo`'s density grid's included).
const OTHER_CLASSES: [&str; 6] = ["Sensors", "Reset", "FormationChange", "simulate", "monte_carlo", "PdfGrid"];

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
        "reward.severity" => &mut c.reward.severity,
        "reward.severity_window_s" => &mut c.reward.severity_window_s,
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
        "residual_speed_set_rad_s" => &mut c.residual_speed_set_rad_s,
        "residual_wob_set_n" => &mut c.residual_wob_set_n,
        "residual_speed_bound_rad_s" => &mut c.residual_speed_bound_rad_s,
        "residual_wob_bound_n" => &mut c.residual_wob_bound_n,
        "bit.bit_radius_m" => &mut c.bit.bit_radius_m,
        "bit.mu_static" => &mut c.bit.mu_static,
        "bit.mu_sb" => &mut c.bit.mu_sb,
        "bit.mu_cb" => &mut c.bit.mu_cb,
        "bit.gamma_b_s_per_rad" => &mut c.bit.gamma_b_s_per_rad,
        "bit.stick_band_rad_s" => &mut c.bit.stick_band_rad_s,
        "bit.noise_intensity" => &mut c.bit.noise_intensity,
        "alpha_per_s" => &mut c.alpha_per_s,
        "beta_s" => &mut c.beta_s,
        "dt_s" => &mut c.dt_s,
        "drive.inertia_kg_m2" => &mut c.drive.inertia_kg_m2,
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
        "gain_action_range" => &mut c.gain_action_range,
        _ => panic!("no setter for the pair {path}: add it here"),
    };
    *f = v;
}

/// The field an error names, if any.
fn named(c: &EnvConfig) -> Option<String> {
    name_of(c.validate())
}

fn name_of(r: Result<()>) -> Option<String> {
    match r {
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
    for b in FIELD_BOUNDS.iter().filter(|b| ENV_CLASSES.contains(&b.class)) {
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
    // a field's range in the table once, and every class probed here or below
    let mut keys: Vec<(&str, &str)> = FIELD_BOUNDS.iter().map(|b| (b.class, b.field)).collect();
    keys.sort();
    let n = keys.len();
    keys.dedup();
    assert_eq!(keys.len(), n);
    for b in &FIELD_BOUNDS {
        assert!(
            ENV_CLASSES.contains(&b.class) || PAPER_CLASSES.contains(&b.class) || OTHER_CLASSES.contains(&b.class),
            "{}: a class no test probes",
            b.class
        );
    }
}

/// The paper frame's parameters with the field of row `b` set to `v` (a count for an integer
/// field), checked by the part's own check (`Params::validate` for `Params`' own fields), with
/// the name the error gives the field.
fn paper_check(b: &FieldBound, v: f64) -> (Result<()>, String) {
    let mut p = Params::paper();
    let field = b.field;
    match b.class {
        "Section" => {
            let s = &mut p.string.sections[0];
            match field {
                "length_m" => s.length_m = v,
                "outer_diameter_m" => (s.outer_diameter_m, s.inner_diameter_m) = (v, 0.0), // a solid shaft: any outer fits
                "inner_diameter_m" => s.inner_diameter_m = v,
                "density_kg_m3" => s.density_kg_m3 = v,
                "shear_modulus_pa" => s.shear_modulus_pa = v,
                "n_elements" => s.n_elements = v as usize,
                _ => panic!("no setter for Section.{field}: add it here"),
            }
            (s.validate_with(""), field.to_string())
        }
        "DrillString" => {
            match field {
                "sections" => {
                    let one = stickslip_core::Section { n_elements: 1, ..p.string.sections[0].clone() };
                    p.string.sections = vec![one; v as usize];
                }
                "tip_inertia_kg_m2" => p.string.tip_inertia_kg_m2 = v,
                _ => panic!("no setter for DrillString.{field}: add it here"),
            }
            (p.string.validate(), format!("string.{field}"))
        }
        "DragBit" => {
            let d = &mut p.drag_bit;
            match field {
                "n_blades" => d.n_blades = v as usize,
                "bit_radius_m" => d.bit_radius_m = v,
                "intrinsic_specific_energy_pa" => d.intrinsic_specific_energy_pa = v,
                "cutting_force_ratio" => d.cutting_force_ratio = v,
                "wear_flat_length_m" => d.wear_flat_length_m = v,
                "contact_stress_pa" => d.contact_stress_pa = v,
                "friction_coefficient" => d.friction_coefficient = v,
                "bit_geometry_factor" => d.bit_geometry_factor = v,
                "history_points" => d.history_points = v as usize,
                _ => panic!("no setter for DragBit.{field}: add it here"),
            }
            (p.drag_bit.validate(), b.path())
        }
        "AxialString" => {
            let a = &mut p.axial;
            match field {
                "young_modulus_pa" => a.young_modulus_pa = v,
                "gravity_m_s2" => a.gravity_m_s2 = v,
                "alpha_per_s" => a.alpha_per_s = v,
                "beta_s" => a.beta_s = v,
                "mass_lumping" => a.mass_lumping = v,
                _ => panic!("no setter for AxialString.{field}: add it here"),
            }
            (p.axial.validate(), b.path())
        }
        "Hook" => {
            let h = match field {
                "speed_m_s" => Hook::Speed { speed_m_s: v },
                "load_n" => Hook::Load { load_n: v },
                _ => panic!("no setter for Hook.{field}: add it here"),
            };
            (h.validate(), b.path())
        }
        "Params" => {
            match field {
                "rock_speed_rad_s" => p.rock_speed_rad_s = v,
                "alpha_per_s" => p.alpha_per_s = v,
                "beta_s" => p.beta_s = v,
                "dt_s" => p.dt_s = v,
                "duration_s" => p.duration_s = v,
                _ => panic!("no setter for Params.{field}: add it here"),
            }
            (p.validate(), field.to_string())
        }
        c => panic!("{c} is not a paper-frame class"),
    }
}

#[test]
fn every_paper_frame_range_is_what_its_check_applies() {
    let integer = |b: &FieldBound| matches!(b.field, "n_elements" | "sections" | "n_blades" | "history_points");
    let mut probed = 0;
    for b in FIELD_BOUNDS.iter().filter(|b| PAPER_CLASSES.contains(&b.class)) {
        let refused = |v: f64| {
            let (r, name) = paper_check(b, v);
            let got = name_of(r);
            assert!(
                got.as_deref() == Some(&name),
                "{}.{} = {v} must be refused naming {name}: {got:?}",
                b.class,
                b.field
            );
        };
        let accepted = |v: f64| {
            let (r, _) = paper_check(b, v);
            assert!(r.is_ok(), "{}.{} = {v} must be accepted: {r:?}", b.class, b.field);
        };
        let step = |x: f64, up: bool| match (integer(b), up) {
            (true, true) => x + 1.0,
            (true, false) => x - 1.0,
            (false, true) => above(x),
            (false, false) => below(x),
        };
        refused(if b.lo_open { b.lo } else { step(b.lo, false) });
        if b.hi.is_finite() {
            refused(step(b.hi, true));
            if b.also.is_empty() || integer(b) {
                accepted(b.hi);
            }
        } else {
            refused(f64::INFINITY);
        }
        refused(f64::NAN);
        if b.also.is_empty() || integer(b) || b.field == "inner_diameter_m" {
            accepted(if b.lo_open { above(b.lo) } else { b.lo });
        }
        probed += 1;
    }
    assert_eq!(
        probed, 29,
        "the paper frame's rows: Section 6, DrillString 2, Params 5, DragBit 9, AxialString 5, Hook 2"
    );
    // what they do not bound by themselves: the time step by the stability limit, the duration by
    // the number of steps, the bore by the outer diameter
    let p = Params { dt_s: 0.05, ..Params::paper() };
    assert!(matches!(p.validate(), Err(Error::UnstableTimeStep { .. })));
    let p = Params { duration_s: 1e7, ..Params::paper() };
    assert_eq!(name_of(p.validate()).as_deref(), Some("duration_s"));
    let mut s = Params::paper().string.sections[0].clone();
    s.inner_diameter_m = s.outer_diameter_m;
    assert_eq!(name_of(s.validate_with("")).as_deref(), Some("inner_diameter_m"));
}

#[test]
fn a_field_path_finds_its_row() {
    for (path, class, field) in [
        ("observation_history", "EnvConfig", "observation_history"),
        ("drive.torque_limit_nm", "TopDrive", "torque_limit_nm"),
        ("string.sections[1].n_elements", "Section", "n_elements"),
        ("n_elements", "Section", "n_elements"),
        ("drag_bit.history_points", "DragBit", "history_points"),
    ] {
        let b = field_bound(path).unwrap_or_else(|| panic!("{path}: no row"));
        assert_eq!((b.class, b.field), (class, field));
    }
    assert!(field_bound("string.sections[1].no_such_field").is_none());
    assert!(field_bound("seed").is_none());
}

fn sensor_field<'a>(s: &'a mut Sensors, field: &str) -> &'a mut f64 {
    match field {
        "speed_noise_rad_s" => &mut s.speed_noise_rad_s,
        "speed_rate_hz" => &mut s.speed_rate_hz,
        "speed_quantum_rad_s" => &mut s.speed_quantum_rad_s,
        "speed_latency_s" => &mut s.speed_latency_s,
        "torque_noise_nm" => &mut s.torque_noise_nm,
        "torque_rate_hz" => &mut s.torque_rate_hz,
        "torque_quantum_nm" => &mut s.torque_quantum_nm,
        "torque_latency_s" => &mut s.torque_latency_s,
        "wob_noise_n" => &mut s.wob_noise_n,
        "wob_rate_hz" => &mut s.wob_rate_hz,
        "wob_quantum_n" => &mut s.wob_quantum_n,
        "wob_latency_s" => &mut s.wob_latency_s,
        "downhole_noise_rad_s" => &mut s.downhole_noise_rad_s,
        "downhole_quantum_rad_s" => &mut s.downhole_quantum_rad_s,
        _ => panic!("no setter for Sensors.{field}: add it here"),
    }
}

#[test]
fn every_sensor_range_is_what_validate_checks() {
    let mut probed = 0;
    for b in FIELD_BOUNDS.iter().filter(|b| b.class == "Sensors") {
        let path = b.path();
        assert_eq!(path, format!("sensors.{}", b.field));
        // the shared sensors (ideal = false): the row's range
        let with = |v: f64, ideal: bool| {
            let mut c = EnvConfig::default();
            c.sensors.ideal = ideal;
            *sensor_field(&mut c.sensors, b.field) = v;
            named(&c)
        };
        let refused = |v: f64, ideal: bool| {
            assert_eq!(with(v, ideal).as_deref(), Some(path.as_str()), "{path} = {v} (ideal {ideal}) must be refused");
        };
        let accepted = |v: f64| assert_eq!(with(v, false), None, "{path} = {v} must be accepted");
        refused(below(b.lo), false);
        refused(f64::NAN, false);
        refused(f64::INFINITY, false);
        accepted(b.lo);
        if b.hi.is_finite() {
            refused(above(b.hi), false);
            accepted(b.hi);
        } else {
            // a rate: at most the FE rate, dividing it by a whole number
            let fe_hz = 1.0 / EnvConfig::default().dt_s;
            accepted(fe_hz);
            accepted(fe_hz / 4.0);
            refused(fe_hz * 1.5, false);
            refused(fe_hz / 2.5, false);
        }
        // ideal sensors have no figures: anything but 0 is refused
        accepted(0.0);
        refused(b.hi.min(1.0), true);
        probed += 1;
    }
    assert_eq!(probed, 14, "3 surface channels x 4 figures, the downhole noise and quantum");
    // a latency a whole number of FE steps
    let mut c = EnvConfig::default();
    c.sensors.ideal = false;
    c.sensors.speed_latency_s = c.dt_s * 2.5;
    assert_eq!(named(&c).as_deref(), Some("sensors.speed_latency_s"));
}

#[test]
fn the_earth_frame_reference_wob_is_its_row() {
    let b = FIELD_BOUNDS.iter().find(|b| (b.class, b.field) == ("EnvConfig", "bit.wob_n")).expect("a row");
    let with = |v: f64| {
        let mut c = EnvConfig::default();
        c.bit.wob_n = v;
        named(&c)
    };
    for v in [below(b.lo), above(b.hi), f64::NAN, f64::INFINITY] {
        assert_eq!(with(v).as_deref(), Some("bit.wob_n"), "{v} must be refused");
    }
    for v in [b.lo, b.hi] {
        assert_eq!(with(v), None, "{v} must be accepted");
    }
    // narrower than the paper frame's BitRock row, which it lies within
    let paper = FIELD_BOUNDS.iter().find(|b| (b.class, b.field) == ("BitRock", "wob_n")).expect("a row");
    assert!(paper.lo < b.lo && b.hi < paper.hi);
}

#[test]
fn every_reset_range_is_what_the_reset_check_applies() {
    let cfg = EnvConfig::default();
    let base = || ResetSpec::new(1, [0.0, 0.0], cfg.bit.friction());
    let check = |r: &ResetSpec| name_of(r.validate(10, cfg.control_interval_s));
    assert_eq!(check(&base()), None);
    let mut probed = 0;
    for b in FIELD_BOUNDS.iter().filter(|b| b.class == "Reset" || b.class == "FormationChange") {
        let with = |v: f64| {
            let mut r = base();
            match (b.class, b.field) {
                ("Reset", "warm_action") => r.warm_action = [0.0, v],
                ("Reset", "cutting_scale") => r.cutting_scale = v,
                ("Reset", "sensor_noise_scale") => r.sensor_noise_scale = v,
                ("Reset", "formations") => r.formations = vec![(0, cfg.bit.friction(), 1.0); v as usize],
                ("Reset", "warmup_intervals") => r.warmup_intervals = Some(v as usize),
                ("FormationChange", "cutting_scale") => r.formations = vec![(3, cfg.bit.friction(), v)],
                (c, f) => panic!("no setter for {c}.{f}: add it here"),
            }
            r
        };
        let name = if b.class == "FormationChange" { format!("formations[0].{}", b.field) } else { b.field.into() };
        let integer = matches!(b.field, "formations" | "warmup_intervals");
        let refused = |v: f64| assert_eq!(check(&with(v)).as_deref(), Some(name.as_str()), "{name} = {v}: refused");
        if integer {
            refused(b.hi + 1.0);
        } else {
            refused(below(b.lo));
            refused(above(b.hi));
            refused(f64::NAN);
            assert_eq!(check(&with(b.hi)), None, "{name} = {}: accepted", b.hi);
        }
        assert_eq!(check(&with(b.lo)), None, "{name} = {}: accepted", b.lo);
        probed += 1;
    }
    assert_eq!(probed, 6);
    // what else bounds the warm-up: its length in seconds
    let r = ResetSpec { warmup_intervals: Some(1_000_000), ..base() };
    assert_eq!(check(&r).as_deref(), Some("warmup_intervals"));
}

#[test]
fn every_option_range_of_simulate_and_monte_carlo_is_what_they_check() {
    use std::sync::atomic::{AtomicBool, AtomicUsize};
    use stickslip_core::montecarlo::{monte_carlo, McOptions, PdfGrid};
    use stickslip_core::sim::{simulate_with, SimOptions};
    // a short run, stopped at once: the checks come first
    let p = Params { duration_s: 10.0, ..Params::paper() };
    let stop = AtomicBool::new(true);
    let grid = PdfGrid { q_min_rad: -1.0, q_max_rad: 1.0, n_q: 4, u_min_rad_s: -1.0, u_max_rad_s: 1.0, n_u: 4 };
    let mc = |o: &McOptions| monte_carlo(&p, o, &AtomicUsize::new(0), &stop).map(|_| ());
    let run = |class: &str, field: &str, v: f64| -> Option<String> {
        let r = if class == "PdfGrid" {
            let mut g = grid.clone();
            match field {
                "n_q" => g.n_q = v as usize,
                "n_u" => g.n_u = v as usize,
                f => panic!("no setter for PdfGrid's {f}: add it here"),
            }
            mc(&McOptions { n_samples: 1, snapshot_times_s: vec![1.0], pdf_grid: Some(g), ..McOptions::default() })
        } else if class == "simulate" {
            let mut o = SimOptions::default();
            match field {
                "record_every" => o.record_every = v as usize,
                "min_phase_s" => o.min_phase_s = v,
                "paper_stick_band_rad_s" => o.paper_stick_band_rad_s = v,
                f => panic!("no setter for simulate's {f}: add it here"),
            }
            simulate_with(&p, 0, &o, &stop).map(|_| ())
        } else {
            let mut o = McOptions { n_samples: 1, ..McOptions::default() };
            match field {
                "n_samples" => o.n_samples = v as usize,
                "record_every" => o.record_every = v as usize,
                "min_phase_s" => o.min_phase_s = v,
                "paper_stick_band_rad_s" => o.paper_stick_band_rad_s = v,
                f => panic!("no setter for monte_carlo's {f}: add it here"),
            }
            mc(&o)
        };
        match r {
            Err(Error::Cancelled) | Ok(()) => None,
            r => name_of(r),
        }
    };
    let mut probed = 0;
    for b in FIELD_BOUNDS.iter().filter(|b| matches!(b.class, "simulate" | "monte_carlo" | "PdfGrid")) {
        let integer = matches!(b.field, "record_every" | "n_samples" | "n_q" | "n_u");
        let refused = |v: f64| {
            let path = b.path();
            assert_eq!(run(b.class, b.field, v), Some(path), "{}'s {} = {v}: refused", b.class, b.field)
        };
        let accepted = |v: f64| assert_eq!(run(b.class, b.field, v), None, "{}'s {} = {v}: accepted", b.class, b.field);
        if integer {
            refused(b.lo - 1.0);
            refused(b.hi + 1.0);
            accepted(b.lo);
            if b.field != "n_samples" {
                accepted(b.hi);
            }
        } else {
            refused(if b.lo_open { b.lo } else { below(b.lo) });
            refused(above(b.hi));
            refused(f64::NAN);
            accepted(if b.lo_open { above(b.lo) } else { b.lo });
            accepted(b.hi);
        }
        probed += 1;
    }
    assert_eq!(probed, 9, "simulate 3, monte_carlo 4, PdfGrid 2");
    // what else bounds the bin counts: the cells of all densities
    let o = McOptions {
        n_samples: 1,
        snapshot_times_s: vec![1.0, 2.0],
        pdf_grid: Some(PdfGrid { n_q: 100_000, n_u: 300, ..grid }),
        ..McOptions::default()
    };
    assert_eq!(name_of(mc(&o)).as_deref(), Some("pdf_grid"));
    // what else bounds min_phase_s: the run's duration
    let short = Params { duration_s: 1.0, ..Params::paper() };
    let o = SimOptions { min_phase_s: 2.0, ..SimOptions::default() };
    assert_eq!(name_of(simulate_with(&short, 0, &o, &stop).map(|_| ())).as_deref(), Some("min_phase_s"));
}
