//! The linear stability of steady drilling of the coupled (RGD) string, see
//! `docs/rgd.md`, section "The linear stability boundary".
//!
//! Steady drilling with a hoisting speed `V₀` ([`Hook::Speed`]) at the bit speed
//! `Ω₀ = ω`: the bit advances at `V₀`, the delay is `τ₀ = 2π/(nΩ₀)`, the depth of
//! cut per blade `d_n0 = V₀τ₀`. The perturbation of the depth of cut is
//! `δd_n = (1 − e^{−sτ₀})(δU + (V₀/Ω₀) δq_bit)` (the second term is the perturbation
//! of the state-dependent delay, `δτ = (δq_bit(t) − δq_bit(t − τ₀))/Ω₀`, times
//! `V₀`); the bit's receptances `H_a(s)`, `H_t(s)` of the FE strings (top clamped,
//! the hook's frame and the paper frame) close the loop `δU = −H_a k_w δd_n`,
//! `δq_bit = H_t k_t δd_n`, so the characteristic function is
//!
//! `D(s) = 1 + (1 − e^{−sτ₀}) (k_w H_a(s) − (V₀/Ω₀) k_t H_t(s))`
//!
//! (`k_w = n a ζ ε`, `k_t = ½ n a² ε`; the wear flats' forces are constant while
//! the bit advances and turns, so they do not enter). Steady drilling is stable
//! when `D` has no zero with `Re s ≥ 0`, counted by the argument principle along
//! the imaginary axis ([`rhp_zeros`]).
//! The white-noise friction (`bit.noise_intensity`) is not part of the linearisation;
//! [`simulated_growth_rate`], the check against simulation, requires it to be 0.

use std::f64::consts::PI;

use nalgebra::Complex;

use crate::axial::Hook;
use crate::model::{Frame, StringModel, Tridiag};
use crate::rgd::Rgd;
use crate::sim::Params;
use crate::{Error, Result};

type C64 = Complex<f64>;

/// The receptance of the last DOF, `e_nᵀ (s²M + sC + K)⁻¹ e_n` (complex Thomas algorithm).
pub fn tip_receptance(m: &Tridiag, c: &Tridiag, k: &Tridiag, s: C64) -> C64 {
    let n = m.len();
    let s2 = s * s;
    let a = |j: usize| s2 * m.diag[j] + s * c.diag[j] + k.diag[j];
    let b = |j: usize| s2 * m.off[j] + s * c.off[j] + k.off[j];
    // forward elimination of the right-hand side e_n: only the last pivot matters
    let mut d = a(0);
    for j in 1..n {
        let o = b(j - 1);
        d = a(j) - o * o / d;
    }
    C64::new(1.0, 0.0) / d
}

/// The linearisation of one steady drilling state: matrices and coefficients.
#[derive(Clone, Debug)]
pub struct Linearised {
    /// torsional M, C, K (paper frame, top clamped)
    pub torsion: [Tridiag; 3],
    /// axial M, C, K (the hook's frame, top moving at V₀: clamped)
    pub axial: [Tridiag; 3],
    /// k_w = n a ζ ε, N/m; k_t = ½ n a² ε, N
    pub kw: f64,
    pub kt: f64,
    /// Ω₀ (rad/s), V₀ (m/s), τ₀ = 2π/(nΩ₀) (s)
    pub omega0: f64,
    pub v0: f64,
    pub tau0: f64,
}

impl Linearised {
    /// Validates `p` (a [`Hook::Speed`] with `V₀ > 0`, `ω > 0`) and assembles.
    pub fn new(p: &Params) -> Result<Self> {
        p.validate_rgd()?;
        let v0 = match p.hook {
            Hook::Speed { speed_m_s } if speed_m_s > 0.0 => speed_m_s,
            _ => {
                return Err(Error::invalid("hook", 0.0, "the stability analysis needs Hook::Speed with speed_m_s > 0"))
            }
        };
        let om0 = p.rock_speed_rad_s;
        if om0 <= 0.0 {
            return Err(Error::invalid("rock_speed_rad_s", om0, "the stability analysis needs rock_speed_rad_s > 0"));
        }
        let b = p;
        let sm = StringModel::new(&b.string, b.alpha_per_s, b.beta_s, b.dt_s, Frame::Clamped)?;
        let am = p.axial.assemble(&b.string, p.hook);
        let ca = p.axial.damping(&am);
        Ok(Linearised {
            torsion: [sm.mass, sm.damping, sm.stiffness],
            axial: [am.mass, ca, am.stiffness],
            kw: p.drag_bit.wob_per_depth_n_m(),
            kt: p.drag_bit.torque_per_depth_n(),
            omega0: om0,
            v0,
            tau0: 2.0 * PI / (p.drag_bit.n_blades as f64 * om0),
        })
    }

    /// The bit's axial receptance H_a(s), m/N.
    pub fn h_axial(&self, s: C64) -> C64 {
        tip_receptance(&self.axial[0], &self.axial[1], &self.axial[2], s)
    }
    /// The bit's torsional receptance H_t(s), rad/(N·m).
    pub fn h_torsion(&self, s: C64) -> C64 {
        tip_receptance(&self.torsion[0], &self.torsion[1], &self.torsion[2], s)
    }

    /// The characteristic function D(s) (see the module docs).
    pub fn characteristic(&self, s: C64) -> C64 {
        let e = (-s * self.tau0).exp();
        let loop_gain = self.h_axial(s) * self.kw - self.h_torsion(s) * (self.v0 / self.omega0 * self.kt);
        C64::new(1.0, 0.0) + (C64::new(1.0, 0.0) - e) * loop_gain
    }
}

/// The result of the argument-principle count along the imaginary axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RootCount {
    /// zeros of D in the right half plane
    pub rhp_zeros: i64,
    /// the frequency (rad/s) where |D(iω)| is smallest on the axis, and that |D|
    pub min_abs_omega_rad_s: f64,
    pub min_abs: f64,
}

/// Counts the zeros of D with `Re s > 0`: `Z = −Δarg D(iω)/π` over `ω ∈ [0, ∞)`
/// (`D(0) = 1`, `D → 1` as `|s| → ∞` in the right half plane, no poles there: the
/// strings are damped). The axis is sampled with a step of at most `nΩ₀/64` and
/// 0.2 % of ω, halved wherever the phase turns by more than 0.3 rad, up to
/// `4 ω_max` of the strings (where `|D − 1| < 0.5` is checked).
pub fn rhp_zeros(lin: &Linearised, omega_max_rad_s: f64) -> Result<RootCount> {
    let d_at = |w: f64| lin.characteristic(C64::new(0.0, w));
    let period = 2.0 * PI / lin.tau0;
    let end = 4.0 * omega_max_rad_s;
    let mut w = 0.0;
    let mut dw_prev = d_at(0.0);
    let mut total = 0.0;
    let (mut min_w, mut min_a) = (0.0, dw_prev.norm());
    while w < end {
        let mut h = (period / 64.0).min((0.002 * w).max(0.002));
        loop {
            let dn = d_at(w + h);
            let dphi = (dn / dw_prev).arg();
            if dphi.abs() <= 0.3 || h < 1e-9 {
                total += dphi;
                w += h;
                dw_prev = dn;
                if dn.norm() < min_a {
                    min_a = dn.norm();
                    min_w = w;
                }
                break;
            }
            h *= 0.5;
        }
    }
    if (dw_prev - C64::new(1.0, 0.0)).norm() > 0.5 {
        return Err(Error::Numerical(format!(
            "D(iω) has not settled near 1 at ω = {end} rad/s: the root count is not reliable"
        )));
    }
    Ok(RootCount { rhp_zeros: (-total / PI).round() as i64, min_abs_omega_rad_s: min_w, min_abs: min_a })
}

/// The rightmost root of D found by Newton's method (numerical derivative) from the starts
/// `0.05 + iω` on the grid `ω = 0.5, 1.0, …, omega_top_rad_s`: the converged root
/// (`|D| < 1e-10`, `Im s > 0`) of largest real part, or `None`. It may miss roots (a start
/// need not converge to every one): use [`rhp_zeros`] for stability, this for the growth rate.
pub fn rightmost_root(lin: &Linearised, omega_top_rad_s: f64) -> Option<C64> {
    let mut best: Option<C64> = None;
    let mut w0 = 0.5;
    while w0 <= omega_top_rad_s {
        let mut s = C64::new(0.05, w0);
        for _ in 0..60 {
            let d = lin.characteristic(s);
            if d.norm() < 1e-10 {
                if s.im > 1e-6 && best.is_none_or(|b| s.re > b.re) {
                    best = Some(s);
                }
                break;
            }
            let h = 1e-6 * (1.0 + s.norm());
            let dd = (lin.characteristic(s + h) - lin.characteristic(s - h)) / (2.0 * h);
            s -= d / dd;
            if !s.re.is_finite() || s.norm() > 1e4 {
                break;
            }
        }
        w0 += 0.5;
    }
    best
}

/// The number of unstable roots of steady drilling at the parameters `p`.
pub fn unstable_roots(p: &Params) -> Result<RootCount> {
    let lin = Linearised::new(p)?;
    let (wt, wa) = p.rgd_omega_max()?;
    rhp_zeros(&lin, wt.max(wa))
}

/// The stability boundary in the rock (surface) speed: the bit speed `Ω₀` (rad/s) in
/// `[lo, hi]` above which steady drilling is stable, by bisection to `rel_tol`
/// (`p`'s other fields fixed). `lo` must be unstable and `hi` stable.
pub fn boundary_speed(p: &Params, lo: f64, hi: f64, rel_tol: f64) -> Result<f64> {
    let at = |w: f64| -> Result<bool> {
        let mut q = p.clone();
        q.rock_speed_rad_s = w;
        Ok(unstable_roots(&q)?.rhp_zeros > 0)
    };
    if !at(lo)? || at(hi)? {
        return Err(Error::Numerical(format!(
            "no single stability boundary bracketed in [{lo}, {hi}] rad/s (unstable at lo, stable at hi expected)"
        )));
    }
    let (mut a, mut b) = (lo, hi);
    while b - a > rel_tol * b {
        let m = 0.5 * (a + b);
        if at(m)? {
            a = m;
        } else {
            b = m;
        }
    }
    Ok(0.5 * (a + b))
}

/// The growth rate (1/s) of the bit-speed oscillation in simulation: [`Rgd::new_steady`]
/// with the kick `kick_rad_s` (no noise: `bit.noise_intensity` must be 0), run for
/// `p.duration_s`; the maxima of `|Ω − Ω₀|` over windows of `window_s` seconds,
/// and the least-squares slope of their logarithm from a third of the run on
/// (the decay of the kick's other modes is over by then), up to the
/// window where the amplitude first exceeds `100·|kick|` (still linear: the fit stops
/// before the oscillation saturates into stick-slip). Positive: the oscillation grows.
pub fn simulated_growth_rate(p: &Params, kick_rad_s: f64, window_s: f64) -> Result<f64> {
    if p.bit.noise_intensity != 0.0 {
        return Err(Error::invalid(
            "bit.noise_intensity",
            p.bit.noise_intensity,
            "must be 0 for the growth rate of the deterministic linearisation",
        ));
    }
    let mut m = Rgd::new_steady(p, 1, kick_rad_s)?;
    let om0 = p.rock_speed_rad_s;
    let n_steps = p.n_steps();
    let per = ((window_s / p.dt_s).round() as usize).max(1);
    let cap = 100.0 * kick_rad_s.abs();
    let mut maxima = Vec::new();
    let mut cur: f64 = 0.0;
    for i in 0..n_steps {
        let s = m.advance()?;
        cur = cur.max((s.bit_speed_rad_s - om0).abs());
        if (i + 1) % per == 0 {
            maxima.push(cur);
            if cur > cap {
                break;
            }
            cur = 0.0;
        }
    }
    let skip = (n_steps / per / 3).max(2);
    let pts: Vec<(f64, f64)> =
        maxima.iter().enumerate().skip(skip).map(|(j, &a)| (j as f64 * window_s, a.max(1e-300).ln())).collect();
    if pts.len() < 3 {
        if maxima.last().is_some_and(|&a| a > cap) {
            return Ok(f64::INFINITY); // grew by 100 within three windows
        }
        return Err(Error::invalid("duration_s", p.duration_s, "too short for 5 windows of window_s"));
    }
    let nf = pts.len() as f64;
    let (mx, my) = (pts.iter().map(|p| p.0).sum::<f64>() / nf, pts.iter().map(|p| p.1).sum::<f64>() / nf);
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
    Ok(sxy / sxx)
}

/// The simulated onset: the bit speed (rad/s) in `[lo, hi]` where
/// [`simulated_growth_rate`] changes sign (growing at `lo`, decaying at `hi`), by bisection to `rel_tol`.
pub fn simulated_onset_speed(p: &Params, lo: f64, hi: f64, rel_tol: f64, kick_rel: f64, window_s: f64) -> Result<f64> {
    let grows = |w: f64| -> Result<bool> {
        let mut q = p.clone();
        q.rock_speed_rad_s = w;
        Ok(simulated_growth_rate(&q, kick_rel * w, window_s)? > 0.0)
    };
    if !grows(lo)? || grows(hi)? {
        return Err(Error::Numerical(format!(
            "no single simulated onset bracketed in [{lo}, {hi}] rad/s (growth at lo, decay at hi expected)"
        )));
    }
    let (mut a, mut b) = (lo, hi);
    while b - a > rel_tol * b {
        let m = 0.5 * (a + b);
        if grows(m)? {
            a = m;
        } else {
            b = m;
        }
    }
    Ok(0.5 * (a + b))
}
