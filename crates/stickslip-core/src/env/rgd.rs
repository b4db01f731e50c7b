//! The earth frame with `bit_model = rgd`: the coupled axial–torsional string with the drag
//! bit of Richard, Germay & Detournay ([`crate::rgd`]) under the top drive and a hook load.
//!
//! # Model
//! * Torsion as with the paper's bit (`block`): every node free, the top drive's inertia at
//!   the top, the drive's controller; the bit torque is the RGD law's.
//! * Axially every node of the same mesh is free ([`crate::axial`], consistent mass, Rayleigh
//!   damping `axial.alpha_per_s`, `axial.beta_s`), under gravity, and the top carries the
//!   **hook load** `H` (upward): the driller's WOB command `W_cmd` (the action) sets
//!   `H = W_s − W_cmd` (`W_s` the string's weight), through the WOB lag
//!   (`wob_time_constant_s`). The WOB on the bit is the result of the bit law, never an input.
//!   The unknowns are `z = y − y_g`, `y_g` the string hanging from its top under gravity alone
//!   (pinned at the bit, `y_g(bit) = 0`): `M z̈ + C ż + K z = (W_s − H) e_top − W e_bit`
//!   (`C y_g = 0` since `y_g` is static), so the bit's depth is `U = z_bit`.
//! * **What the surface measures**: the hook load the string hangs by, read as the top
//!   element's tension plus the top node's weight, `H_m = W_s + (EA/l)(z_1 − z_0)`, and the
//!   WOB as drillers compute it, `W_s − H_m` (the `wob` observation and `wob_n` info); in
//!   static equilibrium both equal `H` and `W`. The bit's own WOB is `bit_wob_n`. With the
//!   shared sensors (`sensors.ideal = false`, `env::sensors`) the drives act on the held samples
//!   of the surface speed and torque, and the WOB sensor samples `W_s − H_m` after each FE step:
//!   the agent's `wob` is that sensor's reading, as with the paper's bit.
//! * **ROP** is the bit's axial advance `Σ Δt U̇_{i+½}` over the interval (or the episode),
//!   per second; **MSE** is Teale's from the bit's WOB (its mean) and its torque's rotary work.
//! * **Contact losses** (bit bounce: the depth of cut below −[`crate::rgd::CONTACT_TOL_M`])
//!   are counted per interval (`contact_losses` info) and per episode.
//! * The friction noise (white or Ornstein–Uhlenbeck, `bit.noise_intensity`) acts on the
//!   wear-flat friction torque, in proportion to the contact. A formation's cutting factor
//!   scales ε (both cutting forces), its friction scales μ by `μ_sb/bit.mu_sb`.
//! * The start (at rest): the string hanging in static equilibrium with the bit on a flat
//!   bottom under the commanded WOB, not turning.
//!
//! The delay buffer: a [`BitHistory`] of `drag_bit.history_points` per lane, `8·(points + 2)`
//! bytes, allocated fallibly with the block (bounded by [`crate::rgd::MAX_HISTORY_POINTS`] and
//! counted in the batch's memory estimate).

use crate::axial::{area_m2, Hook};
use crate::bitrock::BitModel;
use crate::kernel::{LaneState, Sweep};
use crate::rgd::{axial_omega_max, rgd_law, BitHistory, LawCoefs};
use crate::{check, Error, Result};

use super::block::EnvBlock;
use super::config::EnvConfig;
use super::model::EnvModel;
use super::report::{Acc, IntervalOut};

/// The constants of the coupled string, shared by all environments of a configuration.
#[derive(Clone, Debug)]
pub(super) struct RgdEnv {
    pub sweep: Sweep,
    pub coefs: LawCoefs,
    /// the string's weight W_s, N
    pub weight_n: f64,
    /// EA/l of the top element, N/m
    pub top_ea_per_l: f64,
    /// the static `z` of every DOF under a unit WOB (the compliance below it, negated), m/N
    pub z_unit: Vec<f64>,
    /// the reference μ_sb a formation's friction is compared with
    pub mu_ref: f64,
    pub points: usize,
    pub n_blades: usize,
    /// the bit's face area π a², m²
    pub area_m2: f64,
}

/// The string's weight, N (`g` times its steel mass).
pub(super) fn string_weight_n(cfg: &EnvConfig) -> f64 {
    cfg.string.sections.iter().map(|s| s.density_kg_m3 * area_m2(s) * s.length_m).sum::<f64>() * cfg.axial.gravity_m_s2
}

impl RgdEnv {
    /// The constants, or `None` with the paper's bit.
    pub fn new(cfg: &EnvConfig) -> Result<Option<Self>> {
        if cfg.bit_model != BitModel::Rgd {
            return Ok(None);
        }
        let hook = Hook::Load { load_n: 0.0 };
        let a = cfg.axial.assemble(&cfg.string, hook);
        let damp = cfg.axial.damping(&a);
        let sweep = Sweep::new(&a.mass, &a.stiffness, &damp, cfg.dt_s);
        let d = &cfg.drag_bit;
        let coefs = LawCoefs {
            kw: d.wob_per_depth_n_m(),
            kt: d.torque_per_depth_n(),
            wf_max: d.flat_force_n(),
            tf_max: d.flat_torque_nm(),
        };
        let n = a.mass.len();
        // z under a unit WOB: a compression of 1 N through every element, z_bit = 0
        let mut z_unit = vec![0.0; n];
        let mut e = n - 1;
        for s in cfg.string.sections.iter().rev() {
            let l = s.length_m / s.n_elements as f64;
            let c = l / (cfg.axial.young_modulus_pa * area_m2(s));
            for _ in 0..s.n_elements {
                z_unit[e - 1] = z_unit[e] + c;
                e -= 1;
            }
        }
        let s0 = &cfg.string.sections[0];
        Ok(Some(RgdEnv {
            sweep,
            coefs,
            weight_n: string_weight_n(cfg),
            top_ea_per_l: cfg.axial.young_modulus_pa * area_m2(s0) / (s0.length_m / s0.n_elements as f64),
            z_unit,
            mu_ref: cfg.bit.mu_sb,
            points: d.history_points,
            n_blades: d.n_blades,
            area_m2: std::f64::consts::PI * d.bit_radius_m * d.bit_radius_m,
        }))
    }

    /// The ROP (m/s) of steady drilling at the largest WOB and speed: the reward's scale.
    pub fn rop_max(&self, cfg: &EnvConfig) -> f64 {
        let dn = (cfg.wob_max_n - self.coefs.wf_max).max(0.0) / self.coefs.kw;
        self.n_blades as f64 * dn * cfg.speed_max_rad_s / (2.0 * std::f64::consts::PI)
    }

    /// Values (f64) of state one lane adds: the axial DOFs (q, v, scratch) and the delay buffer.
    pub fn values_per_lane(&self) -> usize {
        3 * self.z_unit.len() + self.points + 2
    }
}

impl EnvConfig {
    /// The bit model's parts (always, so that a bad value is reported whichever model is on),
    /// and with `bit_model = rgd` the axial string's stability limit and the WOB range against
    /// the string's weight.
    pub(super) fn validate_bit_model(&self) -> Result<()> {
        self.drag_bit.validate()?;
        self.axial.validate()?;
        if self.bit_model != BitModel::Rgd {
            return Ok(());
        }
        // `bit` itself is checked against its rows in `validate_string_and_bit`; the drag bit
        // needs wear-flat friction on top of that (the row's note says so)
        let mu = crate::bitrock::bounds::MU_SB;
        check::within_open_low("bit.mu_sb", self.bit.mu_sb, mu.lo, mu.hi, mu.unit)?;
        let w = axial_omega_max(&self.string, &self.axial, Hook::Load { load_n: 0.0 }, &self.drag_bit)?;
        if self.dt_s >= 2.0 / w {
            return Err(Error::UnstableTimeStep { dt_s: self.dt_s, limit_s: 2.0 / w, omega_max_rad_s: w });
        }
        let ws = string_weight_n(self);
        if self.wob_max_n > ws {
            return Err(Error::invalid(
                "wob_max_n",
                self.wob_max_n,
                format!(
                    "must be at most the string's weight {ws:.0} N with bit_model = \"rgd\" (the hook load is the weight less the WOB)"
                ),
            ));
        }
        Ok(())
    }
}

/// The coupled string's lane state: the axial DOFs, the bit's rock-surface history, the
/// contact state, and whether the history failed (the bit turned a whole blade sector in one step).
#[derive(Clone)]
pub(super) struct RgdLanes<const L: usize> {
    /// z (m), v (m/s) and the sweep's scratch of every axial DOF, top to bit
    pub axial: LaneState<L>,
    pub history: Vec<BitHistory>,
    /// the bit's WOB of the last step, N
    pub wob: [f64; L],
    pub contact: [bool; L],
    pub failed: [bool; L],
}

impl<const L: usize> RgdLanes<L> {
    pub fn try_new(r: &RgdEnv) -> Result<Self> {
        let what = "the environments' axial state";
        let mut history = crate::try_with_capacity(L, "the bit's delay buffers")?;
        for _ in 0..L {
            history.push(BitHistory::new(r.points, r.n_blades, 0.0, 0.0)?);
        }
        Ok(RgdLanes {
            axial: LaneState::try_new(r.z_unit.len(), what)?,
            history,
            wob: [0.0; L],
            contact: [true; L],
            failed: [false; L],
        })
    }
    /// Lane `k` at rest: hanging in static equilibrium on a flat bottom under the WOB `wob_n`.
    pub fn rest(&mut self, r: &RgdEnv, k: usize, wob_n: f64) {
        let (q, v, _) = self.axial.parts_mut();
        for j in 0..q.len() {
            q[j][k] = wob_n * r.z_unit[j];
            v[j][k] = 0.0;
        }
        self.history[k].reset(0.0, 0.0);
        self.wob[k] = wob_n;
        self.contact[k] = true;
        self.failed[k] = false;
    }
    pub fn copy_lane_from<const M: usize>(&mut self, k: usize, src: &RgdLanes<M>, sk: usize) {
        let (q, v, _) = self.axial.parts_mut();
        for j in 0..q.len() {
            q[j][k] = src.axial.q()[j][sk];
            v[j][k] = src.axial.v()[j][sk];
        }
        self.history[k].copy_from(&src.history[sk]);
        self.wob[k] = src.wob[sk];
        self.contact[k] = src.contact[sk];
        self.failed[k] = src.failed[sk];
    }
    pub fn healthy(&self, k: usize) -> bool {
        !self.failed[k]
            && self.wob[k].is_finite()
            && self.history[k].finite()
            && self.axial.q().iter().chain(self.axial.v().iter()).all(|x| x[k].is_finite())
    }
    /// The hook load the surface measures (top element's tension plus the top node's weight), N.
    #[inline(always)]
    pub fn hook_load_n(&self, r: &RgdEnv, k: usize) -> f64 {
        let z = self.axial.q();
        r.top_ea_per_l.mul_add(z[1][k] - z[0][k], r.weight_n)
    }
}

impl<const L: usize> EnvBlock<L> {
    /// One FE step of all lanes with the drag bit (see the module docs); accumulates into `acc`.
    #[inline(always)]
    pub(super) fn fe_step_rgd(
        &mut self,
        m: &EnvModel,
        acc: &mut Acc<L>,
        mode: super::drive::DriveMode,
        gain: &[f64; L],
        z: &[f64; L],
    ) {
        let Some(r) = m.rgd.as_ref() else {
            return;
        };
        if self.rgd.is_none() {
            return;
        }
        let nb = m.n - 1;
        let na = r.sweep.n - 1;
        let dt = m.sweep.dt;
        // the surface's measurements and the drive's torque, as with the paper's bit
        let [omega_td, t_pipe, tm] = self.drive_step(m, mode, gain);
        let xi = self.noise.torque(m, z);
        let Some(lanes) = self.rgd.as_mut() else {
            return;
        };
        // the depth of cut per blade from the bit's depth and angle now
        let mut dn = [0.0; L];
        for k in 0..L {
            let phi = self.string.state.q()[nb][k];
            dn[k] = lanes.axial.q()[na][k] - lanes.history[k].surface(phi);
        }
        let v_free = {
            let (q, v, y) = self.string.state.parts_mut();
            m.sweep.forward(q, v, y, Some(&tm))
        };
        // the top's load W_s − H = the lagged WOB command
        let va_free = {
            let (q, v, y) = lanes.axial.parts_mut();
            r.sweep.forward(q, v, y, Some(&self.axial.wob))
        };
        let (gt, ga) = (m.sweep.g, r.sweep.g);
        let mut vbit = [0.0; L];
        let mut vax = [0.0; L];
        let mut torque = [0.0; L];
        let mut ddepth = [0.0; L];
        let mut lost = [0u64; L];
        for k in 0..L {
            let c = self.formation.cut_scale[k];
            let mu = self.formation.fr[k].mu_sb() / r.mu_ref;
            let coefs = LawCoefs {
                kw: c * r.coefs.kw,
                kt: c * r.coefs.kt,
                wf_max: r.coefs.wf_max,
                tf_max: mu * r.coefs.tf_max,
            };
            let law = rgd_law(&coefs, dn[k], v_free[k], va_free[k], gt, ga, xi[k]);
            vbit[k] = law.omega_next;
            vax[k] = law.v_next;
            torque[k] = law.torque_nm;
            lanes.wob[k] = law.wob_n;
            self.string.stuck[k] = law.stuck;
            lost[k] = (lanes.contact[k] && !law.contact) as u64;
            lanes.contact[k] = law.contact;
            ddepth[k] = dt * law.v_next;
        }
        {
            let (q, v, y) = self.string.state.parts_mut();
            m.sweep.back(q, v, y, vbit);
        }
        {
            let (q, v, y) = lanes.axial.parts_mut();
            r.sweep.back(q, v, y, vax);
        }
        for k in 0..L {
            let (phi, u) = (self.string.state.q()[nb][k], lanes.axial.q()[na][k]);
            if lanes.history[k].advance(phi, u).is_err() {
                lanes.failed[k] = true;
            }
        }
        acc.add_depth(&omega_td, &t_pipe, &tm, &vbit, &torque, &self.string.stuck, &lanes.wob, &ddepth, dt);
        for k in 0..L {
            acc.contact_losses[k] += lost[k];
        }
        // the WOB sensor reads the surface's WOB: the weight less the measured hook load
        let surface = m.sensors.shared.then(|| std::array::from_fn(|k| r.weight_n - lanes.hook_load_n(r, k)));
        self.end_step(m, &tm, surface.as_ref());
    }

    /// What the interval reports with the drag bit: the surface's hook load and WOB, the bit's
    /// mean WOB and MSE from it.
    pub(super) fn finish_rgd(&self, m: &EnvModel, acc: &Acc<L>, out: &mut [IntervalOut; L]) {
        let (Some(r), Some(lanes)) = (m.rgd.as_ref(), self.rgd.as_ref()) else {
            return;
        };
        for k in 0..L {
            let o = &mut out[k];
            let hook = lanes.hook_load_n(r, k);
            let w_bit = acc.wob_sum[k] / acc.n;
            o.hook_load_n = hook;
            o.wob = r.weight_n - hook;
            o.bit_wob_n = w_bit;
            let depth = acc.depth[k];
            o.mse_pa = if depth > 0.0 { w_bit / r.area_m2 + acc.e_rot[k] / (r.area_m2 * depth) } else { f64::INFINITY };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::block::warm_up;
    use super::super::config::ResetSpec;
    use super::*;
    use crate::model::{Frame, StringModel, Tridiag};

    /// ½ vᵀMv + ½ q_aᵀ K q_b
    fn stored(m: &Tridiag, k: &Tridiag, v: &[f64], qa: &[f64], qb: &[f64]) -> f64 {
        0.5 * m.quad(v, v) + 0.5 * k.quad(qa, qb)
    }

    fn lane(x: &[[f64; 1]]) -> Vec<f64> {
        x.iter().map(|r| r[0]).collect()
    }

    /// The work of the top drive and of the hook's load on the string equals the change of its
    /// kinetic and strain energy, the Rayleigh damping and the bit's dissipation `T Ω + W U̇`,
    /// step by step to round-off (the central difference's discrete identity
    /// `E_{i+½} − E_{i−½} + Δt v_cᵀ C v_c = Δt f_i·v_c`, `E = ½vᵀMv + ½q_iᵀK q_{i+1}`), over a
    /// run with stick phases, bounces and friction noise: the forces the law reports are the
    /// forces that moved the string, in both chains.
    #[test]
    fn energy_balance_closes_in_the_env_frame() {
        let mut cfg = EnvConfig { bit_model: BitModel::Rgd, wob_min_n: 40e3, wob_max_n: 140e3, ..EnvConfig::default() };
        cfg.bit.noise_intensity = 2.0e5;
        let m = EnvModel::new(&cfg).unwrap();
        let (mut b, _) = warm_up(&m, &ResetSpec::new(3, [-1.0, 1.0], m.friction())).unwrap();
        let sm = StringModel::new(
            &cfg.string,
            cfg.alpha_per_s,
            cfg.beta_s,
            cfg.dt_s,
            Frame::FreeTop { inertia_kg_m2: cfg.drive.inertia_kg_m2 },
        )
        .unwrap();
        let am = cfg.axial.assemble(&cfg.string, Hook::Load { load_n: 0.0 });
        let ca = cfg.axial.damping(&am);
        let dt = cfg.dt_s;
        let mode = cfg.drive.mode;
        let mut rng = crate::kernel::LaneRng::<1>::new(11, 0);
        let (mut work_in, mut d_e, mut damping, mut bit) = (0.0, 0.0, 0.0, 0.0);
        let (mut resid, mut scale) = (0.0f64, 0.0f64);
        let (mut stuck, mut bounced) = (0, 0u64);
        for i in 0..20_000 {
            let z = if i % 2 == 0 { rng.normal_pair().0 } else { rng.normal_pair().1 };
            let (q0, v0) = (lane(b.string.state.q()), lane(b.string.state.v()));
            let l = b.rgd.as_ref().unwrap();
            let (y0, u0) = (lane(l.axial.q()), lane(l.axial.v()));
            let top_load = b.axial.wob[0];
            let mut acc = Acc::<1>::new();
            let gain = b.cmd.gain;
            b.fe_step_rgd(&m, &mut acc, mode, &gain, &z);
            let l = b.rgd.as_ref().unwrap();
            let (q1, v1) = (lane(b.string.state.q()), lane(b.string.state.v()));
            let (y1, u1) = (lane(l.axial.q()), lane(l.axial.v()));
            let (tm, t, w) = (acc.tm_sum[0], acc.bt_sum[0], l.wob[0]);
            stuck += b.string.stuck[0] as usize;
            bounced += acc.contact_losses[0];
            let qm: Vec<f64> = q0.iter().zip(&v0).map(|(q, v)| q - dt * v).collect();
            let ym: Vec<f64> = y0.iter().zip(&u0).map(|(q, v)| q - dt * v).collect();
            let et = stored(&sm.mass, &sm.stiffness, &v1, &q0, &q1) - stored(&sm.mass, &sm.stiffness, &v0, &qm, &q0);
            let ea = stored(&am.mass, &am.stiffness, &u1, &y0, &y1) - stored(&am.mass, &am.stiffness, &u0, &ym, &y0);
            let vc: Vec<f64> = v0.iter().zip(&v1).map(|(a, c)| 0.5 * (a + c)).collect();
            let uc: Vec<f64> = u0.iter().zip(&u1).map(|(a, c)| 0.5 * (a + c)).collect();
            let dt_ = dt * sm.damping.quad(&vc, &vc);
            let da = dt * ca.quad(&uc, &uc);
            let (nt, na) = (vc.len() - 1, uc.len() - 1);
            let win = dt * (tm * vc[0] + top_load * uc[0]);
            let wbit = dt * (t * vc[nt] + w * uc[na]);
            resid = resid.max((et + ea + dt_ + da + wbit - win).abs());
            scale = scale.max(
                stored(&sm.mass, &sm.stiffness, &v1, &q0, &q1).abs()
                    + stored(&am.mass, &am.stiffness, &u1, &y0, &y1).abs(),
            );
            work_in += win;
            d_e += et + ea;
            damping += dt_ + da;
            bit += wbit;
        }
        let imb = work_in - (d_e + damping + bit);
        println!(
            "work in {work_in:.6e} J = dE {d_e:.6e} + damping {damping:.6e} + bit {bit:.6e}; imbalance {imb:.3e} J; \
             max step residual {:.2e} of max E; stuck steps {stuck}, contact losses {bounced}",
            resid / scale
        );
        assert!(resid <= 1e-9 * scale, "step residual {:e}", resid / scale);
        assert!(imb.abs() <= 1e-9 * work_in.abs().max(scale), "imbalance {imb:e} J");
        assert!(stuck > 0 && bounced > 0, "the run must include stick phases and bounces");
        assert!(bit > 0.5 * work_in && damping > 0.0, "the bit dissipates most of the work");
    }
}
