//! The coupled axial–torsional string with the drag-bit law of Richard, Germay
//! & Detournay (J. Sound Vib. 305, 2007; after Detournay & Defourny 1992), in
//! the paper's frame, one sample path. An option beside the paper's bit-rock
//! law ([`crate::bitrock`]); see `docs/rgd.md`.
//!
//! # Frame
//! Torsion as in [`crate::sim`]: the top is clamped, the rock turns at ω, `q`
//! is the twist; the bit's rotary speed (relative to the rock) is
//! `Ω = ω − q̇_bit` and its angle `Φ = ωt − q_bit`. Axially the hook is
//! [`Hook::Speed`] (DOFs relative to the top moving at `V₀`, the bit's depth
//! `U = V₀t + y_bit`) or [`Hook::Load`] (absolute DOFs, `U = y_bit`), see
//! [`crate::axial`]. Both strings share the torsional mesh.
//!
//! # Bit law
//! With `n` blades, the depth of cut per blade is `d_n = U(t) − U(t − t_n)`,
//! `t_n` the state-dependent delay in which the bit turned one blade sector,
//! `Φ(t) − Φ(t − t_n) = 2π/n`; the depth of cut per revolution is `d = n d_n`.
//! Cutting: `W_c = aζε d`, `T_c = ½a²ε d`. Wear-flat contact: `W_f ≤ n a ℓ σ`,
//! `T_f = ½μγa W_f`. The history is kept as the rock surface under the blades
//! against angle ([`BitHistory`]): in contact this is exactly `U(t − t_n)`;
//! after a bounce a blade meets the surface the last cutting pass left.
//!
//! Each step (explicit in `d_n`, set-valued where the law is, Karnopp-style,
//! so that stick and rest are exact, without chatter):
//! * `d_n < −δ` (δ = [`CONTACT_TOL_M`]): no contact (bit bounce): `W = T = 0`.
//! * otherwise, rotating: `W_c`, `T_c` from `max(d_n, 0)`; the flats carry
//!   `W_f = n a ℓ σ` while the bit advances, the force that holds it
//!   (`U̇ = 0`) when that is in `[0, n a ℓ σ]`, or 0 when the cutting force
//!   alone lifts it. `T = T_c + T_f`, with the white-noise torque `ξ` on the
//!   friction term (`T_f = (W_f / n a ℓ σ)(½μγa·n a ℓ σ + ξ)`).
//! * if that torque would stop the bit within the step (`Ω_{i+½} ≤ 0`), it is
//!   stuck: `Ω_{i+½} = 0` exactly, the torque is the one that holds it, no
//!   cutting; axially it rests on the rock (`U̇ = 0` with `W ≥ 0`) or lifts off
//!   (`W = 0`). The bit never turns backwards in contact.

use std::sync::atomic::AtomicBool;

pub mod lanes;

use crate::axial::{area_m2, AxialString, Chain, Hook};
use crate::kernel::LaneRng;
use crate::model::{max_eigenvalue, white_noise_amplitude, Frame, StringModel};
use crate::sim::Params;
use crate::{check, try_vec, try_with_capacity, Error, Result};

/// The largest history (rock surface) grid of one blade sector, points (8 MB per lane).
pub const MAX_HISTORY_POINTS: usize = 1 << 20;
/// Contact holds while `d_n ≥ −CONTACT_TOL_M`, m: round-off of the bit depth
/// (about 1e-16 of it) must not read as a lift-off while the bit rests.
pub const CONTACT_TOL_M: f64 = 1.0e-9;
/// The most blades accepted.
pub const MAX_BLADES: usize = 64;

/// The drag bit of Richard, Germay & Detournay (2007). Defaults ([`DragBit::default`]):
/// a 12¼-inch (a = 0.1556 m) four-bladed bit in a rock of ε = 60 MPa.
#[derive(Clone, Debug, PartialEq)]
pub struct DragBit {
    /// n: number of blades (cutters around the bit).
    pub n_blades: usize,
    /// a: bit radius, m.
    pub bit_radius_m: f64,
    /// ε: intrinsic specific energy of the rock, Pa.
    pub intrinsic_specific_energy_pa: f64,
    /// ζ: ratio of the vertical to the horizontal cutting force on a cutter, -.
    pub cutting_force_ratio: f64,
    /// ℓ: wear-flat length of one blade, m.
    pub wear_flat_length_m: f64,
    /// σ: contact stress on the wear flats, Pa.
    pub contact_stress_pa: f64,
    /// μ: friction coefficient at the wear flats, -.
    pub friction_coefficient: f64,
    /// γ: bit geometry factor of the friction torque, -.
    pub bit_geometry_factor: f64,
    /// Points of the rock-surface history in one blade sector 2π/n (memory:
    /// 8·(points + 2) bytes per sample).
    pub history_points: usize,
}

impl Default for DragBit {
    fn default() -> Self {
        DragBit {
            n_blades: 4,
            bit_radius_m: 0.1556,
            intrinsic_specific_energy_pa: 60.0e6,
            cutting_force_ratio: 0.6,
            wear_flat_length_m: 1.2e-3,
            contact_stress_pa: 60.0e6,
            friction_coefficient: 0.6,
            bit_geometry_factor: 1.0,
            history_points: 4096,
        }
    }
}

/// [`DragBit`]'s ranges: rows of [`crate::env::FIELD_BOUNDS`].
pub mod bounds {
    use super::{MAX_BLADES, MAX_HISTORY_POINTS};
    use crate::bounds::FieldBound as F;

    const fn b(field: &'static str, lo: f64, hi: f64, unit: &'static str) -> F {
        F::new("DragBit", field, lo, hi, unit)
    }
    pub const N_BLADES: F = b("n_blades", 1.0, MAX_BLADES as f64, "-").also("an integer");
    /// The real-valued fields, in [`super::DragBit`]'s order.
    pub const REAL: [F; 7] = [
        b("bit_radius_m", 0.0, 5.0, "m").open_low(),
        b("intrinsic_specific_energy_pa", 0.0, 1e10, "Pa").open_low(),
        b("cutting_force_ratio", 0.0, 10.0, "-"),
        b("wear_flat_length_m", 0.0, 1.0, "m"),
        b("contact_stress_pa", 0.0, 1e10, "Pa"),
        b("friction_coefficient", 0.0, 10.0, "-"),
        b("bit_geometry_factor", 0.0, 10.0, "-"),
    ];
    pub const HISTORY_POINTS: F = b("history_points", 2.0, MAX_HISTORY_POINTS as f64, "-")
        .also("an integer (the delay buffer takes 8*(points+2) bytes per sample)");
}

impl DragBit {
    pub fn validate(&self) -> Result<()> {
        use bounds::*;
        N_BLADES.check_count(&N_BLADES.path(), self.n_blades)?;
        let values = [
            self.bit_radius_m,
            self.intrinsic_specific_energy_pa,
            self.cutting_force_ratio,
            self.wear_flat_length_m,
            self.contact_stress_pa,
            self.friction_coefficient,
            self.bit_geometry_factor,
        ];
        for (b, v) in REAL.iter().zip(values) {
            b.check(v)?;
        }
        HISTORY_POINTS.check_count(&HISTORY_POINTS.path(), self.history_points)
    }

    /// `n a ζ ε`: WOB per metre of depth of cut per blade, N/m.
    pub fn wob_per_depth_n_m(&self) -> f64 {
        self.n_blades as f64 * self.bit_radius_m * self.cutting_force_ratio * self.intrinsic_specific_energy_pa
    }
    /// `½ n a² ε`: torque per metre of depth of cut per blade, N·m/m.
    pub fn torque_per_depth_n(&self) -> f64 {
        0.5 * self.n_blades as f64 * self.bit_radius_m * self.bit_radius_m * self.intrinsic_specific_energy_pa
    }
    /// The wear flats' full contact force `n a ℓ σ`, N.
    pub fn flat_force_n(&self) -> f64 {
        self.n_blades as f64 * self.bit_radius_m * self.wear_flat_length_m * self.contact_stress_pa
    }
    /// The friction torque at full contact `½ μ γ a n a ℓ σ`, N·m.
    pub fn flat_torque_nm(&self) -> f64 {
        0.5 * self.friction_coefficient * self.bit_geometry_factor * self.bit_radius_m * self.flat_force_n()
    }
    /// The delay buffer's memory per sample (lane), bytes.
    pub fn history_bytes(&self) -> usize {
        8 * (self.history_points + 2)
    }
}

/// The rock surface under the blades against the bit's angle: a ring over one
/// blade sector `2π/n` on a grid of `N` points (`N + 2` slots, so that the
/// surface one sector back is still there while the current pass writes).
/// When the bit's angle first passes a grid point, the surface there becomes
/// `max(U at that angle, the surface one sector back)` (the deepest cut).
/// [`BitHistory::surface`] is the surface ahead of a blade at angle `Φ`: one
/// sector back at the bit's furthest angle (the delay of RGD), its own trace
/// where the bit has turned back (off bottom).
#[derive(Clone, Debug)]
pub struct BitHistory {
    n: i64,
    dtheta: f64,
    ring: Vec<f64>,
    jmax: i64,
    /// the ring slot of `jmax` (`jmax mod (N + 2)`; the slot of `jmax − N` is this + 2)
    jslot: usize,
    last_phi: f64,
    last_u: f64,
}

impl BitHistory {
    /// A flat bottom at depth `u0` (m), the bit at angle `phi0` (rad); allocated fallibly.
    pub fn new(points: usize, n_blades: usize, phi0: f64, u0: f64) -> Result<Self> {
        let dtheta = 2.0 * std::f64::consts::PI / n_blades as f64 / points as f64;
        let ring = try_vec(points + 2, u0, "the bit's delay buffer (drag_bit.history_points)")?;
        Ok(BitHistory {
            n: points as i64,
            dtheta,
            ring,
            jmax: (phi0 / dtheta).floor() as i64,
            jslot: ((phi0 / dtheta).floor() as i64).rem_euclid(points as i64 + 2) as usize,
            last_phi: phi0,
            last_u: u0,
        })
    }

    /// Back to a flat bottom at depth `u0` (m), the bit at angle `phi0` (rad), in place.
    pub fn reset(&mut self, phi0: f64, u0: f64) {
        self.ring.fill(u0);
        self.jmax = (phi0 / self.dtheta).floor() as i64;
        self.jslot = self.jmax.rem_euclid(self.n + 2) as usize;
        self.last_phi = phi0;
        self.last_u = u0;
    }

    /// Copy `src` (of the same number of points and blades) into `self`, in place.
    pub fn copy_from(&mut self, src: &BitHistory) {
        self.ring.copy_from_slice(&src.ring);
        (self.n, self.dtheta, self.jmax, self.jslot, self.last_phi, self.last_u) =
            (src.n, src.dtheta, src.jmax, src.jslot, src.last_phi, src.last_u);
    }

    /// A copy of `self`, allocated fallibly (an out-of-memory error naming the buffer, not an abort).
    pub fn try_clone(&self) -> Result<Self> {
        let ring = try_vec(self.ring.len(), 0.0, "the bit's delay buffer (drag_bit.history_points)")?;
        let mut h = BitHistory { ring, ..*self };
        h.copy_from(self);
        Ok(h)
    }

    /// Whether the recorded surface and the last position are finite.
    pub fn finite(&self) -> bool {
        self.last_phi.is_finite() && self.last_u.is_finite()
    }

    /// The rock surface of steady drilling: the bit at angle `phi0` (rad) and depth `u0` (m),
    /// having advanced `slope_m_rad` metres per radian of bit rotation (V₀/Ω₀), so that the
    /// surface one sector back is `u0 − slope·2π/n` (allocated fallibly).
    pub fn steady(points: usize, n_blades: usize, phi0: f64, u0: f64, slope_m_rad: f64) -> Result<Self> {
        let mut h = Self::new(points, n_blades, phi0, u0)?;
        let m = h.n + 2;
        for p in h.jmax - h.n - 1..=h.jmax {
            h.ring[p.rem_euclid(m) as usize] = slope_m_rad.mul_add(p as f64 * h.dtheta - phi0, u0);
        }
        Ok(h)
    }

    /// The latest grid point cut at the same angle within the sector as `p` (≤ the furthest).
    #[inline(always)]
    fn latest(&self, p: i64) -> i64 {
        p + self.n * (self.jmax - p).div_euclid(self.n)
    }

    #[inline(always)]
    fn at(&self, p: i64) -> f64 {
        self.ring[p.rem_euclid(self.n + 2) as usize]
    }

    /// The rock surface ahead of a blade at angle `phi`, m (depth, downwards).
    #[inline(always)]
    pub fn surface(&self, phi: f64) -> f64 {
        let x = phi / self.dtheta;
        let j = x.floor();
        let frac = x - j;
        let j = j as i64;
        let (h0, h1) = if j == self.jmax {
            // the usual case, at the frontier: slots jmax − n and jmax + 1 − n, i.e. jslot + 2, + 3
            let m = self.ring.len();
            let (a, b) = (self.jslot + 2, self.jslot + 3);
            (self.ring[if a >= m { a - m } else { a }], self.ring[if b >= m { b - m } else { b }])
        } else if j > self.jmax {
            // at the frontier: the surface before this pass, one sector back (RGD's delay)
            (self.at(j - self.n), self.at(j + 1 - self.n))
        } else {
            // behind the furthest angle (the bit turned back): the latest cut at each point
            (self.at(self.latest(j)), self.at(self.latest(j + 1)))
        };
        frac.mul_add(h1 - h0, h0)
    }

    /// Record the bit at angle `phi` and depth `u`: the grid points passed for the first time are cut.
    #[inline(always)]
    pub fn advance(&mut self, phi: f64, u: f64) -> Result<()> {
        let pn = (phi / self.dtheta).floor() as i64;
        if pn > self.jmax {
            if pn - self.jmax > self.n {
                return Err(Error::Numerical(format!(
                    "the bit turned more than one blade sector ({} rad) in one time step: lower dt_s",
                    self.dtheta * self.n as f64
                )));
            }
            let span = phi - self.last_phi;
            let m = (self.n + 2) as usize;
            let (dtheta, phi0, u0, du) = (self.dtheta, self.last_phi, self.last_u, u - self.last_u);
            // point p goes to slot ip = p mod (n + 2) and reads p − n, i.e. slot ip + 2 (mod n + 2):
            // runs of slots that do not wrap are one slice, written at t while read at t + 2
            // ahead, so that the loop runs in SIMD registers (the same operations per point)
            let mut ip = if self.jslot + 1 == m { 0 } else { self.jslot + 1 };
            let mut p = self.jmax + 1;
            let mut left = (pn - self.jmax) as usize;
            while left > 0 {
                let run = left.min(m.saturating_sub(ip + 2));
                if run == 0 {
                    // the read slot wraps: one point alone
                    let iq = (ip + 2) % m;
                    let s = (p as f64 * dtheta - phi0) / span;
                    self.ring[ip] = s.mul_add(du, u0).max(self.ring[iq]);
                    self.jslot = ip;
                    ip = if ip + 1 == m { 0 } else { ip + 1 };
                    p += 1;
                    left -= 1;
                    continue;
                }
                let seg = &mut self.ring[ip..ip + run + 2];
                let pf = p as f64;
                for t in 0..run {
                    // (p + t) as f64 exactly (whole numbers below 2^53)
                    let s = ((pf + (t as i32) as f64) * dtheta - phi0) / span;
                    seg[t] = s.mul_add(du, u0).max(seg[t + 2]);
                }
                self.jslot = ip + run - 1;
                ip += run;
                if ip == m {
                    ip = 0;
                }
                p += run as i64;
                left -= run;
            }
            self.jmax = pn;
        }
        self.last_phi = phi;
        self.last_u = u;
        Ok(())
    }
}

/// The constants of the bit law of one parameter set.
#[derive(Clone, Copy, Debug)]
pub struct LawCoefs {
    /// n a ζ ε, N/m
    pub kw: f64,
    /// ½ n a² ε, N
    pub kt: f64,
    /// n a ℓ σ, N
    pub wf_max: f64,
    /// ½ μ γ a n a ℓ σ, N·m
    pub tf_max: f64,
}

/// What the bit law decides for one step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LawOut {
    /// bit torque T (resisting), N·m
    pub torque_nm: f64,
    /// weight on bit W (the rock's upward force), N
    pub wob_n: f64,
    /// cutting torque T_c and cutting force W_c, in T and W
    pub cutting_torque_nm: f64,
    pub cutting_wob_n: f64,
    /// the bit's new rotary speed Ω_{i+½}, rad/s, and axial speed U̇_{i+½} (down), m/s
    pub omega_next: f64,
    pub v_next: f64,
    pub contact: bool,
    pub stuck: bool,
}

/// The RGD law of one step (see the module docs): `dn` the depth of cut per
/// blade (m), `om_free`/`v_free` the bit's rotary (rad/s) and axial (m/s)
/// speeds after the step under zero bit forces, `gt`/`ga` their changes per unit
/// bit torque/force, `xi` the white-noise torque (N·m).
#[inline(always)]
pub fn rgd_law(c: &LawCoefs, dn: f64, om_free: f64, v_free: f64, gt: f64, ga: f64, xi: f64) -> LawOut {
    if dn < -CONTACT_TOL_M {
        return LawOut { omega_next: om_free, v_next: v_free, ..LawOut::default() };
    }
    let d = dn.max(0.0);
    let wc = c.kw * d;
    let tc = c.kt * d;
    // axial, while cutting: the flat force that would hold the bit (U̇_{i+½} = 0)
    let hold = v_free / ga - wc;
    let (wf, v_next) = if hold > c.wf_max {
        (c.wf_max, (-ga).mul_add(wc + c.wf_max, v_free))
    } else if hold >= 0.0 {
        (hold, 0.0)
    } else {
        (0.0, (-ga).mul_add(wc, v_free))
    };
    let tf = if c.wf_max > 0.0 { (wf / c.wf_max) * (c.tf_max + xi) } else { 0.0 };
    let t_slip = tc + tf;
    let om_slip = (-gt).mul_add(t_slip, om_free);
    if om_slip > 0.0 {
        return LawOut {
            torque_nm: t_slip,
            wob_n: wc + wf,
            cutting_torque_nm: tc,
            cutting_wob_n: wc,
            omega_next: om_slip,
            v_next,
            contact: true,
            stuck: false,
        };
    }
    // stuck: held at Ω = 0; no cutting; axially at rest on the rock or lifting off
    let w = (v_free / ga).max(0.0);
    LawOut {
        torque_nm: om_free / gt,
        wob_n: w,
        cutting_torque_nm: 0.0,
        cutting_wob_n: 0.0,
        omega_next: 0.0,
        v_next: if w > 0.0 { 0.0 } else { v_free },
        contact: true,
        stuck: true,
    }
}

/// The coupled (RGD) paper frame's part of [`Params`]: its checks and stability limit.
/// `Params` carries the string, ω (`rock_speed_rad_s`), the torsional α and β, Δt, the
/// duration and the white-noise intensity `bit.noise_intensity` (the paper law's other bit
/// fields are not used), and `drag_bit`, `axial`, `hook`.
impl Params {
    /// Checks every field used with `bit_model = rgd`, then Δt against both stability limits.
    pub fn validate_rgd(&self) -> Result<()> {
        self.string.validate()?;
        crate::bitrock::bounds::NOISE_INTENSITY.check(self.bit.noise_intensity)?;
        self.validate_run()?;
        crate::model::bounds::ALPHA[0].check(self.alpha_per_s)?;
        crate::model::bounds::BETA[0].check(self.beta_s)?;
        self.axial.validate()?;
        self.hook.validate()?;
        self.drag_bit.validate()?;
        let (limit, w) = self.rgd_stability_limit()?;
        if self.dt_s >= limit {
            return Err(Error::UnstableTimeStep { dt_s: self.dt_s, limit_s: limit, omega_max_rad_s: w });
        }
        Ok(())
    }

    /// The torsional and the axial ω_max (rad/s; the axial one with the cutting
    /// stiffness `n a ζ ε` on the bit, the bit on bottom).
    pub fn rgd_omega_max(&self) -> Result<(f64, f64)> {
        let (_, wt) = StringModel::stability_limit(&self.string, Frame::Clamped)?;
        Ok((wt, axial_omega_max(&self.string, &self.axial, self.hook, &self.drag_bit)?))
    }

    /// The central-difference stability limit of the coupled model: `2/max(ω_max)`, s, and that ω_max, rad/s.
    pub fn rgd_stability_limit(&self) -> Result<(f64, f64)> {
        let (wt, wa) = self.rgd_omega_max()?;
        let w = wt.max(wa);
        Ok((2.0 / w, w))
    }
}

/// The axial ω_max (rad/s) of the hook's frame with the cutting stiffness `n a ζ ε` on the bit
/// (the bit on bottom); shared by both frames.
pub fn axial_omega_max(
    string: &crate::model::DrillString,
    axial: &AxialString,
    hook: Hook,
    bit: &DragBit,
) -> Result<f64> {
    axial.validate()?;
    bit.validate()?;
    let mut a = axial.assemble(string, hook);
    let n = a.stiffness.len();
    let kw = bit.wob_per_depth_n_m();
    a.stiffness.diag[n - 1] += kw;
    let bound = axial.eigenvalue_bound(string) + 1.01 * kw / a.mass.diag[n - 1];
    Ok(max_eigenvalue(&a.mass, &a.stiffness, bound).sqrt())
}

/// What one step reports, at the step's start `t_i` (speeds at `i−½`).
#[derive(Clone, Copy, Debug, Default)]
pub struct RgdStep {
    pub law: LawOut,
    /// depth of cut per revolution d = n d_n, m (negative: off bottom by that much per blade times n)
    pub depth_of_cut_m: f64,
    /// the bit's rotary speed Ω_{i−½}, rad/s
    pub bit_speed_rad_s: f64,
    /// the bit's axial speed U̇_{i−½} (down), m/s
    pub bit_axial_speed_m_s: f64,
    /// the bit's depth U_i, m, and angle Φ_i, rad
    pub bit_depth_m: f64,
    pub bit_angle_rad: f64,
}

/// The coupled string of one sample path, ready to step.
#[derive(Clone, Debug)]
pub struct Rgd {
    pub dt: f64,
    pub torsion: Chain,
    pub axial: Chain,
    /// the constant axial load of every DOF (gravity; minus the hook load at the top for `Hook::Load`), N
    pub axial_load_n: Vec<f64>,
    /// the top's prescribed speed V₀ (0 for `Hook::Load`), m/s
    pub hook_speed_m_s: f64,
    pub coefs: LawCoefs,
    omega: f64,
    n_blades: f64,
    noise_amp: f64,
    /// GJ/l of the top element, N·m/rad; EA/l of the top element, N/m; the top node's weight, N
    top_k: f64,
    top_ea: f64,
    top_weight_n: f64,
    hook_load: Option<f64>,
    q: Vec<f64>,
    vq: Vec<f64>,
    y: Vec<f64>,
    vy: Vec<f64>,
    scratch_t: Vec<f64>,
    scratch_a: Vec<f64>,
    zero_t: Vec<f64>,
    pub history: BitHistory,
    rng: LaneRng<1>,
    spare: f64,
    pub step: u64,
}

impl Rgd {
    /// Validates `p` and sets up the sample path `seed` (sample 0 of that seed's
    /// noise stream): the string at rest, hanging in static equilibrium, the bit
    /// on a flat bottom (`W = 0`; for `Hook::Load` under the static WOB weight − hook load).
    pub fn new(p: &Params, seed: u64) -> Result<Self> {
        p.validate_rgd()?;
        let b = p;
        let sm = StringModel::new(&b.string, b.alpha_per_s, b.beta_s, b.dt_s, Frame::Clamped)?;
        let torsion = Chain::new(sm.mass.clone(), sm.stiffness.clone(), sm.damping.clone(), b.dt_s);
        let am = p.axial.assemble(&b.string, p.hook);
        let damp = p.axial.damping(&am);
        let axial = Chain::new(am.mass.clone(), am.stiffness.clone(), damp, b.dt_s);
        let mut load = am.gravity_n.clone();
        let free = p.axial.assemble_free(&b.string);
        let weight: f64 = free.gravity_n.iter().sum();
        let (hook_speed, hook_load, wob0) = match p.hook {
            Hook::Speed { speed_m_s } => (speed_m_s, None, 0.0),
            Hook::Load { load_n } => {
                load[0] -= load_n;
                (0.0, Some(load_n), (weight - load_n).max(0.0))
            }
        };
        let (y0, _) = p.axial.static_state(&b.string, p.hook, wob0);
        let s0 = &b.string.sections[0];
        let l0 = s0.length_m / s0.n_elements as f64;
        let d = &p.drag_bit;
        let coefs = LawCoefs {
            kw: d.wob_per_depth_n_m(),
            kt: d.torque_per_depth_n(),
            wf_max: d.flat_force_n(),
            tf_max: d.flat_torque_nm(),
        };
        let nt = torsion.n;
        let na = axial.n;
        let u0 = y0[na - 1];
        Ok(Rgd {
            dt: b.dt_s,
            hook_speed_m_s: hook_speed,
            coefs,
            omega: b.rock_speed_rad_s,
            n_blades: d.n_blades as f64,
            noise_amp: white_noise_amplitude(b.bit.noise_intensity, b.dt_s),
            top_k: sm.top_k,
            top_ea: p.axial.young_modulus_pa * area_m2(s0) / l0,
            top_weight_n: free.gravity_n[0],
            hook_load,
            q: try_vec(nt, 0.0, "the string state")?,
            vq: try_vec(nt, 0.0, "the string state")?,
            scratch_t: try_vec(nt, 0.0, "the string state")?,
            zero_t: try_vec(nt, 0.0, "the string state")?,
            y: y0,
            vy: try_vec(na, 0.0, "the string state")?,
            scratch_a: try_vec(na, 0.0, "the string state")?,
            axial_load_n: load,
            history: BitHistory::new(d.history_points, d.n_blades, 0.0, u0)?,
            rng: LaneRng::new(seed, 0),
            spare: 0.0,
            step: 0,
            torsion,
            axial,
        })
    }

    /// [`Rgd::new`] started in steady drilling instead of at rest (for [`Hook::Speed`] with
    /// `V₀ > 0` and `ω > 0`): the bit turns at `Ω₀ = ω` and advances at `V₀`, the depth of cut
    /// per blade `d_n0 = 2πV₀/(nΩ₀)`, the WOB `n a ζ ε d_n0 + n a ℓ σ`, the torque
    /// `½ n a² ε d_n0 + ½ μ γ a n a ℓ σ`, the string statically twisted and stretched under them,
    /// the rock surface the ramp that steady cutting leaves; then the bit's rotary speed is
    /// kicked by `kick_rad_s` (the perturbation). See `crate::rgd_stability`.
    pub fn new_steady(p: &Params, seed: u64, kick_rad_s: f64) -> Result<Self> {
        let v0 = match p.hook {
            Hook::Speed { speed_m_s } if speed_m_s > 0.0 => speed_m_s,
            _ => {
                return Err(Error::invalid(
                    "hook",
                    0.0,
                    "steady drilling needs a hoisting speed hook (Hook::Speed) with speed_m_s > 0",
                ))
            }
        };
        let om0 = p.rock_speed_rad_s;
        if om0 <= 0.0 {
            return Err(Error::invalid("rock_speed_rad_s", om0, "steady drilling needs rock_speed_rad_s > 0"));
        }
        check::within("kick_rad_s", kick_rad_s, -om0, om0, "rad/s")?;
        let mut m = Self::new(p, seed)?;
        let nb = p.drag_bit.n_blades as f64;
        let dn0 = 2.0 * std::f64::consts::PI * v0 / (nb * om0);
        let w0 = m.coefs.kw * dn0 + m.coefs.wf_max;
        let t0 = m.coefs.kt * dn0 + m.coefs.tf_max;
        let nt = m.torsion.n;
        let mut e = vec![0.0; nt];
        e[nt - 1] = t0;
        m.q = crate::model::TridiagFactor::new(&m.torsion.stiffness).solve(&e);
        let (y0, _) = p.axial.static_state(&p.string, p.hook, w0);
        m.y = y0;
        m.vq[nt - 1] = -kick_rad_s;
        let (phi0, u0) = (m.bit_angle_rad(), m.bit_depth_m());
        m.history = BitHistory::steady(p.drag_bit.history_points, p.drag_bit.n_blades, phi0, u0, v0 / om0)?;
        Ok(m)
    }

    /// Draw the friction noise from stream `(seed, sample)` from now on (what sample `sample` of
    /// a Monte Carlo draws, [`crate::rgd_mc`]; [`Rgd::new`] is sample 0 of `seed`). Call it before
    /// the first step.
    pub fn set_stream(&mut self, seed: u64, sample: u64) {
        self.rng = LaneRng::new(seed, sample);
        self.spare = 0.0;
    }

    /// The twist q_i (rad) and v_{i−½} (rad/s) of every torsional DOF; the axial y_i (m) and v_{i−½} (m/s).
    pub fn q(&self) -> &[f64] {
        &self.q
    }
    pub fn vq(&self) -> &[f64] {
        &self.vq
    }
    pub fn y(&self) -> &[f64] {
        &self.y
    }
    pub fn vy(&self) -> &[f64] {
        &self.vy
    }
    /// The bit's depth U_i, m.
    #[inline(always)]
    pub fn bit_depth_m(&self) -> f64 {
        self.hook_speed_m_s.mul_add(self.step as f64 * self.dt, self.y[self.axial.n - 1])
    }
    /// The bit's angle Φ_i, rad.
    #[inline(always)]
    pub fn bit_angle_rad(&self) -> f64 {
        self.omega.mul_add(self.step as f64 * self.dt, -self.q[self.torsion.n - 1])
    }
    /// The torque in the top element (a surface torque sensor), N·m.
    #[inline(always)]
    pub fn surface_torque_nm(&self) -> f64 {
        self.top_k * self.q[0]
    }
    /// The hook load: the prescribed one, or the top element's tension plus the top node's weight, N.
    #[inline(always)]
    pub fn hook_load_n(&self) -> f64 {
        match self.hook_load {
            Some(h) => h,
            None => self.top_ea.mul_add(self.y[0], self.top_weight_n),
        }
    }

    /// Advance by one time step (the same bits on every SIMD path; inside
    /// [`crate::kernel::Simd::run`] it is compiled for that path).
    #[inline(always)]
    pub fn advance(&mut self) -> Result<RgdStep> {
        let (nt, na) = (self.torsion.n, self.axial.n);
        let phi = self.bit_angle_rad();
        let u = self.bit_depth_m();
        let dn = u - self.history.surface(phi);
        let xi = if self.noise_amp > 0.0 {
            let z = if self.step.is_multiple_of(2) {
                let (z, s) = self.rng.normal_pair();
                self.spare = s[0];
                z[0]
            } else {
                self.spare
            };
            self.noise_amp * z
        } else {
            0.0
        };
        let om = self.omega - self.vq[nt - 1];
        let vb = self.hook_speed_m_s + self.vy[na - 1];
        let vq_free = self.torsion.forward(&self.q, &self.vq, &self.zero_t, &mut self.scratch_t);
        let vy_free = self.axial.forward(&self.y, &self.vy, &self.axial_load_n, &mut self.scratch_a);
        let law = rgd_law(
            &self.coefs,
            dn,
            self.omega - vq_free,
            self.hook_speed_m_s + vy_free,
            self.torsion.g,
            self.axial.g,
            xi,
        );
        self.torsion.back(&mut self.q, &mut self.vq, &self.scratch_t, self.omega - law.omega_next);
        self.axial.back(&mut self.y, &mut self.vy, &self.scratch_a, law.v_next - self.hook_speed_m_s);
        self.step += 1;
        if !(self.q[nt - 1].is_finite() && self.y[na - 1].is_finite()) {
            return Err(Error::Diverged {
                time_s: self.step as f64 * self.dt,
                detail: "the bit's twist or axial displacement is no longer finite".into(),
            });
        }
        self.history.advance(self.bit_angle_rad(), self.bit_depth_m())?;
        Ok(RgdStep {
            law,
            depth_of_cut_m: self.n_blades * dn,
            bit_speed_rad_s: om,
            bit_axial_speed_m_s: vb,
            bit_depth_m: u,
            bit_angle_rad: phi,
        })
    }
}

/// A coupled path recorded every `record_every` steps, with its events and summary.
#[derive(Clone, Debug, Default)]
pub struct RgdTrajectory {
    pub t_s: Vec<f64>,
    /// the string's twist at the bit q_bit, rad
    pub bit_twist_rad: Vec<f64>,
    /// Ω, rad/s
    pub bit_speed_rad_s: Vec<f64>,
    /// U̇ (down), m/s
    pub bit_axial_speed_m_s: Vec<f64>,
    /// U, m
    pub bit_depth_m: Vec<f64>,
    /// d = n d_n, m
    pub depth_of_cut_m: Vec<f64>,
    pub wob_n: Vec<f64>,
    pub bit_torque_nm: Vec<f64>,
    pub surface_torque_nm: Vec<f64>,
    pub hook_load_n: Vec<f64>,
    pub stuck: Vec<bool>,
    pub contact: Vec<bool>,
    /// times the bit lost contact with the rock (bit bounce), s: every one, from every step
    pub contact_loss_time_s: Vec<f64>,
    /// times the bit stuck (Ω became 0) and resumed turning, s
    pub stick_start_time_s: Vec<f64>,
    pub stick_end_time_s: Vec<f64>,
    /// the twist at the bit at those times, rad
    pub stick_start_twist_rad: Vec<f64>,
    pub stick_end_twist_rad: Vec<f64>,
}

/// Means over a window of a coupled path and what follows from them.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RgdSummary {
    /// ROP: the bit's mean axial advance rate, m/s
    pub rop_m_s: f64,
    pub mean_wob_n: f64,
    pub mean_torque_nm: f64,
    pub mean_bit_speed_rad_s: f64,
    /// Teale's mechanical specific energy W/A + T Ω/(A ROP) from the means, Pa (A = π a²)
    pub mse_pa: f64,
    pub stuck_fraction: f64,
    pub contact_loss_count: usize,
}

impl RgdTrajectory {
    /// The summary over records `t ≥ from_s` (needs two records at least).
    pub fn summary(&self, from_s: f64, bit_radius_m: f64) -> RgdSummary {
        let i0 = self.t_s.iter().position(|&t| t >= from_s).unwrap_or(self.t_s.len());
        let n = self.t_s.len().saturating_sub(i0);
        if n < 2 {
            return RgdSummary::default();
        }
        let i1 = self.t_s.len() - 1;
        let span = self.t_s[i1] - self.t_s[i0];
        let mean = |x: &[f64]| x[i0..].iter().sum::<f64>() / n as f64;
        let rop = (self.bit_depth_m[i1] - self.bit_depth_m[i0]) / span;
        let (w, t, om) = (mean(&self.wob_n), mean(&self.bit_torque_nm), mean(&self.bit_speed_rad_s));
        let area = std::f64::consts::PI * bit_radius_m * bit_radius_m;
        RgdSummary {
            rop_m_s: rop,
            mean_wob_n: w,
            mean_torque_nm: t,
            mean_bit_speed_rad_s: om,
            mse_pa: w / area + t * om / (area * rop),
            stuck_fraction: self.stuck[i0..].iter().filter(|&&s| s).count() as f64 / n as f64,
            contact_loss_count: self.contact_loss_time_s.iter().filter(|&&t| t >= from_s).count(),
        }
    }
}

/// Simulate one coupled sample path from rest, recorded every `record_every` steps.
pub fn simulate_rgd(p: &Params, seed: u64, record_every: usize) -> Result<RgdTrajectory> {
    simulate_rgd_with(p, seed, record_every, &crate::NEVER)
}

/// [`simulate_rgd`] that stops with [`Error::Cancelled`] soon after `cancel` is set.
pub fn simulate_rgd_with(p: &Params, seed: u64, record_every: usize, cancel: &AtomicBool) -> Result<RgdTrajectory> {
    let mut m = Rgd::new(p, seed)?;
    let n_steps = p.n_steps();
    crate::sim::check_record_every(record_every, n_steps)?;
    let cap = n_steps / record_every + 1;
    let what = "the recorded path (raise record_every)";
    let mut tr = RgdTrajectory {
        t_s: try_with_capacity(cap, what)?,
        bit_twist_rad: try_with_capacity(cap, what)?,
        bit_speed_rad_s: try_with_capacity(cap, what)?,
        bit_axial_speed_m_s: try_with_capacity(cap, what)?,
        bit_depth_m: try_with_capacity(cap, what)?,
        depth_of_cut_m: try_with_capacity(cap, what)?,
        wob_n: try_with_capacity(cap, what)?,
        bit_torque_nm: try_with_capacity(cap, what)?,
        surface_torque_nm: try_with_capacity(cap, what)?,
        hook_load_n: try_with_capacity(cap, what)?,
        stuck: try_with_capacity(cap, what)?,
        contact: try_with_capacity(cap, what)?,
        ..RgdTrajectory::default()
    };
    let (mut contact, mut stuck) = (true, false);
    let simd = crate::kernel::simd()?;
    simd.run(
        #[inline(always)]
        || -> Result<()> {
            for i in 0..=n_steps {
                if i % crate::CANCEL_CHECK_STEPS == 0 {
                    crate::cancelled(cancel)?;
                    if tr.contact_loss_time_s.len() + tr.stick_start_time_s.len() > crate::sim::MAX_EVENTS {
                        return Err(Error::invalid(
                            "duration_s",
                            p.duration_s,
                            "too many contact-loss and stick events",
                        ));
                    }
                }
                let t = i as f64 * m.dt;
                let surface = m.surface_torque_nm();
                let hook = m.hook_load_n();
                let twist = m.q()[m.torsion.n - 1];
                let s = m.advance()?;
                if contact && !s.law.contact {
                    tr.contact_loss_time_s.push(t);
                }
                if s.law.stuck != stuck {
                    if s.law.stuck {
                        tr.stick_start_time_s.push(t);
                        tr.stick_start_twist_rad.push(twist);
                    } else {
                        tr.stick_end_time_s.push(t);
                        tr.stick_end_twist_rad.push(twist);
                    }
                }
                (contact, stuck) = (s.law.contact, s.law.stuck);
                if i % record_every == 0 {
                    tr.t_s.push(t);
                    tr.bit_twist_rad.push(twist);
                    tr.bit_speed_rad_s.push(s.bit_speed_rad_s);
                    tr.bit_axial_speed_m_s.push(s.bit_axial_speed_m_s);
                    tr.bit_depth_m.push(s.bit_depth_m);
                    tr.depth_of_cut_m.push(s.depth_of_cut_m);
                    tr.wob_n.push(s.law.wob_n);
                    tr.bit_torque_nm.push(s.law.torque_nm);
                    tr.surface_torque_nm.push(surface);
                    tr.hook_load_n.push(hook);
                    tr.stuck.push(s.law.stuck);
                    tr.contact.push(s.law.contact);
                }
            }
            Ok(())
        },
    )?;
    Ok(tr)
}
