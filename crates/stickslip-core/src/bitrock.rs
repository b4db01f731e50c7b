//! The bit-rock interaction (eqs. 4-8 and 13 of Qiu, Yang & Butt 2016), once
//! for both frames: the parameters ([`BitRock`]), the friction coefficients of
//! one lane ([`Friction`]), the kinetic law of eq. 7, the cutting ripple and
//! the two stick laws ([`bit_law`]).
//!
//! Everything is written in the bit's speed relative to the rock `u` (rad/s;
//! in the earth frame the bit's own speed) and the total resisting bit torque
//! `T` (N·m), with `u_next = w_free − g T` for the step, `w_free` the relative
//! speed the bit would have after the step under zero bit torque.

#[cfg(target_arch = "x86_64")]
use crate::kernel::exp_neg_avx2;
use crate::kernel::{exp_neg, sgn, sin_portable};
use crate::{Error, Result};

/// How the bit behaves inside the stick band.
///
/// * [`StickLaw::Paper`], eqs. 5-6 as written: inside the band `|u| ≤ e` a
///   constant torque `W r_b μ1`; outside, `W r_b μ2(|u|) sgn(u)` (eq. 7).
/// * [`StickLaw::Karnopp`]: the friction torque that would make the next bit
///   velocity exactly the rock's (`u_{i+½} = 0`) is computed; the bit holds if
///   it is within `W r_b μ1` and the bit was stuck or its relative speed would
///   cross zero within the step; otherwise kinetic friction applies with the
///   sign of `u` (of the holding torque at break-away).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StickLaw {
    Paper,
    Karnopp,
}

impl StickLaw {
    pub const NAMES: [&'static str; 2] = ["paper", "karnopp"];
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "paper" => Some(StickLaw::Paper),
            "karnopp" => Some(StickLaw::Karnopp),
            _ => None,
        }
    }
    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }
}

/// Which bit law drives the string's bit: the option of both frames (`Params::bit_model`,
/// `EnvConfig::bit_model`).
/// * [`BitModel::Paper`]: the paper's torsional bit-rock law ([`BitRock`]), the default.
/// * [`BitModel::Rgd`]: the coupled axial–torsional string with the drag-bit law of Richard,
///   Germay & Detournay (2007) ([`crate::rgd::DragBit`], [`crate::axial::AxialString`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum BitModel {
    #[default]
    Paper = 0,
    Rgd = 1,
}

impl BitModel {
    pub const NAMES: [&'static str; 2] = ["paper", "rgd"];
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "paper" => Some(BitModel::Paper),
            "rgd" => Some(BitModel::Rgd),
            _ => None,
        }
    }
    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }
}

/// Largest accepted friction coefficient (static or kinetic).
pub const MU_MAX: f64 = 10.0;
/// Largest accepted decay rate γ_b of eq. 7, s/rad.
pub const GAMMA_MAX_S_PER_RAD: f64 = 1.0e3;

/// The bit-rock interaction (eqs. 4-7, 13). Defaults ([`BitRock::paper`]): Table 2 as reconstructed.
#[derive(Clone, Debug, PartialEq)]
pub struct BitRock {
    /// `a` of eq. 4: mean cutting torque, N·m.
    pub cutting_torque_nm: f64,
    /// `b` of eq. 4: amplitude of the cutting ripple, N·m.
    pub cutting_ripple_nm: f64,
    /// `N` of eq. 4: number of cutters (the ripple is at Nω).
    pub n_cutters: f64,
    /// `W`: weight on bit, N (in the earth frame the reference WOB `W_0` the torque is scaled by).
    pub wob_n: f64,
    /// `r_b`: effective bit radius, m.
    pub bit_radius_m: f64,
    /// `μ1`: static friction coefficient (stick band).
    pub mu_static: f64,
    /// `μ_sb` of eq. 7.
    pub mu_sb: f64,
    /// `μ_cb` of eq. 7 (Coulomb level).
    pub mu_cb: f64,
    /// `γ_b` of eq. 7, s/rad.
    pub gamma_b_s_per_rad: f64,
    /// `e` of eq. 6: half-width of the stick band, rad/s.
    pub stick_band_rad_s: f64,
    /// `S` of eq. 13: spectral intensity of the white-noise torque, (N·m)²·s/rad.
    pub noise_intensity: f64,
    pub stick_law: StickLaw,
}

impl BitRock {
    pub fn paper() -> Self {
        BitRock {
            cutting_torque_nm: 5.0e3,
            cutting_ripple_nm: 1.0e3,
            n_cutters: 3.0,
            wob_n: 4.0e5,
            bit_radius_m: 0.22,
            mu_static: 0.3,
            mu_sb: 0.3,
            mu_cb: 0.21,
            gamma_b_s_per_rad: 0.9,
            stick_band_rad_s: 0.1,
            noise_intensity: 15.0,
            stick_law: StickLaw::Paper,
        }
    }

    pub fn validate(&self) -> Result<()> {
        self.validate_with("bit.")
    }

    /// Checks every field; error messages name fields as `{prefix}{field}`.
    pub fn validate_with(&self, prefix: &str) -> Result<()> {
        let f = |name: &str| format!("{prefix}{name}");
        use bounds::*;
        CUTTING_TORQUE.check_named(&f(CUTTING_TORQUE.field), self.cutting_torque_nm)?;
        CUTTING_RIPPLE.check_named(&f(CUTTING_RIPPLE.field), self.cutting_ripple_nm)?;
        N_CUTTERS.check_named(&f(N_CUTTERS.field), self.n_cutters)?;
        WOB.check_named(&f(WOB.field), self.wob_n)?;
        BIT_RADIUS.check_named(&f(BIT_RADIUS.field), self.bit_radius_m)?;
        check_coefficients(prefix, self.mu_static, self.mu_sb, self.mu_cb, self.gamma_b_s_per_rad)?;
        STICK_BAND.check_named(&f(STICK_BAND.field), self.stick_band_rad_s)?;
        NOISE_INTENSITY.check_named(&f(NOISE_INTENSITY.field), self.noise_intensity)
    }

    /// The coefficients in the kernel's form.
    pub fn friction(&self) -> Friction {
        Friction {
            mu1: self.mu_static,
            mu_cb: self.mu_cb,
            mu_d: self.mu_sb - self.mu_cb,
            gamma: self.gamma_b_s_per_rad,
        }
    }

    /// Kinetic friction coefficient μ2 of eq. 7 at relative speed `u`, rad/s.
    pub fn mu_kinetic(&self, u: f64) -> f64 {
        self.friction().mu_kinetic(u)
    }
}

/// Friction coefficients of one lane: static `mu1`, and the kinetic law
/// `μ2(u) = mu_cb + mu_d exp(−gamma |u|)` (eq. 7, `mu_d = μ_sb − μ_cb`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Friction {
    pub mu1: f64,
    pub mu_cb: f64,
    pub mu_d: f64,
    pub gamma: f64,
}

impl Friction {
    /// From (μ1, μ_sb, μ_cb, γ_b), the order of [`BitRock`]'s fields.
    pub fn new(mu_static: f64, mu_sb: f64, mu_cb: f64, gamma_b_s_per_rad: f64) -> Self {
        Friction { mu1: mu_static, mu_cb, mu_d: mu_sb - mu_cb, gamma: gamma_b_s_per_rad }
    }
    pub fn mu_sb(&self) -> f64 {
        self.mu_cb + self.mu_d
    }
    /// The ranges [`BitRock`] accepts; fields named `{prefix}mu_static` etc.
    pub fn validate_with(&self, prefix: &str) -> Result<()> {
        check_coefficients(prefix, self.mu1, self.mu_sb(), self.mu_cb, self.gamma)
    }
    /// μ2 of eq. 7 at relative speed `u` (rad/s).
    #[inline(always)]
    pub fn mu_kinetic(&self, u: f64) -> f64 {
        self.mu_d.mul_add(exp_neg(self.gamma * u.abs()), self.mu_cb)
    }
}

/// The friction coefficients' ranges, shared by [`BitRock`] and per-episode [`Friction`] rows.
pub fn check_coefficients(prefix: &str, mu_static: f64, mu_sb: f64, mu_cb: f64, gamma_b_s_per_rad: f64) -> Result<()> {
    let f = |name: &str| format!("{prefix}{name}");
    use bounds::*;
    MU_STATIC.check_named(&f(MU_STATIC.field), mu_static)?;
    MU_SB.check_named(&f(MU_SB.field), mu_sb)?;
    MU_CB.check_named(&f(MU_CB.field), mu_cb)?;
    if mu_cb > mu_sb {
        return Err(Error::invalid(
            &f("mu_cb"),
            mu_cb,
            format!("the Coulomb level must not exceed mu_sb = {mu_sb} (eq. 7 decays from mu_sb to mu_cb)"),
        ));
    }
    GAMMA.check_named(&f(GAMMA.field), gamma_b_s_per_rad)
}

/// [`BitRock`]'s ranges, rows of [`crate::env::FIELD_BOUNDS`] (the table the docs show).
pub(crate) mod bounds {
    use super::{GAMMA_MAX_S_PER_RAD, MU_MAX};
    use crate::bounds::FieldBound as F;

    const fn b(field: &'static str, lo: f64, hi: f64, unit: &'static str) -> F {
        F::new("BitRock", field, lo, hi, unit)
    }
    pub const CUTTING_TORQUE: F = b("cutting_torque_nm", -1e7, 1e7, "N*m");
    pub const CUTTING_RIPPLE: F = b("cutting_ripple_nm", 0.0, 1e7, "N*m");
    pub const N_CUTTERS: F = b("n_cutters", 0.0, 100.0, "-");
    pub const WOB: F = b("wob_n", 0.0, 1e8, "N").also("narrower in the earth frame (EnvConfig's bit.wob_n)");
    pub const BIT_RADIUS: F = b("bit_radius_m", 0.0, 5.0, "m").open_low();
    pub const MU_STATIC: F = b("mu_static", 0.0, MU_MAX, "-");
    pub const MU_SB: F = b("mu_sb", 0.0, MU_MAX, "-").also("> 0 with bit_model = rgd (the wear flats' friction)");
    pub const MU_CB: F = b("mu_cb", 0.0, MU_MAX, "-").also("<= mu_sb");
    pub const GAMMA: F = b("gamma_b_s_per_rad", 0.0, GAMMA_MAX_S_PER_RAD, "s/rad");
    pub const STICK_BAND: F = b("stick_band_rad_s", 0.0, 1e3, "rad/s").open_low();
    pub const NOISE_INTENSITY: F = b("noise_intensity", 0.0, 1e12, "(N*m)^2*s/rad");
}

/// The cutting torque of eq. 4 with its ripple, `a + b sin(N φ)`, N·m; `φ` is
/// the rock's angle ωt in the paper's frame and the bit's angle in the earth frame.
#[inline(always)]
pub fn cutting_torque(a: f64, b: f64, n_cutters: f64, phase_rad: f64) -> f64 {
    b.mul_add(sin_portable(n_cutters * phase_rad), a)
}

/// Kinetic friction torque with the sign of `u` (N·m), `wr` = W r_b.
#[inline(always)]
pub fn kinetic_torque(fr: &Friction, wr: f64, u: f64) -> f64 {
    sgn(u) * wr * fr.mu_kinetic(u)
}

/// The bit-rock law of one step (see the module docs): `other` is the torque
/// besides friction (cutting + noise), `wr` = W r_b (N·m), `band` the paper
/// law's `e` (rad/s). Returns `(T, u_next, stuck)`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn bit_law(
    law: StickLaw,
    fr: &Friction,
    band: f64,
    u: f64,
    w_free: f64,
    g: f64,
    other: f64,
    wr: f64,
    stuck_prev: bool,
) -> (f64, f64, bool) {
    let mag = wr * fr.mu_kinetic(u);
    match law {
        StickLaw::Paper => {
            let stick = u.abs() <= band;
            let t1 = if stick { wr * fr.mu1 } else { sgn(u) * mag };
            let t = other + t1;
            (t, (-g).mul_add(t, w_free), stick)
        }
        StickLaw::Karnopp => {
            let hold = w_free / g - other;
            let dir = if u != 0.0 { sgn(u) } else { sgn(hold) };
            let kin = dir * mag;
            let u_kin = (-g).mul_add(other + kin, w_free);
            let crossing = u_kin * u <= 0.0;
            let stick = hold.abs() <= wr * fr.mu1 && (stuck_prev || crossing);
            if stick {
                (other + hold, 0.0, true)
            } else {
                (other + kin, u_kin, false)
            }
        }
    }
}

/// The paper law ([`bit_law`] with [`StickLaw::Paper`]) on 8 lanes in AVX2 registers, two
/// `__m256d` of 4 lanes: the same IEEE operations per lane in the same order as the scalar
/// law (and [`exp_neg`] inside it), so the same bits. Both sides of the stick branch are
/// computed and the lane's side is selected with a blend (the unselected side is discarded:
/// its value never reaches the output). Writes the torque T, the bit's new velocity
/// `ω − u_next` and the stick decision of every lane; `v_free` is the bit velocity under
/// zero bit force, `u` the relative speed u_i (rad/s).
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
#[allow(clippy::too_many_arguments)]
pub unsafe fn paper_law_avx2(
    fr: &Friction,
    band: f64,
    omega: f64,
    g: f64,
    wr: f64,
    u: &[f64; 8],
    v_free: &[f64; 8],
    other: &[f64; 8],
    torque: &mut [f64; 8],
    vbit: &mut [f64; 8],
    stuck: &mut [bool; 8],
) {
    use std::arch::x86_64::*;
    let sign = _mm256_set1_pd(-0.0);
    let (one, minus_one, zero) = (_mm256_set1_pd(1.0), _mm256_set1_pd(-1.0), _mm256_setzero_pd());
    let (vomega, vband, vwr) = (_mm256_set1_pd(omega), _mm256_set1_pd(band), _mm256_set1_pd(wr));
    let (mu_d, mu_cb, gamma) = (_mm256_set1_pd(fr.mu_d), _mm256_set1_pd(fr.mu_cb), _mm256_set1_pd(fr.gamma));
    let t_stick = _mm256_set1_pd(wr * fr.mu1);
    let minus_g = _mm256_set1_pd(-g);
    let mut mask = 0i32;
    for h in 0..2 {
        let o = 4 * h;
        // SAFETY: `o + 4 <= 8`: four doubles inside each array (unaligned loads and stores)
        let (uu, vf, ot) = unsafe {
            (
                _mm256_loadu_pd(u.as_ptr().add(o)),
                _mm256_loadu_pd(v_free.as_ptr().add(o)),
                _mm256_loadu_pd(other.as_ptr().add(o)),
            )
        };
        let w_free = _mm256_sub_pd(vomega, vf);
        let au = _mm256_andnot_pd(sign, uu);
        // mag = wr · μ2(u) = wr · mu_d.mul_add(exp_neg(gamma |u|), mu_cb)
        let mag = _mm256_mul_pd(vwr, _mm256_fmadd_pd(mu_d, exp_neg_avx2(_mm256_mul_pd(gamma, au)), mu_cb));
        let stick = _mm256_cmp_pd::<_CMP_LE_OQ>(au, vband);
        // sgn(u): 1 above zero, −1 below, 0 at zero (and for NaN)
        let sg = _mm256_or_pd(
            _mm256_and_pd(_mm256_cmp_pd::<_CMP_GT_OQ>(uu, zero), one),
            _mm256_and_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(uu, zero), minus_one),
        );
        let t1 = _mm256_blendv_pd(_mm256_mul_pd(sg, mag), t_stick, stick);
        let t = _mm256_add_pd(ot, t1);
        let u_next = _mm256_fmadd_pd(minus_g, t, w_free);
        let vb = _mm256_sub_pd(vomega, u_next);
        // SAFETY: as for the loads
        unsafe {
            _mm256_storeu_pd(torque.as_mut_ptr().add(o), t);
            _mm256_storeu_pd(vbit.as_mut_ptr().add(o), vb);
        }
        mask |= _mm256_movemask_pd(stick) << o;
    }
    for (k, s) in stuck.iter_mut().enumerate() {
        *s = (mask >> k) & 1 != 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The AVX2 paper law gives the scalar law's bits lane by lane: speeds on both sides of
    /// the band and at its edges, at zero, and the exp's cut-off beyond γ|u| = 700.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn paper_law_avx2_has_the_scalar_bits() {
        if !(is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")) {
            return;
        }
        let b = BitRock::paper();
        let fr = b.friction();
        let (band, omega, g, wr) = (b.stick_band_rad_s, 5.0, 1.7e-4, b.wob_n * b.bit_radius_m);
        let mut us: Vec<f64> = (0..4001).map(|i| (i as f64 - 2000.0) * 1.3e-3).collect();
        us.extend([0.0, -0.0, band, -band, band * (1.0 + f64::EPSILON), 1e4, -1e4, 1e300]);
        while !us.len().is_multiple_of(8) {
            us.push(0.05);
        }
        for (c, u) in us.chunks_exact(8).enumerate() {
            let u: [f64; 8] = u.try_into().unwrap();
            let v_free: [f64; 8] = std::array::from_fn(|k| omega - u[k] + 1e-3 * (k as f64 - 3.5));
            let other: [f64; 8] = std::array::from_fn(|k| 1.2e4 + 37.0 * (c * 8 + k) as f64);
            let (mut t, mut vb, mut st) = ([0.0; 8], [0.0; 8], [false; 8]);
            // SAFETY: the CPU has AVX2 and FMA (checked above)
            unsafe { paper_law_avx2(&fr, band, omega, g, wr, &u, &v_free, &other, &mut t, &mut vb, &mut st) };
            for k in 0..8 {
                let (t1, u_next, st1) =
                    bit_law(StickLaw::Paper, &fr, band, u[k], omega - v_free[k], g, other[k], wr, false);
                assert_eq!(
                    (t[k].to_bits(), vb[k].to_bits(), st[k]),
                    ((t1.to_bits()), (omega - u_next).to_bits(), st1),
                    "u = {}",
                    u[k]
                );
            }
        }
    }
}
