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

use std::sync::atomic::AtomicBool;

pub use crate::axial::{AxialString, Hook};
#[cfg(target_arch = "x86_64")]
use crate::bitrock::paper_law_avx2;
use crate::bitrock::{bit_law, cutting_torque, kinetic_torque, Friction};
pub use crate::bitrock::{BitModel, BitRock, StickLaw};
pub use crate::kernel::sample_rng;
use crate::kernel::{LaneRng, LaneState, Simd};
use crate::model::{white_noise_amplitude, DrillString, Frame, StringModel, Tridiag};
pub use crate::rgd::DragBit;
use crate::{cancelled, try_vec, try_with_capacity, Error, Result, CANCEL_CHECK_STEPS, NEVER};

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
    /// The bit law: the paper's ([`BitModel::Paper`], the default: `bit`) or the coupled
    /// axial–torsional drag bit ([`BitModel::Rgd`]: `drag_bit`, `axial`, `hook`; of `bit` only
    /// the noise intensity is used). See `docs/rgd.md`.
    pub bit_model: BitModel,
    /// The drag bit of `bit_model = rgd`.
    pub drag_bit: DragBit,
    /// The axial string of `bit_model = rgd`.
    pub axial: AxialString,
    /// The hook of `bit_model = rgd`: a hoisting speed or a hook load.
    pub hook: Hook,
}

/// The largest number of time steps one simulation may take.
pub const MAX_STEPS: usize = 2_000_000_000;
/// The fastest rock speed accepted, rad/s.
pub const MAX_ROCK_SPEED_RAD_S: f64 = 1.0e4;

/// The ranges of [`Params`]' own fields (its damping and time step are in
/// [`crate::model::bounds`], shared with `EnvConfig`): rows of [`crate::env::FIELD_BOUNDS`].
pub mod bounds {
    use super::MAX_ROCK_SPEED_RAD_S;
    use crate::bounds::FieldBound as F;

    pub const ROCK_SPEED: F = F::new("Params", "rock_speed_rad_s", 0.0, MAX_ROCK_SPEED_RAD_S, "rad/s");
    pub const DURATION: F =
        F::new("Params", "duration_s", 0.0, f64::INFINITY, "s").open_low().also("at most 2000000000 steps of dt_s");
    /// The keyword options of `simulate` ([`super::SimOptions`]) and of `monte_carlo` (the same ranges).
    pub const RECORD_EVERY: [F; 2] = {
        let r = F::new("simulate", "record_every", 1.0, 1.0e9, "-")
            .also("an integer (time steps); at most 50000000 records per series: duration_s/dt_s/record_every + 1");
        [r, r.of("monte_carlo")]
    };
    pub const MIN_PHASE: [F; 2] = {
        let m =
            F::new("simulate", "min_phase_s", 0.0, 10.0, "s").also("at most duration_s and 1000000 time steps of dt_s");
        [m, m.of("monte_carlo")]
    };
    pub const PAPER_STICK_BAND: [F; 2] = {
        let b = F::new("simulate", "paper_stick_band_rad_s", 0.0, 1.0e3, "rad/s").open_low();
        [b, b.of("monte_carlo")]
    };
}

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
            bit_model: BitModel::Paper,
            drag_bit: DragBit::default(),
            axial: AxialString::default(),
            hook: Hook::Speed { speed_m_s: 0.01 },
        }
    }

    /// [`Params::paper`] with the coupled drag bit (`bit_model = rgd`).
    pub fn rgd() -> Self {
        Params { bit_model: BitModel::Rgd, ..Self::paper() }
    }

    /// Checks every field, then the time step against the stability limit (of the bit model's
    /// strings: with `bit_model = rgd` also the axial one).
    pub fn validate(&self) -> Result<()> {
        self.drag_bit.validate()?;
        self.axial.validate()?;
        self.hook.validate()?;
        if self.bit_model == BitModel::Rgd {
            return self.validate_rgd();
        }
        self.string.validate()?;
        self.bit.validate()?;
        self.validate_run()?;
        StringModel::validate(&self.string, self.alpha_per_s, self.beta_s, self.dt_s, Frame::Clamped)
    }

    /// The rock speed, the duration and the time step, and the number of steps they make.
    pub(crate) fn validate_run(&self) -> Result<()> {
        bounds::ROCK_SPEED.check(self.rock_speed_rad_s)?;
        bounds::DURATION.check(self.duration_s)?;
        crate::model::bounds::DT[0].check(self.dt_s)?;
        if self.duration_s / self.dt_s > MAX_STEPS as f64 {
            return Err(Error::invalid(
                "duration_s",
                self.duration_s,
                format!("duration_s/dt_s must be at most {MAX_STEPS} steps"),
            ));
        }
        Ok(())
    }

    /// The central-difference stability limit 2/ω_max (s) and ω_max (rad/s), eq. 10 (with
    /// `bit_model = rgd`, of both the torsional and the axial string, see [`Params::rgd_stability_limit`]).
    pub fn stability_limit(&self) -> Result<(f64, f64)> {
        if self.bit_model == BitModel::Rgd {
            return self.rgd_stability_limit();
        }
        StringModel::stability_limit(&self.string, Frame::Clamped)
    }

    /// Number of time steps: `round(duration_s / dt_s)`.
    pub fn n_steps(&self) -> usize {
        (self.duration_s / self.dt_s).round().max(1.0) as usize
    }
}

/// Precomputed matrices and constants of one parameter set, shared by all samples.
/// The low-level stepping API: most users want [`simulate`] or [`crate::monte_carlo`].
#[derive(Clone, Debug)]
pub struct Integrator {
    pub n: usize,
    pub dt: f64,
    string: StringModel,
    /// stiffness of the top element, N·m/rad
    pub top_k: f64,
    omega: f64,
    a: f64,
    b: f64,
    n_cut: f64,
    wr: f64,
    fr: Friction,
    band: f64,
    noise_amp: f64,
    pub(crate) law: StickLaw,
}

impl Integrator {
    /// Validates `p` (including the stability limit) and precomputes the step.
    pub fn new(p: &Params) -> Result<Self> {
        if p.bit_model != BitModel::Paper {
            return Err(Error::invalid(
                "bit_model",
                f64::NAN,
                format!(
                    "{:?} is not available here: the Monte Carlo (and the torsional integrator) has the paper's bit only; simulate runs one coupled path (crate::rgd::simulate_rgd)",
                    p.bit_model.name()
                ),
            ));
        }
        p.validate()?;
        let string = StringModel::new(&p.string, p.alpha_per_s, p.beta_s, p.dt_s, Frame::Clamped)?;
        let b = &p.bit;
        Ok(Integrator {
            n: string.n,
            dt: p.dt_s,
            top_k: string.top_k,
            string,
            omega: p.rock_speed_rad_s,
            a: b.cutting_torque_nm,
            b: b.cutting_ripple_nm,
            n_cut: b.n_cutters,
            wr: b.wob_n * b.bit_radius_m,
            fr: b.friction(),
            band: b.stick_band_rad_s,
            noise_amp: white_noise_amplitude(b.noise_intensity, p.dt_s),
            law: b.stick_law,
        })
    }

    /// Mass matrix M of the clamped string (DOF 0 below the top, the last the bit).
    pub fn mass(&self) -> &Tridiag {
        &self.string.mass
    }
    /// Stiffness matrix K.
    pub fn stiffness(&self) -> &Tridiag {
        &self.string.stiffness
    }
    /// Damping matrix C = αM + βK.
    pub fn damping(&self) -> &Tridiag {
        &self.string.damping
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

/// `L` independent samples of the paper model stepped together (see [`crate::kernel`]).
pub struct Block<const L: usize> {
    /// q_i (rad) and v_{i−½} (rad/s; before the first step, the initial
    /// velocity q̇_0) of every DOF, top to bit: [`Block::q`], [`Block::v`]
    state: LaneState<L>,
    pub stuck: [bool; L],
    rng: LaneRng<L>,
    /// the second normal draw of the pair drawn at the last even step
    spare: [f64; L],
    /// index i of the next step (its start time is i·Δt)
    pub step: u64,
}

impl<const L: usize> Block<L> {
    /// All lanes at rest in the paper frame (q = 0, q̇ = 0), so the bit first
    /// slides at the full speed ω relative to the rock. Lane `k` draws its
    /// noise from stream `(seed, first_sample + k)`.
    pub fn from_rest(it: &Integrator, seed: u64, first_sample: u64) -> Self {
        Block {
            state: LaneState::try_new(it.n, "the string state").expect("the string state"),
            stuck: [false; L],
            rng: LaneRng::new(seed, first_sample),
            spare: [0.0; L],
            step: 0,
        }
    }

    /// [`Block::from_rest`], allocated fallibly.
    pub fn try_from_rest(it: &Integrator, seed: u64, first_sample: u64) -> Result<Self> {
        Ok(Block {
            state: LaneState::try_new(it.n, "the string state")?,
            stuck: [false; L],
            rng: LaneRng::new(seed, first_sample),
            spare: [0.0; L],
            step: 0,
        })
    }

    #[inline(always)]
    pub fn bit_q(&self) -> [f64; L] {
        self.state.q()[self.state.len() - 1]
    }

    /// q_i of every DOF (top to bit), rad.
    #[inline(always)]
    pub fn q(&self) -> &[[f64; L]] {
        self.state.q()
    }

    /// v_{i−½} of every DOF, rad/s (before the first step, the initial velocity q̇_0).
    #[inline(always)]
    pub fn v(&self) -> &[[f64; L]] {
        self.state.v()
    }

    /// The start: T_0 from the kinetic law at u_0 = ω − q̇_0, then
    /// q_{−1} = q_0 − Δt q̇_0 + Δt²/2 q̈_0 ⇔ v_{−½} = q̇_0 − Δt/2 q̈_0 with
    /// q̈_0 = M⁻¹(T_0 e_bit − C q̇_0 − K q_0). Returns T_0 per lane.
    #[cold]
    fn start(&mut self, it: &Integrator, other: &[f64; L], u: &[f64; L]) -> [f64; L] {
        let n = it.n;
        let mut t0 = [0.0; L];
        for k in 0..L {
            let q0: Vec<f64> = self.state.q().iter().map(|x| x[k]).collect();
            let v0: Vec<f64> = self.state.v().iter().map(|x| x[k]).collect();
            t0[k] = other[k] + kinetic_torque(&it.fr, it.wr, u[k]);
            let kq = it.string.stiffness.mul_vec(&q0);
            let cv = it.string.damping.mul_vec(&v0);
            let mut rhs: Vec<f64> = kq.iter().zip(&cv).map(|(a, b)| -a - b).collect();
            rhs[n - 1] += t0[k];
            let acc = it.string.mass.solve(&rhs);
            for j in 0..n {
                self.state.parts_mut().1[j][k] = v0[j] - 0.5 * it.dt * acc[j];
            }
        }
        t0
    }

    /// Whether [`Block::advance_on`] runs the law in explicit AVX2: 8 lanes, the AVX2 path, the paper law.
    #[inline(always)]
    fn law_avx2(simd: Simd, law: StickLaw) -> bool {
        cfg!(target_arch = "x86_64") && L == 8 && simd == Simd::Avx2 && law == StickLaw::Paper
    }

    /// Advance every lane by one time step.
    #[inline(always)]
    pub fn advance(&mut self, it: &Integrator) -> StepOut<L> {
        self.advance_on(it, Simd::Scalar)
    }

    /// [`Block::advance`] inside code compiled for `simd` (see [`Simd::run`]): a block of 8
    /// lanes on the AVX2 path runs the paper law in explicit AVX2 ([`paper_law_avx2`]); the
    /// same bits as every other path.
    #[inline(always)]
    pub fn advance_on(&mut self, it: &Integrator, simd: Simd) -> StepOut<L> {
        let nb = it.n - 1;
        let t = self.step as f64 * it.dt;
        let t0 = cutting_torque(it.a, it.b, it.n_cut, it.omega * t);
        let mut other = [t0; L];
        if it.noise_amp > 0.0 {
            // one Box–Muller pair per lane every second step
            let z = if self.step.is_multiple_of(2) {
                let (z, spare) = self.rng.normal_pair();
                self.spare = spare;
                z
            } else {
                self.spare
            };
            for k in 0..L {
                other[k] = it.noise_amp.mul_add(z[k], other[k]);
            }
        }
        let mut u = [0.0; L];
        for k in 0..L {
            u[k] = it.omega - self.state.v()[nb][k];
        }
        let forced = if self.step == 0 { Some(self.start(it, &other, &u)) } else { None };

        let v_free = {
            let (q, v, y) = self.state.parts_mut();
            it.string.sweep.forward(q, v, y, None)
        };

        // The bit-rock law at the bit, the last unknown of the sweep. In this
        // frame the bit torque T raises q̇_bit: u_next = (ω − v_free) − g T.
        let g = it.string.sweep.g;
        let mut torque = [0.0; L];
        let mut vbit = [0.0; L];
        let mut stuck = [false; L];
        if let Some(f0) = forced {
            for k in 0..L {
                torque[k] = f0[k];
                vbit[k] = it.omega - (-g).mul_add(f0[k], it.omega - v_free[k]);
            }
        } else if Self::law_avx2(simd, it.law) {
            #[cfg(target_arch = "x86_64")]
            {
                let lanes8 = |x: &[f64; L]| -> [f64; 8] { x.as_slice().try_into().expect("8 lanes") };
                let (mut t8, mut vb8, mut st8) = ([0.0; 8], [0.0; 8], [false; 8]);
                let (u8, vf8, o8) = (lanes8(&u), lanes8(&v_free), lanes8(&other));
                // SAFETY: `law_avx2` holds only on the AVX2 path, which `Simd` makes only on a
                // CPU with AVX2 and FMA
                unsafe {
                    paper_law_avx2(&it.fr, it.band, it.omega, g, it.wr, &u8, &vf8, &o8, &mut t8, &mut vb8, &mut st8)
                };
                torque.copy_from_slice(&t8);
                vbit.copy_from_slice(&vb8);
                stuck.copy_from_slice(&st8);
            }
        } else {
            for k in 0..L {
                let (t, u_next, st) =
                    bit_law(it.law, &it.fr, it.band, u[k], it.omega - v_free[k], g, other[k], it.wr, self.stuck[k]);
                torque[k] = t;
                stuck[k] = st;
                vbit[k] = it.omega - u_next;
            }
        }
        {
            let (q, v, y) = self.state.parts_mut();
            if cfg!(target_arch = "x86_64") && L == 16 && simd == Simd::Avx512 {
                // SAFETY: `Simd::Avx512` is made only on a CPU with AVX-512F and FMA; L = 16
                #[cfg(target_arch = "x86_64")]
                unsafe {
                    it.string.sweep.back_avx512(q, v, y, vbit)
                };
            } else {
                it.string.sweep.back(q, v, y, vbit);
            }
        }
        self.stuck = stuck;
        self.step += 1;
        StepOut { u, stuck, torque }
    }
}

/// Follows the stick state of the `L` lanes of a block, step by step.
///
/// **Indicator.** With the Karnopp law, the law's own stick decision (exact:
/// `u = 0` while stuck). The paper law's stick is a step-scale chatter of `u`
/// between the band and a few rad/s (one step of static torque moves the bit
/// by more than `e`), so its indicator is the mean relative speed over the
/// last `m` steps, `ū_i = ω − (q_i − q_{i−m})/(mΔt)`, being at most
/// `paper_stick_band_rad_s` in magnitude.
///
/// **Phases.** A change of the indicator counts once it has lasted `m` steps
/// (`m = round(min_phase_s/Δt)`), and is dated at its first step; shorter
/// flickers are ignored.
pub(crate) struct Tracker<const L: usize> {
    paper: bool,
    band: f64,
    omega: f64,
    dt: f64,
    ring: Vec<[f64; L]>,
    pos: usize,
    filled: usize,
    min_steps: u32,
    state: [bool; L],
    run: [u32; L],
    cand_step: [u64; L],
    cand_q: [f64; L],
}

impl<const L: usize> Tracker<L> {
    pub fn new(it: &Integrator, min_steps: u32, band: f64) -> Result<Self> {
        let paper = it.law == StickLaw::Paper;
        let m = min_steps.max(1) as usize;
        Ok(Tracker {
            paper,
            band,
            omega: it.omega,
            dt: it.dt,
            ring: try_vec(
                if paper { m } else { 0 },
                [0.0; L],
                "the stick indicator's window (min_phase_s / dt_s steps)",
            )?,
            pos: 0,
            filled: 0,
            min_steps: min_steps.max(1),
            state: [false; L],
            run: [0; L],
            cand_step: [0; L],
            cand_q: [0.0; L],
        })
    }

    /// A tracker of an exact stick decision (the Karnopp-like laws, the drag bit's): the
    /// law's own decision, debounced over `min_steps` steps.
    pub(crate) fn exact(min_steps: u32) -> Self {
        Tracker {
            paper: false,
            band: 0.0,
            omega: 0.0,
            dt: 0.0,
            ring: Vec::new(),
            pos: 0,
            filled: 0,
            min_steps: min_steps.max(1),
            state: [false; L],
            run: [0; L],
            cand_step: [0; L],
            cand_q: [0.0; L],
        }
    }

    /// Feed step `step` (bit displacement `q` at its start and the law's stick
    /// decision); returns the indicator and calls `event(lane, entering, step, q)`
    /// for every confirmed phase change of the first `active` lanes.
    #[inline(always)]
    pub fn update(
        &mut self,
        q: &[f64; L],
        law_stuck: &[bool; L],
        step: u64,
        active: usize,
        mut event: impl FnMut(usize, bool, u64, f64),
    ) -> [bool; L] {
        let mut s = *law_stuck;
        if self.paper {
            // the ring holds the last `len` displacements; ring[pos] is the oldest once full
            let len = self.ring.len();
            let (oldest, span) =
                if self.filled == len { (self.ring[self.pos], len) } else { (self.ring[0], self.filled) };
            self.ring[self.pos] = *q;
            self.pos = if self.pos + 1 == len { 0 } else { self.pos + 1 };
            self.filled = (self.filled + 1).min(len);
            if span == 0 {
                s = [false; L];
            } else {
                let inv = 1.0 / (span as f64 * self.dt);
                for k in 0..L {
                    let mean_u = self.omega - (q[k] - oldest[k]) * inv;
                    s[k] = mean_u.abs() <= self.band;
                }
            }
        }
        let mut quiet = true;
        for k in 0..L {
            quiet &= (s[k] == self.state[k]) & (self.run[k] == 0);
        }
        if !quiet {
            for k in 0..active {
                if s[k] == self.state[k] {
                    self.run[k] = 0;
                    continue;
                }
                if self.run[k] == 0 {
                    self.cand_step[k] = step;
                    self.cand_q[k] = q[k];
                }
                self.run[k] += 1;
                if self.run[k] >= self.min_steps {
                    self.state[k] = s[k];
                    self.run[k] = 0;
                    event(k, s[k], self.cand_step[k], self.cand_q[k]);
                }
            }
        }
        s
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
    /// the stick indicator at that step (see `Tracker`)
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
    /// the paper law's stick indicator: mean |u| at most this, rad/s (see `Tracker`)
    pub paper_stick_band_rad_s: f64,
}

/// Default of the paper law's stick indicator band, rad/s.
pub const PAPER_STICK_BAND_RAD_S: f64 = 1.5;

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions { record_every: 1, min_phase_s: 0.05, paper_stick_band_rad_s: PAPER_STICK_BAND_RAD_S }
    }
}

/// The most values of one recorded series (about 0.4 GB of f64).
pub const MAX_RECORDS: usize = 50_000_000;

pub(crate) fn check_record_every(k: usize, n_steps: usize) -> Result<()> {
    bounds::RECORD_EVERY[0].check_count("record_every", k)?;
    if n_steps / k + 1 > MAX_RECORDS {
        return Err(Error::invalid(
            "record_every",
            k as f64,
            format!("{} records per series is too many (at most {MAX_RECORDS}): raise record_every", n_steps / k + 1),
        ));
    }
    Ok(())
}

/// The longest phase confirmation, in time steps (it sizes the paper law's indicator window).
pub const MAX_MIN_PHASE_STEPS: f64 = 1.0e6;

/// `min_phase_s` must fit in the run (it sizes the stick indicator's window).
pub(crate) fn check_min_phase(min_phase_s: f64, p: &Params) -> Result<()> {
    bounds::MIN_PHASE[0].check(min_phase_s)?;
    let max = p.duration_s.min(bounds::MIN_PHASE[0].hi);
    if min_phase_s > max {
        return Err(Error::invalid(
            "min_phase_s",
            min_phase_s,
            format!("must be in [0, {max}] s (at most duration_s and 10 s)"),
        ));
    }
    if min_phase_s / p.dt_s > MAX_MIN_PHASE_STEPS {
        return Err(Error::invalid(
            "min_phase_s",
            min_phase_s,
            format!("must be at most {} time steps of dt_s = {} s", MAX_MIN_PHASE_STEPS, p.dt_s),
        ));
    }
    Ok(())
}

/// The most stick-phase events one simulation or Monte Carlo keeps.
pub const MAX_EVENTS: usize = 50_000_000;

pub(crate) fn too_many_events(min_phase_s: f64) -> Error {
    Error::invalid("min_phase_s", min_phase_s, format!("more than {MAX_EVENTS} stick events in all: raise min_phase_s"))
}

pub(crate) fn diverged(t: f64) -> Error {
    Error::Diverged { time_s: t, detail: "the bit displacement is no longer finite".into() }
}

/// Simulate one sample path from rest. `seed` selects the noise stream
/// (sample 0 of that seed, the same path as sample 0 of a Monte Carlo).
pub fn simulate(p: &Params, seed: u64, opts: &SimOptions) -> Result<Trajectory> {
    simulate_with(p, seed, opts, &NEVER)
}

/// [`simulate`] that stops with [`Error::Cancelled`] soon after `cancel` is set.
pub fn simulate_with(p: &Params, seed: u64, opts: &SimOptions, cancel: &AtomicBool) -> Result<Trajectory> {
    let it = Integrator::new(p)?;
    check_record_every(opts.record_every, p.n_steps())?;
    check_min_phase(opts.min_phase_s, p)?;
    bounds::PAPER_STICK_BAND[0].check(opts.paper_stick_band_rad_s)?;
    let n_steps = p.n_steps();
    let k = opts.record_every;
    let m = min_steps(opts.min_phase_s, it.dt);
    let simd = crate::kernel::simd()?;
    let mut blk = Block::<1>::try_from_rest(&it, seed, 0)?;
    let mut tracker = Tracker::<1>::new(&it, m, opts.paper_stick_band_rad_s)?;
    let cap = n_steps / k + 1;
    let what = "the recorded path (raise record_every)";
    let mut tr = Trajectory {
        t_s: try_with_capacity(cap, what)?,
        bit_displacement_rad: try_with_capacity(cap, what)?,
        bit_relative_velocity_rad_s: try_with_capacity(cap, what)?,
        stuck: try_with_capacity(cap, what)?,
        bit_torque_nm: try_with_capacity(cap, what)?,
        surface_torque_nm: try_with_capacity(cap, what)?,
        events: Events::default(),
    };
    simd.run(
        #[inline(always)]
        || -> Result<()> {
            for i in 0..=n_steps {
                if i % CANCEL_CHECK_STEPS == 0 {
                    cancelled(cancel)?;
                    if tr.events.len() > MAX_EVENTS {
                        return Err(too_many_events(opts.min_phase_s));
                    }
                }
                let q = blk.bit_q();
                let surface = it.top_k * blk.q()[0][0];
                let out = blk.advance(&it);
                let events = &mut tr.events;
                let stuck = tracker.update(&q, &out.stuck, i as u64, 1, |_, ent, step, qe| {
                    events.push(0, ent, step as f64 * it.dt, qe)
                })[0];
                if i % k == 0 {
                    if !q[0].is_finite() {
                        return Err(diverged(i as f64 * it.dt));
                    }
                    tr.t_s.push(i as f64 * it.dt);
                    tr.bit_displacement_rad.push(q[0]);
                    tr.bit_relative_velocity_rad_s.push(out.u[0]);
                    tr.stuck.push(stuck);
                    tr.bit_torque_nm.push(out.torque[0]);
                    tr.surface_torque_nm.push(surface);
                }
            }
            Ok(())
        },
    )?;
    // a non-finite state never becomes finite again: checking the end catches any step
    if !blk.q().iter().chain(blk.v().iter()).all(|x| x[0].is_finite()) {
        return Err(diverged(n_steps as f64 * it.dt));
    }
    Ok(tr)
}
