//! The bit-rock law, the central-difference integrator and a single simulation.
//!
//! # Frame (the paper's)
//! The top of the string is clamped (q = 0) and the rock turns at the constant
//! speed ω. `q` is the twist of each node, rad; the bit's speed relative to the
//! rock is `u = ω − q̇_bit` (rad/s), which in the earth frame is the bit's own
//! rotary speed: `u = 0` means the bit is stuck.
//!
//! # Equation of motion (eq. 2, 3)
//! `M q̈ + C q̇ + K q = T e_bit`, `C = αM + βK`, with the bit torque (eq. 4-8, 13)
//! `T = a + b sin(Nωt) + T1 + ξ`, `ξ_i = sqrt(2πS/Δt) U_i`, `U_i ~ N(0, 1)`.
//!
//! # Integrator (eq. 9-12)
//! The central difference scheme `M(q_{i+1} − 2q_i + q_{i−1})/Δt² + C(q_{i+1} − q_{i−1})/(2Δt)
//! + K q_i = T_i` is carried in its algebraically identical velocity form with
//! `v_{i+½} = (q_{i+1} − q_i)/Δt`:
//! `(M + Δt/2 C) v_{i+½} = (M − Δt/2 C) v_{i−½} − Δt K q_i + Δt T_i e_bit`, `q_{i+1} = q_i + Δt v_{i+½}`.
//! One step is a fused tridiagonal matrix-vector product and Thomas forward
//! sweep from the top to the bit, the bit-rock law at the bit (the last unknown
//! of the sweep, so the law sees exactly how the bit torque moves the bit), and
//! a back substitution. The start uses `q_{−1} = q_0 − Δt q̇_0 + Δt²/2 q̈_0`.
//!
//! # Stick laws
//! Both read the bit velocity as the backward difference `v_{i−½}`, so
//! `u_i = ω − (q_i − q_{i−1})/Δt`.
//! * [`StickLaw::Paper`], eqs. 5-6 as written: inside the band `|u| ≤ e` a
//!   constant torque `W r_b μ1`; outside, `W r_b μ2(|u|) sgn(u)` (eq. 7).
//! * [`StickLaw::Karnopp`]: the friction torque that would make the next bit
//!   velocity exactly the rock's (`u_{i+½} = 0`) is computed; the bit holds if
//!   it is within `W r_b μ1` and the bit was stuck or its relative speed would
//!   cross zero within the step; otherwise kinetic friction applies with the
//!   sign of `u` (of the holding torque at break-away).

use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;

use crate::model::{DrillString, Tridiag, TridiagFactor};
use crate::{check, Error, Result};

/// How the bit behaves inside the stick band. See the module docs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StickLaw {
    Paper,
    Karnopp,
}

impl StickLaw {
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "paper" => Ok(StickLaw::Paper),
            "karnopp" => Ok(StickLaw::Karnopp),
            _ => Err(Error::InvalidParameter {
                field: "bit.stick_law".into(),
                value: f64::NAN,
                allowed: format!("'{name}' is not one of 'paper', 'karnopp'"),
            }),
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            StickLaw::Paper => "paper",
            StickLaw::Karnopp => "karnopp",
        }
    }
}

/// The bit-rock interaction (eqs. 4-7, 13). Defaults: Table 2 as reconstructed.
#[derive(Clone, Debug, PartialEq)]
pub struct BitRock {
    /// `a` of eq. 4: mean cutting torque, N·m.
    pub cutting_torque_nm: f64,
    /// `b` of eq. 4: amplitude of the cutting ripple, N·m.
    pub cutting_ripple_nm: f64,
    /// `N` of eq. 4: number of cutters (the ripple is at Nω).
    pub n_cutters: f64,
    /// `W`: weight on bit, N.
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
        check::finite(&f("cutting_torque_nm"), self.cutting_torque_nm)?;
        check::non_negative(&f("cutting_ripple_nm"), self.cutting_ripple_nm, "N*m")?;
        check::non_negative(&f("n_cutters"), self.n_cutters, "-")?;
        check::non_negative(&f("wob_n"), self.wob_n, "N")?;
        check::positive(&f("bit_radius_m"), self.bit_radius_m, "m")?;
        check::non_negative(&f("mu_static"), self.mu_static, "-")?;
        check::non_negative(&f("mu_sb"), self.mu_sb, "-")?;
        check::non_negative(&f("mu_cb"), self.mu_cb, "-")?;
        check::non_negative(&f("gamma_b_s_per_rad"), self.gamma_b_s_per_rad, "s/rad")?;
        check::positive(&f("stick_band_rad_s"), self.stick_band_rad_s, "rad/s")?;
        check::non_negative(&f("noise_intensity"), self.noise_intensity, "(N*m)^2*s/rad")
    }

    /// Kinetic friction coefficient μ2 of eq. 7 at relative speed `u`, rad/s.
    pub fn mu_kinetic(&self, u: f64) -> f64 {
        self.mu_cb + (self.mu_sb - self.mu_cb) * (-self.gamma_b_s_per_rad * u.abs()).exp()
    }
}

/// Everything a paper-frame simulation needs. Defaults: Tables 1-2 as reconstructed.
#[derive(Clone, Debug, PartialEq)]
pub struct Params {
    pub string: DrillString,
    pub bit: BitRock,
    /// ω: the rock's (ground's) rotary speed, rad/s.
    pub rock_speed_rad_s: f64,
    /// α of eq. 3, 1/s.
    pub alpha_per_s: f64,
    /// β of eq. 3, s.
    pub beta_s: f64,
    /// Δt, s.
    pub dt_s: f64,
    /// Simulated time, s.
    pub duration_s: f64,
}

/// The largest number of time steps one simulation may take.
pub const MAX_STEPS: usize = 2_000_000_000;

impl Params {
    pub fn paper() -> Self {
        Params {
            string: DrillString::paper(),
            bit: BitRock::paper(),
            rock_speed_rad_s: 10.0,
            alpha_per_s: 0.03,
            beta_s: 0.03,
            dt_s: 0.002,
            duration_s: 200.0,
        }
    }

    /// Checks every field, then the time step against the stability limit.
    pub fn validate(&self) -> Result<()> {
        self.string.validate()?;
        self.bit.validate()?;
        check::non_negative("rock_speed_rad_s", self.rock_speed_rad_s, "rad/s")?;
        check::non_negative("alpha_per_s", self.alpha_per_s, "1/s")?;
        check::non_negative("beta_s", self.beta_s, "s")?;
        check::positive("dt_s", self.dt_s, "s")?;
        check::positive("duration_s", self.duration_s, "s")?;
        let steps = self.duration_s / self.dt_s;
        if steps > MAX_STEPS as f64 {
            return Err(Error::invalid(
                "duration_s",
                self.duration_s,
                format!("duration_s/dt_s must be at most {MAX_STEPS} steps"),
            ));
        }
        let (limit, omega_max) = self.stability_limit()?;
        if self.dt_s >= limit {
            return Err(Error::UnstableTimeStep { dt_s: self.dt_s, limit_s: limit, omega_max_rad_s: omega_max });
        }
        Ok(())
    }

    /// The central-difference stability limit 2/ω_max (s) and ω_max (rad/s), eq. 10.
    pub fn stability_limit(&self) -> Result<(f64, f64)> {
        self.string.validate()?;
        let modes = self.string.modes_clamped()?;
        let w = *modes.omega_rad_s.last().unwrap_or(&0.0);
        Ok((2.0 / w, w))
    }

    /// Number of time steps: `round(duration_s / dt_s)`.
    pub fn n_steps(&self) -> usize {
        (self.duration_s / self.dt_s).round().max(1.0) as usize
    }
}

/// A per-sample random stream: independent of every other sample's and of the
/// order in which samples run.
pub fn sample_rng(seed: u64, sample: u64) -> Xoshiro256PlusPlus {
    fn splitmix(mut z: u64) -> u64 {
        z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    Xoshiro256PlusPlus::seed_from_u64(splitmix(splitmix(seed) ^ sample.wrapping_mul(0xD1B5_4A32_D192_ED03)))
}

/// Precomputed matrices and constants of one parameter set, shared by all samples.
/// The low-level stepping API: most users want [`simulate`] or [`crate::monte_carlo`].
#[derive(Clone, Debug)]
pub struct Integrator {
    pub n: usize,
    pub dt: f64,
    // (M − Δt/2 C): diagonal and off-diagonal
    bm_d: Vec<f64>,
    bm_o: Vec<f64>,
    // (−Δt K)
    bk_d: Vec<f64>,
    bk_o: Vec<f64>,
    // factor of A = M + Δt/2 C
    fa: TridiagFactor,
    // matrices for the start
    mass: Tridiag,
    stiff: Tridiag,
    damp: Tridiag,
    /// bit velocity change per unit bit torque in one step, (rad/s)/(N·m)
    g: f64,
    /// stiffness of the top element, N·m/rad
    pub top_k: f64,
    omega: f64,
    a: f64,
    b: f64,
    n_omega: f64,
    wr_mu1: f64,
    wr_cb: f64,
    wr_d: f64,
    gamma: f64,
    band: f64,
    noise_amp: f64,
    law: StickLaw,
}

impl Integrator {
    /// Validates `p` (including the stability limit) and precomputes the step.
    pub fn new(p: &Params) -> Result<Self> {
        p.validate()?;
        let fe = p.string.assemble_clamped();
        let n = fe.mass.len();
        let dt = p.dt_s;
        let damp = fe.mass.combine(p.alpha_per_s, &fe.stiffness, p.beta_s);
        let a = fe.mass.combine(1.0, &damp, 0.5 * dt);
        let bm = fe.mass.combine(1.0, &damp, -0.5 * dt);
        let bk = fe.stiffness.combine(-dt, &fe.stiffness, 0.0);
        let fa = TridiagFactor::new(&a);
        let g = dt * fa.dinv[n - 1];
        let els = p.string.elements();
        let b = &p.bit;
        let wr = b.wob_n * b.bit_radius_m;
        Ok(Integrator {
            n,
            dt,
            bm_d: bm.diag,
            bm_o: bm.off,
            bk_d: bk.diag,
            bk_o: bk.off,
            fa,
            mass: fe.mass,
            stiff: fe.stiffness,
            damp,
            g,
            top_k: els[0].gj_nm2 / els[0].length_m,
            omega: p.rock_speed_rad_s,
            a: b.cutting_torque_nm,
            b: b.cutting_ripple_nm,
            n_omega: b.n_cutters * p.rock_speed_rad_s,
            wr_mu1: wr * b.mu_static,
            wr_cb: wr * b.mu_cb,
            wr_d: wr * (b.mu_sb - b.mu_cb),
            gamma: b.gamma_b_s_per_rad,
            band: b.stick_band_rad_s,
            noise_amp: (2.0 * std::f64::consts::PI * b.noise_intensity / dt).sqrt(),
            law: b.stick_law,
        })
    }

    /// Mass matrix M of the clamped string (DOF 0 below the top, the last the bit).
    pub fn mass(&self) -> &Tridiag {
        &self.mass
    }
    /// Stiffness matrix K.
    pub fn stiffness(&self) -> &Tridiag {
        &self.stiff
    }
    /// Damping matrix C = αM + βK.
    pub fn damping(&self) -> &Tridiag {
        &self.damp
    }

    /// The friction torque of the kinetic law at relative speed `u` in the
    /// direction `dir` (±1 or 0).
    #[inline(always)]
    fn kinetic(&self, u: f64, dir: f64) -> f64 {
        dir * (self.wr_cb + self.wr_d * (-self.gamma * u.abs()).exp())
    }
}

#[inline(always)]
fn sgn(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// What one step reports per lane, at the time `t_i` of the step's start.
#[derive(Clone, Copy, Debug)]
pub struct StepOut<const L: usize> {
    /// relative bit speed read by the friction law, u_i = ω − v_{i−½}, rad/s
    pub u: [f64; L],
    /// the stick decision of this step
    pub stuck: [bool; L],
    /// total bit torque T_i applied over the step, N·m
    pub torque: [f64; L],
}

/// `L` independent samples stepped together, laid out lane-innermost so that
/// every loop over lanes is a SIMD loop. Each lane does exactly the floating
/// point operations a one-lane block would do, so a sample's path does not
/// depend on which block, or how wide a block, it ran in.
pub struct Block<const L: usize> {
    pub q: Vec<[f64; L]>,
    /// v_{i−½}; before the first step, the initial velocity q̇_0
    pub v: Vec<[f64; L]>,
    y: Vec<[f64; L]>,
    pub stuck: [bool; L],
    rngs: Vec<Xoshiro256PlusPlus>,
    pub step: u64,
}

impl<const L: usize> Block<L> {
    /// All lanes at rest in the paper frame (q = 0, q̇ = 0), so the bit first
    /// slides at the full speed ω relative to the rock.
    pub fn from_rest(it: &Integrator, seed: u64, first_sample: u64) -> Self {
        Block {
            q: vec![[0.0; L]; it.n],
            v: vec![[0.0; L]; it.n],
            y: vec![[0.0; L]; it.n],
            stuck: [false; L],
            rngs: (0..L as u64).map(|k| sample_rng(seed, first_sample + k)).collect(),
            step: 0,
        }
    }

    #[inline(always)]
    pub fn bit_q(&self) -> [f64; L] {
        self.q[self.q.len() - 1]
    }

    /// Advance every lane by one time step.
    #[inline]
    pub fn advance(&mut self, it: &Integrator) -> StepOut<L> {
        let n = it.n;
        let nb = n - 1;
        let t = self.step as f64 * it.dt;
        let t0 = it.a + it.b * (it.n_omega * t).sin();
        let mut other = [t0; L];
        if it.noise_amp > 0.0 {
            for (o, r) in other.iter_mut().zip(self.rngs.iter_mut()) {
                let z: f64 = r.sample(StandardNormal);
                *o += it.noise_amp * z;
            }
        }
        let mut u = [0.0; L];
        for k in 0..L {
            u[k] = it.omega - self.v[nb][k];
        }

        let first = self.step == 0;
        let mut forced = [0.0; L];
        if first {
            // q_{-1} = q_0 − Δt q̇_0 + Δt²/2 q̈_0  ⇔  v_{-½} = q̇_0 − Δt/2 q̈_0,
            // with q̈_0 = M⁻¹(T_0 e_bit − C q̇_0 − K q_0) and T_0 from the kinetic law at u_0.
            for k in 0..L {
                let q0: Vec<f64> = self.q.iter().map(|x| x[k]).collect();
                let v0: Vec<f64> = self.v.iter().map(|x| x[k]).collect();
                let t1 = if u[k] == 0.0 { 0.0 } else { it.kinetic(u[k], sgn(u[k])) };
                forced[k] = other[k] + t1;
                let kq = it.stiff.mul_vec(&q0);
                let cv = it.damp.mul_vec(&v0);
                let mut rhs: Vec<f64> = kq.iter().zip(&cv).map(|(a, b)| -a - b).collect();
                rhs[nb] += forced[k];
                let acc = it.mass.solve(&rhs);
                for j in 0..n {
                    self.v[j][k] = v0[j] - 0.5 * it.dt * acc[j];
                }
            }
        }

        // Fused right-hand side and forward sweep, top to bit.
        {
            let (q, v, y) = (&self.q, &self.v, &mut self.y);
            for j in 0..n {
                let mut r = [0.0; L];
                for k in 0..L {
                    r[k] = it.bm_d[j] * v[j][k] + it.bk_d[j] * q[j][k];
                }
                if j > 0 {
                    let (mo, ko, l) = (it.bm_o[j - 1], it.bk_o[j - 1], it.fa.l[j]);
                    for k in 0..L {
                        r[k] += mo * v[j - 1][k] + ko * q[j - 1][k] - l * y[j - 1][k];
                    }
                }
                if j + 1 < n {
                    let (mo, ko) = (it.bm_o[j], it.bk_o[j]);
                    for k in 0..L {
                        r[k] += mo * v[j + 1][k] + ko * q[j + 1][k];
                    }
                }
                y[j] = r;
            }
        }

        // The bit-rock law at the bit.
        let dinv_b = it.fa.dinv[nb];
        let mut torque = [0.0; L];
        let mut vbit = [0.0; L];
        let mut stuck = [false; L];
        for k in 0..L {
            let v_free = self.y[nb][k] * dinv_b;
            let uk = u[k];
            let (t1, stick, vb) = if first {
                (forced[k] - other[k], false, v_free + it.g * forced[k])
            } else {
                match it.law {
                    StickLaw::Paper => {
                        let stick = uk.abs() <= it.band;
                        let t1 = if stick { it.wr_mu1 } else { it.kinetic(uk, sgn(uk)) };
                        (t1, stick, v_free + it.g * (other[k] + t1))
                    }
                    StickLaw::Karnopp => {
                        let hold = (it.omega - v_free) / it.g - other[k];
                        let dir = if uk != 0.0 { sgn(uk) } else { sgn(hold) };
                        let kin = it.kinetic(uk, dir);
                        let v_kin = v_free + it.g * (other[k] + kin);
                        let crossing = (it.omega - v_kin) * uk <= 0.0;
                        let stick = hold.abs() <= it.wr_mu1 && (self.stuck[k] || crossing);
                        if stick {
                            (hold, true, it.omega)
                        } else {
                            (kin, false, v_kin)
                        }
                    }
                }
            };
            torque[k] = other[k] + t1;
            stuck[k] = stick;
            vbit[k] = vb;
        }

        // Back substitution, bit to top; update q and v.
        {
            let dt = it.dt;
            let (q, v, y) = (&mut self.q, &mut self.v, &self.y);
            v[nb] = vbit;
            for k in 0..L {
                q[nb][k] += dt * vbit[k];
            }
            for j in (0..nb).rev() {
                let (o, di) = (it.fa.off[j], it.fa.dinv[j]);
                for k in 0..L {
                    let x = (y[j][k] - o * v[j + 1][k]) * di;
                    v[j][k] = x;
                    q[j][k] += dt * x;
                }
            }
        }
        self.stuck = stuck;
        self.step += 1;
        StepOut { u, stuck, torque }
    }
}

/// Turns a raw per-step stick flag into stick phases: a change of state
/// counts only once it has lasted `min_steps` steps, and is dated at its
/// first step. This removes the step-scale chatter of the paper's law.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Debounce {
    pub state: bool,
    run: u32,
    min_steps: u32,
    cand_step: u64,
    cand_q: f64,
}

impl Debounce {
    pub fn new(min_steps: u32) -> Self {
        Debounce { state: false, run: 0, min_steps: min_steps.max(1), cand_step: 0, cand_q: 0.0 }
    }
    /// Returns `(entering stick?, step, bit displacement)` when a phase change is confirmed.
    #[inline(always)]
    pub fn update(&mut self, raw: bool, step: u64, q: f64) -> Option<(bool, u64, f64)> {
        if raw == self.state {
            self.run = 0;
            return None;
        }
        if self.run == 0 {
            self.cand_step = step;
            self.cand_q = q;
        }
        self.run += 1;
        if self.run >= self.min_steps {
            self.state = raw;
            self.run = 0;
            Some((raw, self.cand_step, self.cand_q))
        } else {
            None
        }
    }
}

/// The per-step stick indicator used for events and statistics.
///
/// * Karnopp law: the law's own stick decision (exact: `u = 0` while stuck).
/// * Paper law: its stick is a step-scale chatter of `u` between the band and
///   a few rad/s (one step of static torque moves the bit by more than `e`),
///   so the indicator is the mean relative speed over the last `m` steps,
///   `ū_i = ω − (q_i − q_{i−m})/(mΔt)`, being at most `paper_stick_band_rad_s`.
#[derive(Clone, Debug)]
pub(crate) struct StickIndicator {
    ring: Vec<f64>,
    pos: usize,
    filled: usize,
    band: f64,
    omega: f64,
    dt: f64,
    paper: bool,
}

impl StickIndicator {
    pub fn new(it: &Integrator, m: u32, band: f64) -> Self {
        let paper = it.law == StickLaw::Paper;
        let len = if paper { m as usize + 1 } else { 0 };
        StickIndicator { ring: vec![0.0; len], pos: 0, filled: 0, band, omega: it.omega, dt: it.dt, paper }
    }
    /// `q` is the bit displacement at the step's start, `law_stuck` the law's decision.
    #[inline(always)]
    pub fn update(&mut self, q: f64, law_stuck: bool) -> bool {
        if !self.paper {
            return law_stuck;
        }
        let len = self.ring.len();
        self.ring[self.pos] = q;
        self.filled = (self.filled + 1).min(len);
        let oldest = self.ring[(self.pos + len + 1 - self.filled) % len];
        self.pos = (self.pos + 1) % len;
        let span = (self.filled - 1) as f64;
        if span == 0.0 {
            return false;
        }
        let mean_u = self.omega - (q - oldest) / (span * self.dt);
        mean_u.abs() <= self.band
    }
}

pub(crate) fn min_steps(min_phase_s: f64, dt: f64) -> u32 {
    (min_phase_s / dt).round().clamp(1.0, u32::MAX as f64) as u32
}

/// Stick-phase boundaries: for each event, whether the bit enters stick
/// (`true`) or leaves it, the time (s), the bit displacement (rad) and, in a
/// Monte Carlo, the sample.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Events {
    pub sample: Vec<u32>,
    pub entering: Vec<bool>,
    pub time_s: Vec<f64>,
    pub displacement_rad: Vec<f64>,
}

impl Events {
    pub(crate) fn push(&mut self, sample: u32, entering: bool, time_s: f64, q: f64) {
        self.sample.push(sample);
        self.entering.push(entering);
        self.time_s.push(time_s);
        self.displacement_rad.push(q);
    }
    pub(crate) fn extend(&mut self, o: Events) {
        self.sample.extend(o.sample);
        self.entering.extend(o.entering);
        self.time_s.extend(o.time_s);
        self.displacement_rad.extend(o.displacement_rad);
    }
    pub fn len(&self) -> usize {
        self.time_s.len()
    }
    pub fn is_empty(&self) -> bool {
        self.time_s.is_empty()
    }
}

/// One sample path, recorded every `record_every` steps at `t_i = i Δt`,
/// `i = 0, k, 2k, ... ≤ n_steps`.
#[derive(Clone, Debug, Default)]
pub struct Trajectory {
    pub t_s: Vec<f64>,
    /// q of the bit: twist of the string at the bit, rad.
    pub bit_displacement_rad: Vec<f64>,
    /// u = ω − q̇_bit (backward difference): the bit's speed relative to the rock, rad/s.
    pub bit_relative_velocity_rad_s: Vec<f64>,
    /// the stick indicator at that step (see [`StickIndicator`])
    pub stuck: Vec<bool>,
    /// total bit torque T, N·m
    pub bit_torque_nm: Vec<f64>,
    /// elastic torque in the top element (what a surface torque sensor reads), N·m
    pub surface_torque_nm: Vec<f64>,
    /// all stick-phase boundaries (debounced with `min_phase_s`), from every step
    pub events: Events,
}

/// Options of a simulation's output.
#[derive(Clone, Debug)]
pub struct SimOptions {
    pub record_every: usize,
    /// shortest stick or slip phase that counts, s (see [`Events`]); also
    /// the averaging window of the paper law's stick indicator
    pub min_phase_s: f64,
    /// the paper law's stick indicator: mean |u| at most this, rad/s (see [`StickIndicator`])
    pub paper_stick_band_rad_s: f64,
}

/// Default of the paper law's stick indicator band, rad/s.
pub const PAPER_STICK_BAND_RAD_S: f64 = 2.0;

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions { record_every: 1, min_phase_s: 0.05, paper_stick_band_rad_s: PAPER_STICK_BAND_RAD_S }
    }
}

pub(crate) fn check_record_every(k: usize) -> Result<()> {
    if k == 0 || k > 1_000_000_000 {
        return Err(Error::invalid("record_every", k as f64, "must be an integer in [1, 1e9]"));
    }
    Ok(())
}

pub(crate) fn diverged(t: f64) -> Error {
    Error::Diverged {
        time_s: t,
        detail: "the bit displacement is no longer finite".into(),
    }
}

/// Simulate one sample path from rest. `seed` selects the noise stream
/// (sample 0 of that seed, the same path as sample 0 of a Monte Carlo).
pub fn simulate(p: &Params, seed: u64, opts: &SimOptions) -> Result<Trajectory> {
    check_record_every(opts.record_every)?;
    check::non_negative("min_phase_s", opts.min_phase_s, "s")?;
    check::positive("paper_stick_band_rad_s", opts.paper_stick_band_rad_s, "rad/s")?;
    let it = Integrator::new(p)?;
    let n_steps = p.n_steps();
    let k = opts.record_every;
    let m = min_steps(opts.min_phase_s, it.dt);
    let mut blk = Block::<1>::from_rest(&it, seed, 0);
    let mut deb = Debounce::new(m);
    let mut ind = StickIndicator::new(&it, m, opts.paper_stick_band_rad_s);
    let mut tr = Trajectory::default();
    let cap = n_steps / k + 1;
    tr.t_s.reserve(cap);
    for i in 0..=n_steps {
        let q = blk.bit_q()[0];
        let surface = it.top_k * blk.q[0][0];
        let out = blk.advance(&it);
        let stuck = ind.update(q, out.stuck[0]);
        if let Some((ent, step, qe)) = deb.update(stuck, i as u64, q) {
            tr.events.push(0, ent, step as f64 * it.dt, qe);
        }
        if i % k == 0 {
            if !q.is_finite() {
                return Err(diverged(i as f64 * it.dt));
            }
            tr.t_s.push(i as f64 * it.dt);
            tr.bit_displacement_rad.push(q);
            tr.bit_relative_velocity_rad_s.push(out.u[0]);
            tr.stuck.push(stuck);
            tr.bit_torque_nm.push(out.torque[0]);
            tr.surface_torque_nm.push(surface);
        }
    }
    Ok(tr)
}
