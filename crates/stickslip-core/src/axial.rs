//! Axial finite elements of the drill string, on the torsional mesh.
//!
//! Every element of [`DrillString::elements`] is also a two-node bar element:
//! stiffness `EA/l [[1,−1],[−1,1]]`, consistent mass `ρAl/6 [[2,1],[1,2]]`
//! (`A = π(D² − d²)/4`), and the consistent gravity load `ρAgl/2` at each of
//! its nodes. Assembled, both matrices are symmetric tridiagonal like the
//! torsional ones; damping is Rayleigh's `C = αM + βK`.
//!
//! The axial DOF is the displacement of a node, positive downwards (m). The
//! hook is the boundary condition at the top node:
//! * [`Hook::Speed`]: the top moves down at a prescribed constant speed (the
//!   hoisting speed, negative when hoisting). The DOFs are the displacements
//!   relative to the top (the top node removed, as the torsional paper frame
//!   removes the clamped top): the frame moving with the top is inertial, and
//!   the bit's depth is `U = V₀t + y_bit`.
//! * [`Hook::Load`]: a prescribed hook load (upward force, N) at a free top
//!   node; the DOFs are the absolute displacements of every node.
//!
//! The weight on bit (WOB) is what the bit law returns, never an input.

use std::f64::consts::PI;

use crate::model::{generalized_eigen, max_eigenvalue, DrillString, Modes, Section, Tridiag};
use crate::tridiag::TridiagFactor;
use crate::Result;

/// Steel's Young's modulus E, Pa.
pub const STEEL_YOUNG_MODULUS_PA: f64 = 2.1e11;
/// Standard gravity g, m/s².
pub const GRAVITY_M_S2: f64 = 9.80665;
/// The fastest hoisting speed accepted (either way), m/s.
pub const MAX_HOOK_SPEED_M_S: f64 = 10.0;
/// The largest hook load accepted, N.
pub const MAX_HOOK_LOAD_N: f64 = 1.0e8;

/// Cross-section area of a section A = π(D² − d²)/4, m².
pub fn area_m2(s: &Section) -> f64 {
    PI / 4.0 * (s.outer_diameter_m * s.outer_diameter_m - s.inner_diameter_m * s.inner_diameter_m)
}

/// The ranges of [`Hook`] and [`AxialString`]: rows of [`crate::env::FIELD_BOUNDS`].
pub mod bounds {
    use super::{MAX_HOOK_LOAD_N, MAX_HOOK_SPEED_M_S};
    use crate::bounds::FieldBound as F;
    use crate::model::MAX_RAYLEIGH;

    pub const HOOK_SPEED: F =
        F::new("Hook", "speed_m_s", -MAX_HOOK_SPEED_M_S, MAX_HOOK_SPEED_M_S, "m/s").also("with kind \"speed\"");
    pub const HOOK_LOAD: F = F::new("Hook", "load_n", 0.0, MAX_HOOK_LOAD_N, "N").also("with kind \"load\"");
    /// [`super::AxialString`]'s fields, in its order.
    pub const AXIAL: [F; 5] = [
        F::new("AxialString", "young_modulus_pa", 1.0e3, 1.0e13, "Pa"),
        F::new("AxialString", "gravity_m_s2", 0.0, 100.0, "m/s^2"),
        F::new("AxialString", "alpha_per_s", 0.0, MAX_RAYLEIGH, "1/s"),
        F::new("AxialString", "beta_s", 0.0, MAX_RAYLEIGH, "s"),
        F::new("AxialString", "mass_lumping", 0.0, 1.0, "-"),
    ];
}

/// The hook: the axial boundary condition at the top of the string.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Hook {
    /// The top moves down at this constant speed, m/s (the hoisting speed; < 0 hoists).
    Speed { speed_m_s: f64 },
    /// The top is free and carries this hook load (upward), N.
    Load { load_n: f64 },
}

impl Hook {
    /// The names of the kinds (`hook.kind` in Python).
    pub const NAMES: [&'static str; 2] = ["speed", "load"];
    pub fn kind(&self) -> &'static str {
        match self {
            Hook::Speed { .. } => "speed",
            Hook::Load { .. } => "load",
        }
    }
    pub fn validate(&self) -> Result<()> {
        match *self {
            Hook::Speed { speed_m_s } => bounds::HOOK_SPEED.check(speed_m_s),
            Hook::Load { load_n } => bounds::HOOK_LOAD.check(load_n),
        }
    }
}

/// The axial properties of the string: one Young's modulus for every section, gravity, and
/// the axial Rayleigh damping `C_a = α_a M_a + β_a K_a`.
#[derive(Clone, Debug, PartialEq)]
pub struct AxialString {
    /// Young's modulus E of every section, Pa.
    pub young_modulus_pa: f64,
    /// Gravity g along the string, m/s² (0: no weight; a vertical well is g).
    pub gravity_m_s2: f64,
    /// α_a of the axial Rayleigh damping, 1/s (on the velocities of the frame's unknowns).
    pub alpha_per_s: f64,
    /// β_a of the axial Rayleigh damping, s.
    pub beta_s: f64,
    /// The share λ of lumped mass in every element's mass matrix, `(1 − λ) M_consistent + λ
    /// M_lumped`, in [0, 1]: 0 (the default) the consistent mass, whose frequencies are high by
    /// `(kh)²/24`; ½ the mixed mass, whose leading error cancels (the paper string's first three
    /// axial modes within 1.1e-4 at its default mesh, against 1.04e-3 for mode 2 with 0).
    pub mass_lumping: f64,
}

impl Default for AxialString {
    fn default() -> Self {
        AxialString {
            young_modulus_pa: STEEL_YOUNG_MODULUS_PA,
            gravity_m_s2: GRAVITY_M_S2,
            alpha_per_s: 0.0,
            beta_s: 1.0e-3,
            mass_lumping: 0.0,
        }
    }
}

/// Assembled axial matrices and the gravity load of every node.
#[derive(Clone, Debug)]
pub struct AxialMatrices {
    pub mass: Tridiag,
    pub stiffness: Tridiag,
    /// the consistent gravity load of every DOF, N (downwards)
    pub gravity_n: Vec<f64>,
}

impl AxialString {
    pub fn validate(&self) -> Result<()> {
        let values = [self.young_modulus_pa, self.gravity_m_s2, self.alpha_per_s, self.beta_s, self.mass_lumping];
        bounds::AXIAL.iter().zip(values).try_for_each(|(b, v)| b.check(v))
    }

    /// The axial damping matrix `α_a M + β_a K` of assembled matrices.
    pub fn damping(&self, a: &AxialMatrices) -> Tridiag {
        a.mass.combine(self.alpha_per_s, &a.stiffness, self.beta_s)
    }

    /// Mass, stiffness and gravity load of every node (the top node free).
    pub fn assemble_free(&self, string: &DrillString) -> AxialMatrices {
        let mut n = 1;
        for s in &string.sections {
            n += s.n_elements;
        }
        let mut m = Tridiag::zeros(n);
        let mut k = Tridiag::zeros(n);
        let mut f = vec![0.0; n];
        let mut e = 0;
        for s in &string.sections {
            let l = s.length_m / s.n_elements as f64;
            let a = area_m2(s);
            let ke = self.young_modulus_pa * a / l;
            let me = s.density_kg_m3 * a * l / 6.0;
            let fe = 0.5 * s.density_kg_m3 * a * l * self.gravity_m_s2;
            // (1 − λ) ρAl/6 [2 1; 1 2] + λ ρAl/2 I (λ = 0: the consistent mass, bit for bit)
            let lam = self.mass_lumping;
            let (md, mo) = if lam == 0.0 {
                (2.0 * me, me)
            } else {
                ((2.0 * me).mul_add(1.0 - lam, 3.0 * me * lam), me * (1.0 - lam))
            };
            for _ in 0..s.n_elements {
                k.diag[e] += ke;
                k.diag[e + 1] += ke;
                k.off[e] -= ke;
                m.diag[e] += md;
                m.diag[e + 1] += md;
                m.off[e] += mo;
                f[e] += fe;
                f[e + 1] += fe;
                e += 1;
            }
        }
        AxialMatrices { mass: m, stiffness: k, gravity_n: f }
    }

    /// The matrices of the hook's frame: the top node removed for [`Hook::Speed`].
    pub fn assemble(&self, string: &DrillString, hook: Hook) -> AxialMatrices {
        let f = self.assemble_free(string);
        match hook {
            Hook::Speed { .. } => AxialMatrices {
                mass: drop_first(&f.mass),
                stiffness: drop_first(&f.stiffness),
                gravity_n: f.gravity_n[1..].to_vec(),
            },
            Hook::Load { .. } => f,
        }
    }

    /// An upper bound of the axial ω_max²: the largest element eigenvalue 12 E/(ρ l² (1 + 2λ))
    /// (λ = `mass_lumping`: 12 E/(ρ l²) for the consistent mass, 4 E/(ρ l²) lumped).
    pub fn eigenvalue_bound(&self, string: &DrillString) -> f64 {
        1.01 * string
            .sections
            .iter()
            .map(|s| {
                let l = s.length_m / s.n_elements as f64;
                12.0 * self.young_modulus_pa / (s.density_kg_m3 * l * l * (1.0 + 2.0 * self.mass_lumping))
            })
            .fold(0.0, f64::max)
    }

    /// The highest axial natural frequency ω_max of the hook's frame, rad/s.
    pub fn omega_max(&self, string: &DrillString, hook: Hook) -> Result<f64> {
        string.validate()?;
        self.validate()?;
        let a = self.assemble(string, hook);
        Ok(max_eigenvalue(&a.mass, &a.stiffness, self.eigenvalue_bound(string)).sqrt())
    }

    /// Axial natural frequencies (rad/s, ascending) and mode shapes of the string
    /// fixed at the top and free at the bit (the bit off bottom, [`Hook::Speed`]).
    pub fn modes_clamped(&self, string: &DrillString) -> Result<Modes> {
        string.validate()?;
        self.validate()?;
        let a = self.assemble(string, Hook::Speed { speed_m_s: 0.0 });
        generalized_eigen(&a.mass, &a.stiffness)
    }

    /// The static displacement (m, per DOF of the hook's frame) of the string
    /// hanging under gravity with the bit pressed by `wob_n` (upward): element
    /// by element from the tension `N_e` (N), elongation `N_e l/(EA)`. For
    /// [`Hook::Speed`] the top is fixed (displacements relative to it); for
    /// [`Hook::Load`] the bit's displacement is 0. Returns the displacements and
    /// the tension in the top element (the hook load's static value), N.
    pub fn static_state(&self, string: &DrillString, hook: Hook, wob_n: f64) -> (Vec<f64>, f64) {
        let f = self.assemble_free(string).gravity_n;
        let n = f.len();
        // tension of element e (between nodes e and e+1): the weight below it minus the WOB
        let mut below = vec![0.0; n];
        let mut acc = -wob_n;
        for j in (1..n).rev() {
            acc += f[j];
            below[j - 1] = acc;
        }
        let mut y = vec![0.0; n];
        let mut e = 0;
        for s in &string.sections {
            let l = s.length_m / s.n_elements as f64;
            let ea = self.young_modulus_pa * area_m2(s);
            for _ in 0..s.n_elements {
                y[e + 1] = y[e] + below[e] * l / ea;
                e += 1;
            }
        }
        let top_tension = below[0];
        match hook {
            Hook::Speed { .. } => (y[1..].to_vec(), top_tension),
            Hook::Load { .. } => {
                let yb = y[n - 1];
                (y.iter().map(|v| v - yb).collect(), top_tension)
            }
        }
    }
}

/// One row of [`Chain::forward_lanes`]: `c` = (Bm diag, Bk diag, Bm prev, Bk prev, Bm next, Bk
/// next), `nl` = −l, the load `fj`, the neighbours `nb` = (q prev, v prev, q next, v next): the
/// operations of [`Chain::forward`]'s row, with its branches on `P` (a previous row) and `N` (a
/// next row).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn lane_row<const L: usize, const P: bool, const N: bool>(
    c: [f64; 6],
    nl: f64,
    fj: f64,
    dt: f64,
    nb: [[f64; L]; 4],
    q: [f64; L],
    v: [f64; L],
    ym: [f64; L],
) -> [f64; L] {
    let [qp, vp, qn, vn] = nb;
    let mut r = [0.0; L];
    for i in 0..L {
        let mut s = c[0] * v[i];
        s = c[1].mul_add(q[i], s);
        if P {
            s = c[2].mul_add(vp[i], s);
            s = c[3].mul_add(qp[i], s);
        }
        if N {
            s = c[4].mul_add(vn[i], s);
            s = c[5].mul_add(qn[i], s);
        }
        s = dt.mul_add(fj, s);
        r[i] = nl.mul_add(ym[i], s);
    }
    r
}

fn drop_first(t: &Tridiag) -> Tridiag {
    Tridiag { diag: t.diag[1..].to_vec(), off: t.off[1..].to_vec() }
}

/// One chain of DOFs stepped by the central difference scheme in velocity form,
/// `(M + Δt/2 C) v_{i+½} = (M − Δt/2 C) v_{i−½} − Δt K q_i + Δt f_i`, `q_{i+1} = q_i + Δt v_{i+½}`
/// (the scheme of [`crate::kernel::Sweep`], for one sample with a load on every DOF):
/// a forward sweep leaves the last DOF (the bit) as the last unknown, so a bit
/// law can set the bit's new velocity `v_bit = v_free + g F` exactly, then a
/// back substitution finishes the step.
#[derive(Clone, Debug)]
pub struct Chain {
    pub n: usize,
    pub dt: f64,
    pub mass: Tridiag,
    pub stiffness: Tridiag,
    pub damping: Tridiag,
    bm: Tridiag,
    bk: Tridiag,
    l: Vec<f64>,
    off_dinv: Vec<f64>,
    dinv: Vec<f64>,
    /// the bit's velocity change per unit bit force over one step, Δt/d_bit
    pub g: f64,
}

impl Chain {
    pub fn new(mass: Tridiag, stiffness: Tridiag, damping: Tridiag, dt: f64) -> Self {
        let n = mass.len();
        let a = mass.combine(1.0, &damping, 0.5 * dt);
        let bm = mass.combine(1.0, &damping, -0.5 * dt);
        let bk = stiffness.combine(-dt, &stiffness, 0.0);
        let TridiagFactor { l, dinv, .. } = TridiagFactor::new(&a);
        let g = dt * dinv[n - 1];
        let off_dinv = (0..n).map(|j| if j + 1 < n { a.off[j] * dinv[j] } else { 0.0 }).collect();
        Chain { n, dt, off_dinv, mass, stiffness, damping, bm, bk, l, dinv, g }
    }

    /// The right-hand side with the load `f` (N per DOF) and the forward
    /// elimination into `y`; returns the bit's velocity under zero bit force.
    #[inline(always)]
    pub fn forward(&self, q: &[f64], v: &[f64], f: &[f64], y: &mut [f64]) -> f64 {
        let n = self.n;
        let mut ym = 0.0;
        for j in 0..n {
            let mut s = self.bm.diag[j] * v[j];
            s = self.bk.diag[j].mul_add(q[j], s);
            if j > 0 {
                s = self.bm.off[j - 1].mul_add(v[j - 1], s);
                s = self.bk.off[j - 1].mul_add(q[j - 1], s);
            }
            if j + 1 < n {
                s = self.bm.off[j].mul_add(v[j + 1], s);
                s = self.bk.off[j].mul_add(q[j + 1], s);
            }
            s = self.dt.mul_add(f[j], s);
            let r = (-self.l[j]).mul_add(ym, s);
            y[j] = r;
            ym = r;
        }
        y[n - 1] * self.dinv[n - 1]
    }

    /// Back substitution from the bit's new velocity `vbit`; updates q and v.
    #[inline(always)]
    pub fn back(&self, q: &mut [f64], v: &mut [f64], y: &[f64], vbit: f64) {
        let n = self.n;
        let dt = self.dt;
        v[n - 1] = vbit;
        q[n - 1] = dt.mul_add(vbit, q[n - 1]);
        let mut xp = vbit;
        for j in (0..n - 1).rev() {
            // (y_j − off_j x_{j+1})·dinv_j with the product by dinv off the serial chain
            let x = (-self.off_dinv[j]).mul_add(xp, y[j] * self.dinv[j]);
            q[j] = dt.mul_add(x, q[j]);
            v[j] = x;
            xp = x;
        }
    }

    /// [`Chain::forward`] of `L` samples side by side (`[f64; L]` per DOF, the same load `f` on
    /// every lane): each lane does exactly the floating-point operations of a one-sample call,
    /// in the same order, so a lane's bits never depend on `L` (the SIMD loops run over lanes).
    /// The first and the last row are peeled off, so that the middle rows run one branch-free
    /// body (the scalar's branches on the row, resolved at compile time).
    #[inline(always)]
    pub fn forward_lanes<const L: usize>(
        &self,
        q: &[[f64; L]],
        v: &[[f64; L]],
        f: &[f64],
        y: &mut [[f64; L]],
    ) -> [f64; L] {
        let n = self.n;
        let (q, v, f, y) = (&q[..n], &v[..n], &f[..n], &mut y[..n]);
        let (bd, kd, bo, ko, l) = (&self.bm.diag[..n], &self.bk.diag[..n], &self.bm.off, &self.bk.off, &self.l[..n]);
        let dt = self.dt;
        let zero = [0.0; L];
        if n == 1 {
            let r = lane_row::<L, false, false>(
                [bd[0], kd[0], 0.0, 0.0, 0.0, 0.0],
                -l[0],
                f[0],
                dt,
                [zero; 4],
                q[0],
                v[0],
                zero,
            );
            y[0] = r;
        } else {
            let mut ym = lane_row::<L, false, true>(
                [bd[0], kd[0], 0.0, 0.0, bo[0], ko[0]],
                -l[0],
                f[0],
                dt,
                [zero, zero, q[1], v[1]],
                q[0],
                v[0],
                zero,
            );
            y[0] = ym;
            let (bo, ko) = (&bo[..n - 1], &ko[..n - 1]);
            for j in 1..n - 1 {
                let r = lane_row::<L, true, true>(
                    [bd[j], kd[j], bo[j - 1], ko[j - 1], bo[j], ko[j]],
                    -l[j],
                    f[j],
                    dt,
                    [q[j - 1], v[j - 1], q[j + 1], v[j + 1]],
                    q[j],
                    v[j],
                    ym,
                );
                y[j] = r;
                ym = r;
            }
            let j = n - 1;
            y[j] = lane_row::<L, true, false>(
                [bd[j], kd[j], bo[j - 1], ko[j - 1], 0.0, 0.0],
                -l[j],
                f[j],
                dt,
                [q[j - 1], v[j - 1], zero, zero],
                q[j],
                v[j],
                ym,
            );
        }
        let d = self.dinv[n - 1];
        let mut out = [0.0; L];
        for i in 0..L {
            out[i] = y[n - 1][i] * d;
        }
        out
    }

    /// [`Chain::back`] of `L` samples side by side (the same operations per lane).
    #[inline(always)]
    pub fn back_lanes<const L: usize>(&self, q: &mut [[f64; L]], v: &mut [[f64; L]], y: &[[f64; L]], vbit: [f64; L]) {
        let n = self.n;
        let dt = self.dt;
        let (q, v, y) = (&mut q[..n], &mut v[..n], &y[..n]);
        let (od, di) = (&self.off_dinv[..n], &self.dinv[..n]);
        v[n - 1] = vbit;
        for i in 0..L {
            q[n - 1][i] = dt.mul_add(vbit[i], q[n - 1][i]);
        }
        let mut xp = vbit;
        for j in (0..n - 1).rev() {
            let (o, d) = (-od[j], di[j]);
            let mut x = [0.0; L];
            for i in 0..L {
                x[i] = o.mul_add(xp[i], y[j][i] * d);
            }
            for i in 0..L {
                q[j][i] = dt.mul_add(x[i], q[j][i]);
            }
            v[j] = x;
            xp = x;
        }
    }

    /// `v_{−½}` of the start `q_{−1} = q_0 − Δt q̇_0 + Δt²/2 q̈_0`:
    /// `q̈_0 = M⁻¹(f_0 − C q̇_0 − K q_0)`, `f_0` the full load of step 0.
    pub fn start_velocity(&self, q0: &[f64], v0: &[f64], f0: &[f64]) -> Vec<f64> {
        let kq = self.stiffness.mul_vec(q0);
        let cv = self.damping.mul_vec(v0);
        let rhs: Vec<f64> = (0..self.n).map(|j| f0[j] - kq[j] - cv[j]).collect();
        let acc = self.mass.solve(&rhs);
        (0..self.n).map(|j| v0[j] - 0.5 * self.dt * acc[j]).collect()
    }
}
