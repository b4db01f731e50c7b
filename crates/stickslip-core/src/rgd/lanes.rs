//! `L` coupled sample paths of [`Rgd`] stepped side by side (the Monte Carlo's lane kernel,
//! [`crate::rgd_mc`]).
//!
//! Both chains (torsion and axial) are swept for all lanes at once ([`Chain::forward_lanes`],
//! [`Chain::back_lanes`]: `[f64; L]` per DOF, so the loops over lanes are SIMD loops); the bit
//! law ([`rgd_law`]) and the delay buffer ([`BitHistory`], one per lane) run lane by lane. Every
//! lane does exactly the floating-point operations of [`Rgd::advance`], in the same order (the
//! same stream, the same sweeps, the same law and history), so lane `k` of a block started at
//! sample `s0` is the scalar path of sample `s0 + k` bit for bit, whatever `L` and the SIMD path
//! (tested: `tests/rgd_mc.rs`).
//!
//! Memory: the two chains' state (3 arrays of `[f64; L]` per DOF each) and one delay buffer of
//! `8·(history_points + 2)` bytes per active lane ([`super::DragBit::history_bytes`], at most
//! 8 MiB by [`super::MAX_HISTORY_POINTS`]), all allocated fallibly.
#![allow(clippy::needless_range_loop)] // lane loops index several arrays at once

use super::{rgd_law, BitHistory, LawOut, Rgd};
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
    pub law: [LawOut; L],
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
            law: [LawOut::default(); L],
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
        let (gt, ga) = (t.torsion.g, t.axial.g);
        let mut wt = [0.0; L];
        let mut wa = [0.0; L];
        for k in 0..L {
            let law = rgd_law(&t.coefs, dn[k], omega - vq_free[k], hook + vy_free[k], gt, ga, xi[k]);
            wt[k] = omega - law.omega_next;
            wa[k] = law.v_next - hook;
            out.law[k] = law;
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
