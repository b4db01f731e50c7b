//! `L` coupled sample paths of [`Rgd`] stepped side by side (the Monte Carlo's lane kernel,
//! [`crate::rgd_mc`]).
//!
//! Both chains (torsion and axial) are swept for all lanes at once ([`Chain::forward_lanes`],
//! [`Chain::back_lanes`]: `[f64; L]` per DOF, so the loops over lanes are SIMD loops), and so is
//! the bit law ([`rgd_law_lanes`]: every branch of [`super::rgd_law`] computed in every lane and
//! the lane's own selected, with no branch); the delay buffer ([`BitHistory`], one per lane) runs
//! lane by lane. Every lane does exactly the floating-point operations of [`Rgd::advance`], in the
//! same order (the same stream, the same sweeps, the same law and history), so lane `k` of a block started at
//! sample `s0` is the scalar path of sample `s0 + k` bit for bit, whatever `L` and the SIMD path
//! (tested: `tests/rgd_mc.rs`).
//!
//! Memory: the two chains' state (3 arrays of `[f64; L]` per DOF each) and one delay buffer of
//! `8·(history_points + 2)` bytes per active lane ([`super::DragBit::history_bytes`], at most
//! 8 MiB by [`super::MAX_HISTORY_POINTS`]), all allocated fallibly.
#![allow(clippy::needless_range_loop)] // lane loops index several arrays at once

use super::{BitHistory, LawCoefs, Rgd, CONTACT_TOL_M};
use crate::axial::Chain;
use crate::kernel::{LaneRng, LaneState};
use crate::{try_with_capacity, Error, Result};

/// `L` coupled sample paths, the first `active` of them real (the others are stepped by the
/// sweeps, never recorded, and carry no delay buffer).
pub struct RgdBlock<const L: usize> {
    torsion: LaneState<L>,
    axial: LaneState<L>,
    history: Vec<BitHistory>,
    rng: LaneRng<L>,
    spare: [f64; L],
    active: usize,
    /// steps taken
    pub step: u64,
}

/// What one step of a block reports, per lane, at the step's start `t_i` (speeds at `i−½`):
/// what [`Rgd::advance`]'s [`super::RgdStep`] holds, and the twist at the bit before the step.
#[derive(Clone, Copy, Debug)]
pub struct LaneStep<const L: usize> {
    pub law: LawLanes<L>,
    /// the string's twist at the bit q_bit,i, rad
    pub bit_twist_rad: [f64; L],
    /// Ω_{i−½}, rad/s
    pub bit_speed_rad_s: [f64; L],
    /// U̇_{i−½} (down), m/s
    pub bit_axial_speed_m_s: [f64; L],
    /// U_i, m
    pub bit_depth_m: [f64; L],
    /// d = n d_n, m
    pub depth_of_cut_m: [f64; L],
}

fn set_lanes<const L: usize>(s: &mut LaneState<L>, q0: &[f64], v0: &[f64]) {
    let (q, v, _) = s.parts_mut();
    for j in 0..q.len() {
        q[j] = [q0[j]; L];
        v[j] = [v0[j]; L];
    }
}

impl<const L: usize> RgdBlock<L> {
    /// Lanes `0..active` start from `t`'s state (its string, its delay buffer, its step), lane
    /// `k` drawing its friction noise from stream `(seed, first_sample + k)`: what
    /// `t.clone()` after `set_stream(seed, first_sample + k)` would step. Allocated fallibly.
    pub fn try_new(t: &Rgd, seed: u64, first_sample: u64, active: usize) -> Result<Self> {
        let active = active.min(L);
        let what = "the Monte Carlo's string state";
        let mut torsion = LaneState::try_new(t.torsion.n, what)?;
        set_lanes(&mut torsion, &t.q, &t.vq);
        let mut axial = LaneState::try_new(t.axial.n, what)?;
        set_lanes(&mut axial, &t.y, &t.vy);
        let mut history = try_with_capacity(active, "the bit's delay buffers")?;
        for _ in 0..active {
            history.push(t.history.try_clone()?);
        }
        Ok(RgdBlock {
            torsion,
            axial,
            history,
            rng: LaneRng::new(seed, first_sample),
            spare: [0.0; L],
            active,
            step: t.step,
        })
    }

    /// The twist at the bit q_bit of every lane, rad.
    #[inline(always)]
    pub fn bit_twist(&self) -> [f64; L] {
        *self.torsion.q().last().expect("a DOF")
    }

    /// Whether every value of lane `k`'s state is finite.
    pub fn finite(&self, k: usize) -> bool {
        let (t, a) = (&self.torsion, &self.axial);
        t.q().iter().chain(t.v()).chain(a.q()).chain(a.v()).all(|x| x[k].is_finite())
            && self.history.get(k).is_none_or(BitHistory::finite)
    }

    /// Advance every lane by one time step of `t`'s model (the template the block started from).
    /// An error (a lane's bit no longer finite, or the bit turned a whole blade sector in one
    /// step) is the first active lane's.
    #[inline(always)]
    pub fn advance(&mut self, t: &Rgd) -> Result<LaneStep<L>> {
        let (nt, na) = (t.torsion.n, t.axial.n);
        let (nbt, nba) = (nt - 1, na - 1);
        let time = self.step as f64 * t.dt;
        let (hook, omega) = (t.hook_speed_m_s, t.omega);
        let mut phi = [0.0; L];
        let mut u = [0.0; L];
        {
            let (qb, yb) = (&self.torsion.q()[nbt], &self.axial.q()[nba]);
            for k in 0..L {
                phi[k] = omega.mul_add(time, -qb[k]);
                u[k] = hook.mul_add(time, yb[k]);
            }
        }
        let mut dn = [0.0; L];
        for (k, h) in self.history.iter().enumerate() {
            dn[k] = u[k] - h.surface(phi[k]);
        }
        let mut xi = [0.0; L];
        if t.noise_amp > 0.0 {
            let z = if self.step.is_multiple_of(2) {
                let (z, s) = self.rng.normal_pair();
                self.spare = s;
                z
            } else {
                self.spare
            };
            for k in 0..L {
                xi[k] = t.noise_amp * z[k];
            }
        }
        let mut out = LaneStep {
            law: LawLanes::default(),
            bit_twist_rad: self.torsion.q()[nbt],
            bit_speed_rad_s: [0.0; L],
            bit_axial_speed_m_s: [0.0; L],
            bit_depth_m: u,
            depth_of_cut_m: [0.0; L],
        };
        {
            let (vq, vy) = (&self.torsion.v()[nbt], &self.axial.v()[nba]);
            for k in 0..L {
                out.bit_speed_rad_s[k] = omega - vq[k];
                out.bit_axial_speed_m_s[k] = hook + vy[k];
                out.depth_of_cut_m[k] = t.n_blades * dn[k];
            }
        }
        let vq_free = sweep_forward(&t.torsion, &mut self.torsion, &t.zero_t);
        let vy_free = sweep_forward(&t.axial, &mut self.axial, &t.axial_load_n);
        let mut om_free = [0.0; L];
        let mut v_free = [0.0; L];
        for k in 0..L {
            om_free[k] = omega - vq_free[k];
            v_free[k] = hook + vy_free[k];
        }
        out.law = rgd_law_lanes(&t.coefs, &dn, &om_free, &v_free, t.torsion.g, t.axial.g, &xi);
        let mut wt = [0.0; L];
        let mut wa = [0.0; L];
        for k in 0..L {
            wt[k] = omega - out.law.omega_next[k];
            wa[k] = out.law.v_next[k] - hook;
        }
        sweep_back(&t.torsion, &mut self.torsion, wt);
        sweep_back(&t.axial, &mut self.axial, wa);
        self.step += 1;
        let time = self.step as f64 * t.dt;
        let (qb, yb) = (&self.torsion.q()[nbt], &self.axial.q()[nba]);
        for k in 0..self.active {
            if !(qb[k].is_finite() && yb[k].is_finite()) {
                return Err(Error::Diverged {
                    time_s: time,
                    detail: "the bit's twist or axial displacement is no longer finite".into(),
                });
            }
        }
        for (k, h) in self.history.iter_mut().enumerate() {
            h.advance(omega.mul_add(time, -qb[k]), hook.mul_add(time, yb[k]))?;
        }
        Ok(out)
    }
}

#[inline(always)]
fn sweep_forward<const L: usize>(c: &Chain, s: &mut LaneState<L>, f: &[f64]) -> [f64; L] {
    let (q, v, y) = s.parts_mut();
    c.forward_lanes(q, v, f, y)
}

#[inline(always)]
fn sweep_back<const L: usize>(c: &Chain, s: &mut LaneState<L>, vbit: [f64; L]) {
    let (q, v, y) = s.parts_mut();
    c.back_lanes(q, v, y, vbit)
}

/// What the bit law decides for one step of `L` lanes: [`super::LawOut`]'s fields, lane by lane.
#[derive(Clone, Copy, Debug)]
pub struct LawLanes<const L: usize> {
    /// bit torque T (resisting), N·m
    pub torque_nm: [f64; L],
    /// weight on bit W, N
    pub wob_n: [f64; L],
    /// the bit's new rotary speed Ω_{i+½}, rad/s, and axial speed U̇_{i+½} (down), m/s
    pub omega_next: [f64; L],
    pub v_next: [f64; L],
    pub contact: [bool; L],
    pub stuck: [bool; L],
}

impl<const L: usize> Default for LawLanes<L> {
    fn default() -> Self {
        LawLanes {
            torque_nm: [0.0; L],
            wob_n: [0.0; L],
            omega_next: [0.0; L],
            v_next: [0.0; L],
            contact: [false; L],
            stuck: [false; L],
        }
    }
}

/// [`super::rgd_law`] of `L` lanes without branches: each lane computes every case of the law
/// (off bottom; cutting with the flats in full contact, holding, or lifted; slipping or stuck) by
/// the scalar law's own operations, then selects its case, so every lane's result has the
/// scalar law's bits (selects and comparisons are exact) and the loop is a SIMD loop.
#[inline(always)]
pub fn rgd_law_lanes<const L: usize>(
    c: &LawCoefs,
    dn: &[f64; L],
    om_free: &[f64; L],
    v_free: &[f64; L],
    gt: f64,
    ga: f64,
    xi: &[f64; L],
) -> LawLanes<L> {
    let mut o = LawLanes::default();
    let flats = c.wf_max > 0.0;
    for k in 0..L {
        let off = dn[k] < -CONTACT_TOL_M;
        let d = dn[k].max(0.0);
        let wc = c.kw * d;
        let tc = c.kt * d;
        let vg = v_free[k] / ga;
        let hold = vg - wc;
        let (full, rest) = (hold > c.wf_max, hold >= 0.0);
        let wf = if full {
            c.wf_max
        } else if rest {
            hold
        } else {
            0.0
        };
        let v_full = (-ga).mul_add(wc + c.wf_max, v_free[k]);
        let v_lift = (-ga).mul_add(wc, v_free[k]);
        let v_cut = if full {
            v_full
        } else if rest {
            0.0
        } else {
            v_lift
        };
        let tf = if flats { (wf / c.wf_max) * (c.tf_max + xi[k]) } else { 0.0 };
        let t_slip = tc + tf;
        let om_slip = (-gt).mul_add(t_slip, om_free[k]);
        let slip = om_slip > 0.0;
        // stuck: held at Ω = 0, no cutting, axially at rest on the rock or lifting off
        let w_stuck = vg.max(0.0);
        let t_stuck = om_free[k] / gt;
        let v_stuck = if w_stuck > 0.0 { 0.0 } else { v_free[k] };
        o.torque_nm[k] = if off {
            0.0
        } else if slip {
            t_slip
        } else {
            t_stuck
        };
        o.wob_n[k] = if off {
            0.0
        } else if slip {
            wc + wf
        } else {
            w_stuck
        };
        o.omega_next[k] = if off {
            om_free[k]
        } else if slip {
            om_slip
        } else {
            0.0
        };
        o.v_next[k] = if off {
            v_free[k]
        } else if slip {
            v_cut
        } else {
            v_stuck
        };
        o.contact[k] = !off;
        o.stuck[k] = !off & !slip;
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rgd::{rgd_law, DragBit};

    /// The lane law gives the scalar law's bits in every lane, over inputs that reach every case
    /// (off bottom, the flats in full contact, holding, lifted; slipping and stuck), with and
    /// without wear flats.
    #[test]
    fn the_lane_law_is_the_scalar_law_in_every_lane() {
        let d = DragBit::default();
        let mut rng = crate::kernel::LaneRng::<8>::new(5, 0);
        let mut cases = [0usize; 4];
        for flats in [true, false] {
            let c = LawCoefs {
                kw: d.wob_per_depth_n_m(),
                kt: d.torque_per_depth_n(),
                wf_max: if flats { d.flat_force_n() } else { 0.0 },
                tf_max: if flats { d.flat_torque_nm() } else { 0.0 },
            };
            let (gt, ga) = (2.0e-6, 1.5e-9);
            for _ in 0..20_000 {
                let (z0, z1) = rng.normal_pair();
                let (z2, z3) = rng.normal_pair();
                let mut dn = [0.0; 8];
                let mut om = [0.0; 8];
                let mut v = [0.0; 8];
                let mut xi = [0.0; 8];
                for k in 0..8 {
                    dn[k] = 2e-4 * z0[k];
                    om[k] = 0.05 + 0.2 * z1[k];
                    v[k] = 1e-4 * z2[k];
                    xi[k] = 3e3 * z3[k];
                }
                let o = rgd_law_lanes(&c, &dn, &om, &v, gt, ga, &xi);
                for k in 0..8 {
                    let s = rgd_law(&c, dn[k], om[k], v[k], gt, ga, xi[k]);
                    let bits = |x: f64| x.to_bits();
                    assert_eq!(
                        (bits(o.torque_nm[k]), bits(o.wob_n[k]), bits(o.omega_next[k]), bits(o.v_next[k])),
                        (bits(s.torque_nm), bits(s.wob_n), bits(s.omega_next), bits(s.v_next)),
                        "lane {k}: {dn:?} {om:?} {v:?}"
                    );
                    assert_eq!((o.contact[k], o.stuck[k]), (s.contact, s.stuck));
                    cases[if !s.contact {
                        0
                    } else if s.stuck {
                        1
                    } else if s.v_next == 0.0 {
                        2
                    } else {
                        3
                    }] += 1;
                }
            }
        }
        println!("off bottom, stuck, slipping at rest axially, slipping and moving: {cases:?}");
        assert!(cases.iter().all(|&n| n > 1000), "every case is reached: {cases:?}");
    }
}
