//! The Karnopp stick test at its exact boundary (issue 18).
//!
//! Karnopp's law: the bit holds when the friction torque that keeps it at the rock's speed (the
//! holding torque) is within the static limit, `|T_hold| ≤ W r_b μ1` — inclusive, as Coulomb's
//! static friction `|F| ≤ μ_s N` is. The values are chosen so that every operation is exact in
//! binary floating point: `W r_b μ1 = 1000 · 0.5 = 500` and `T_hold = w_free / g − other =
//! 125 / 0.25 − 0 = 500`, so the holding torque sits exactly on the limit, where `≤` and `<`
//! differ.

use stickslip_core::bitrock::bit_law;
use stickslip_core::{Friction, StickLaw};

const WR: f64 = 1000.0; // W r_b, N·m
const G: f64 = 0.25; // rad/s per N·m of bit torque over the step
const FR_MU1: f64 = 0.5;

fn law(w_free: f64, stuck_prev: bool) -> (f64, f64, bool) {
    let fr = Friction::new(FR_MU1, 0.4, 0.3, 0.9);
    bit_law(StickLaw::Karnopp, &fr, 0.1, 0.0, w_free, G, 0.0, WR, stuck_prev)
}

fn next_up(x: f64) -> f64 {
    f64::from_bits(x.to_bits() + 1) // x > 0
}

#[test]
fn karnopp_holds_at_exactly_the_static_limit() {
    assert_eq!(WR * FR_MU1, 500.0);
    assert_eq!(125.0 / G, 500.0);
    for w_free in [125.0, -125.0] {
        let (t, u_next, stuck) = law(w_free, true);
        assert!(stuck, "|T_hold| = W r_b μ1 exactly (w_free {w_free}): the bit must hold");
        assert_eq!(u_next, 0.0);
        assert_eq!(t, w_free / G, "the bit torque is the holding torque");
    }
}

#[test]
fn karnopp_slips_just_beyond_the_static_limit() {
    for sign in [1.0, -1.0] {
        let w_free = sign * next_up(125.0);
        assert!((w_free / G).abs() > WR * FR_MU1);
        let (t, u_next, stuck) = law(w_free, true);
        assert!(!stuck, "|T_hold| just above W r_b μ1 (w_free {w_free}): the bit must slip");
        assert!(u_next != 0.0 && t.abs() < WR * FR_MU1, "kinetic friction (μ_sb = 0.4 < μ1) applies: t = {t}");
    }
}
