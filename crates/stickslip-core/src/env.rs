//! The control environment's physics: the drill string in the earth frame,
//! driven at the top by a top drive under a speed controller, with weight on
//! bit (WOB) and surface speed as the controls.
//!
//! # Model
//! * All nodes of the FE string are free; the top node carries the top drive's
//!   inertia `J_td`. `M φ̈ + C φ̇ + K φ = T_m e_top − T_bit e_bit`, `C = αM_s + βK`
//!   with `M_s` the string's own mass (no artificial drag on the drive). The
//!   integrator is the paper's central difference, started at rest.
//! * The motor torque `T_m` comes from the drive's controller, evaluated every
//!   FE step from what the drive measures (its speed `Ω_td` and, for torque
//!   feedback, the torque in the top element), saturated at `±torque_limit_nm`:
//!   - `stiff_pi`: `T_m = K_p e + K_i ∫e`, `e = Ω_set − Ω_td`, `K_p = 50 ζ`,
//!     `K_i = 5 J_td` (the stiff defaults of NORCE's Simulator4nDOF); ζ = J√(Gρ)
//!     is the top section's torsional impedance.
//!   - `soft_speed`: the same PI tuned as SoftSpeed/SoftTorque (Kyllingstad &
//!     Nessjøen, SPE-119660, 2009): `K_p = k ζ` (k = 1: no reflection at the
//!     top), `K_i = (2π f_t)² J_td`, so the drive's inertia is cancelled at the
//!     stick-slip frequency `f_t` (default 0.2 Hz, as Simulator4nDOF).
//!   - `z_torque` (Dwars, SPE/IADC-173037-MS, 2015): the pipe torque is estimated
//!     as `T̂ = T_m − J_td dΩ_td/dt`, high-pass filtered (20 s), and the stiff PI
//!     follows `Ω_set − κ T̂_hp/ζ` (κ = 1: impedance matching).
//!   - `torque_feedback` (Shell's STRS; Halsey, Kyllingstad & Kylling, SPE-18049,
//!     1988): the stiff PI follows `Ω_set − k (T − T̄)/ζ` with `T` the measured
//!     torque in the top element and `T̄` its 5 s low-pass mean.
//!
//!   Anti-windup: the integral stops while the output saturates in its direction.
//! * WOB follows its command through a first-order lag (1 s).
//! * The bit torque is the paper's bit-rock law — static friction, the kinetic
//!   law of eq. 7, the cutting ripple `a + b sin(Nφ_bit)` (in the earth frame the
//!   ripple follows the bit's own angle), the white noise of eq. 13 — scaled by
//!   `W/W_0` with `W_0 = bit.wob_n`, so at the paper's WOB it is the paper's
//!   torque. The stick law is Karnopp's by default. Optionally the noise is
//!   coloured (Ornstein–Uhlenbeck with correlation time τ and the same
//!   low-frequency spectral intensity S: variance πS/τ).
//! * Rate of penetration: a Detournay-type bit law — the depth of cut per
//!   revolution grows linearly with WOB beyond a threshold,
//!   `d = d_ref (W − W_th)/(W_ref − W_th)`, and ROP = d × bit revolutions per
//!   second (no penetration while stuck or turning backwards). Mechanical
//!   specific energy (Teale 1965): `MSE = W/A + E_rot/(A Δz)`, with `E_rot` the
//!   rotary work done by the bit torque and `Δz` the depth drilled.

use std::sync::atomic::AtomicBool;

use rand::rngs::Xoshiro256PlusPlus;

use crate::bitrock::{bit_law, cutting_torque, BitRock, Friction, StickLaw};
use crate::kernel::{sample_rng, standard_normal, stream_seed, LaneRng, LaneState, Simd, Sweep};
use crate::model::{white_noise_amplitude, DrillString, Frame, StringModel};
use crate::{cancelled, check, try_vec, Error, Result, CANCEL_CHECK_STEPS, NEVER};

/// How the top drive's motor torque is computed. See the module docs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DriveMode {
    StiffPi,
    SoftSpeed,
    ZTorque,
    TorqueFeedback,
}

impl DriveMode {
    pub const NAMES: [&'static str; 4] = ["stiff_pi", "soft_speed", "z_torque", "torque_feedback"];
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "stiff_pi" => Some(DriveMode::StiffPi),
            "soft_speed" => Some(DriveMode::SoftSpeed),
            "z_torque" => Some(DriveMode::ZTorque),
            "torque_feedback" => Some(DriveMode::TorqueFeedback),
            _ => None,
        }
    }
    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }
}

/// The top drive and its controller.
#[derive(Clone, Debug, PartialEq)]
pub struct TopDrive {
    pub mode: DriveMode,
    /// J_td, kg·m² (about 2900 kg·m² measured on one rig).
    pub inertia_kg_m2: f64,
    /// Motor torque limit, N·m.
    pub torque_limit_nm: f64,
    /// Stiff PI: K_p = this · ζ.
    pub stiff_kp_impedances: f64,
    /// Stiff PI: K_i = this · J_td, 1/s².
    pub stiff_ki_per_s2: f64,
    /// SoftSpeed: K_p = this · ζ.
    pub soft_kp_impedances: f64,
    /// SoftSpeed tuning frequency f_t, Hz (0.2 Hz, Simulator4nDOF's default); 0 = the string's
    /// first natural frequency with the top clamped (0.275 Hz for the paper's string).
    pub soft_tuning_hz: f64,
    /// Z-Torque: κ.
    pub ztorque_kappa: f64,
    /// Z-Torque: time constant of the high-pass filter, s.
    pub ztorque_highpass_s: f64,
    /// Torque feedback: k (speed change k·ΔT/ζ).
    pub feedback_gain: f64,
    /// Torque feedback: time constant of the low-pass mean torque, s.
    pub feedback_lowpass_s: f64,
}

impl Default for TopDrive {
    fn default() -> Self {
        TopDrive {
            mode: DriveMode::StiffPi,
            inertia_kg_m2: 2900.0,
            torque_limit_nm: 60.0e3,
            stiff_kp_impedances: 50.0,
            stiff_ki_per_s2: 5.0,
            soft_kp_impedances: 1.0,
            soft_tuning_hz: 0.2,
            ztorque_kappa: 0.25,
            ztorque_highpass_s: 20.0,
            feedback_gain: 0.25,
            feedback_lowpass_s: 5.0,
        }
    }
}

/// The bit's rate-of-penetration law and the bit size for MSE.
#[derive(Clone, Debug, PartialEq)]
pub struct RateOfPenetration {
    /// Bit diameter, m (8½" = 0.2159 m).
    pub bit_diameter_m: f64,
    /// Depth of cut per revolution at `wob_ref_n`, m.
    pub depth_of_cut_ref_m: f64,
    pub wob_ref_n: f64,
    /// WOB below which the bit does not cut, N.
    pub wob_threshold_n: f64,
}

impl Default for RateOfPenetration {
    fn default() -> Self {
        RateOfPenetration {
            bit_diameter_m: 0.2159,
            depth_of_cut_ref_m: 2.0e-3,
            wob_ref_n: 4.0e5,
            wob_threshold_n: 1.0e5,
        }
    }
}

/// Weights of the reward terms (see [`EnvConfig`]).
#[derive(Clone, Debug, PartialEq)]
pub struct RewardWeights {
    pub rop: f64,
    pub oscillation: f64,
    pub stick: f64,
    pub action_change: f64,
}

impl Default for RewardWeights {
    fn default() -> Self {
        RewardWeights { rop: 1.0, oscillation: 1.0, stick: 1.0, action_change: 0.1 }
    }
}

/// Everything the environment's physics needs.
///
/// Reward per control interval:
/// `rop·ROP/ROP_max − oscillation·mean|Ω_bit − Ω_surface|/Ω_max − stick·(stuck share)
/// − action_change·|a − a_prev|²`, with `ROP_max` the ROP at the largest WOB and speed.
#[derive(Clone, Debug, PartialEq)]
pub struct EnvConfig {
    pub string: DrillString,
    pub bit: BitRock,
    pub alpha_per_s: f64,
    pub beta_s: f64,
    pub dt_s: f64,
    pub drive: TopDrive,
    /// Time constant of the WOB lag, s (0: WOB follows its command at once).
    pub wob_time_constant_s: f64,
    pub rop: RateOfPenetration,
    /// Simulated time per env step, s (a whole number of dt_s).
    pub control_interval_s: f64,
    /// action[0] = −1…1 maps linearly to this surface-speed range, rad/s.
    pub speed_min_rad_s: f64,
    pub speed_max_rad_s: f64,
    /// action[1] = −1…1 maps linearly to this WOB range, N.
    pub wob_min_n: f64,
    pub wob_max_n: f64,
    /// Correlation time of Ornstein–Uhlenbeck friction noise, s; 0 = white (eq. 13).
    pub noise_correlation_s: f64,
    /// Whether the observation has the downhole bit-speed channel.
    pub observation: Observation,
    /// Delay of the downhole channel, s (a whole number of control intervals).
    pub downhole_delay_s: f64,
    /// Update period of the downhole channel (mean bit speed over it), s.
    pub downhole_period_s: f64,
    pub reward: RewardWeights,
    /// Warm-up from rest at the reset setting before an episode starts, s.
    pub warmup_s: f64,
    /// The episode metrics (severity, stick fraction, ROP, MSE, peaks) are taken
    /// from this time into the episode on, s, so that they measure the
    /// controller's steady state rather than its way out of the start.
    pub metrics_start_s: f64,
    /// Episode length, s (a whole number of control intervals).
    pub episode_s: f64,
    /// The reset setting's speed action is drawn uniformly from this range (in [−1, 1]).
    pub warmup_speed_action: (f64, f64),
    /// The reset setting's WOB action is drawn uniformly from this range (in [−1, 1]).
    pub warmup_wob_action: (f64, f64),
    /// Draw the friction coefficients per episode from the ranges below.
    pub randomize_friction: bool,
    /// μ1 = μ_sb drawn from this range.
    pub mu_static_range: (f64, f64),
    /// μ_cb = μ_sb × a ratio drawn from this range.
    pub mu_kinetic_ratio_range: (f64, f64),
    /// γ_b drawn from this range, s/rad.
    pub gamma_range: (f64, f64),
    /// Standard deviation of the white measurement noise on the observed surface speeds, rad/s.
    pub surface_speed_noise_rad_s: f64,
    /// ... on the observed surface torques, N·m.
    pub surface_torque_noise_nm: f64,
    /// ... on the observed WOB (hook-load based), N.
    pub wob_noise_n: f64,
    /// ... on each downhole (telemetry) value when it arrives, rad/s.
    pub downhole_noise_rad_s: f64,
    /// Probability that an episode starts in smooth rotation (a warm-up under torque feedback
    /// at a setting drawn from `smooth_speed_action × smooth_wob_action`).
    pub start_smooth_probability: f64,
    /// Probability that an episode starts at rest (no warm-up).
    pub start_rest_probability: f64,
    /// The smooth start's speed action range.
    pub smooth_speed_action: (f64, f64),
    /// The smooth start's WOB action range.
    pub smooth_wob_action: (f64, f64),
    /// Formation changes within an episode: mean number per second (Poisson), 0 for none.
    pub formation_change_rate_per_s: f64,
    /// A new formation's μ1 = μ_sb is drawn from this range.
    pub formation_mu_static_range: (f64, f64),
    /// ... its μ_cb/μ_sb from this range.
    pub formation_mu_kinetic_ratio_range: (f64, f64),
    /// ... its γ_b (s/rad) from this range.
    pub formation_gamma_range: (f64, f64),
    /// ... and the factor on the cutting torque `a` (and its ripple `b`) from this range.
    pub formation_cutting_scale_range: (f64, f64),
    /// Per-episode length of the first section (the drill pipe), m, drawn from this range with
    /// its element length kept; (0, 0) keeps the string as it is. Drawn by the Python package.
    pub pipe_length_range_m: (f64, f64),
    /// Per-episode factor on every sensor-noise level, drawn from this range.
    pub sensor_noise_scale_range: (f64, f64),
}

impl Default for EnvConfig {
    fn default() -> Self {
        let mut bit = BitRock::paper();
        bit.stick_law = StickLaw::Karnopp;
        EnvConfig {
            string: DrillString::paper(),
            bit,
            alpha_per_s: 0.03,
            beta_s: 0.03,
            dt_s: 0.002,
            drive: TopDrive::default(),
            wob_time_constant_s: 1.0,
            rop: RateOfPenetration::default(),
            control_interval_s: 0.1,
            speed_min_rad_s: 3.0,
            speed_max_rad_s: 15.0,
            wob_min_n: 1.0e5,
            wob_max_n: 5.0e5,
            noise_correlation_s: 0.0,
            observation: Observation::Full,
            downhole_delay_s: 0.0,
            downhole_period_s: 0.1,
            reward: RewardWeights::default(),
            warmup_s: 30.0,
            metrics_start_s: 20.0,
            episode_s: 60.0,
            warmup_speed_action: (-1.0, 0.5),
            warmup_wob_action: (0.0, 1.0),
            randomize_friction: false,
            mu_static_range: (0.25, 0.35),
            mu_kinetic_ratio_range: (0.6, 0.8),
            gamma_range: (0.5, 1.5),
            surface_speed_noise_rad_s: 0.0,
            surface_torque_noise_nm: 0.0,
            wob_noise_n: 0.0,
            downhole_noise_rad_s: 0.0,
            start_smooth_probability: 0.0,
            start_rest_probability: 0.0,
            smooth_speed_action: (0.5, 1.0),
            smooth_wob_action: (-1.0, 0.0),
            formation_change_rate_per_s: 0.0,
            formation_mu_static_range: (0.25, 0.4),
            formation_mu_kinetic_ratio_range: (0.55, 0.8),
            formation_gamma_range: (0.5, 2.0),
            formation_cutting_scale_range: (0.6, 1.6),
            pipe_length_range_m: (0.0, 0.0),
            sensor_noise_scale_range: (1.0, 1.0),
        }
    }
}

/// Bounds of the environment's configuration (the physical ranges it accepts).
pub mod limits {
    /// Longest control interval, s.
    pub const CONTROL_INTERVAL_MAX_S: f64 = 60.0;
    /// Most FE steps per control interval.
    pub const STEPS_PER_INTERVAL_MAX: usize = 1_000_000;
    /// Longest downhole delay or update period, s (they size a history buffer).
    pub const DOWNHOLE_MAX_S: f64 = 3600.0;
    /// Longest warm-up, s.
    pub const WARMUP_MAX_S: f64 = 1.0e4;
    /// Longest episode, s.
    pub const EPISODE_MAX_S: f64 = 1.0e6;
    /// Fastest surface-speed set-point, rad/s.
    pub const SPEED_MAX_RAD_S: f64 = 100.0;
    /// Largest WOB, N.
    pub const WOB_MAX_N: f64 = 1.0e7;
    /// Largest factor on the cutting torque of a formation.
    pub const CUTTING_SCALE_MAX: f64 = 100.0;
    /// Most formation changes per second.
    pub const FORMATION_RATE_MAX_PER_S: f64 = 1.0;
    /// Most formation changes in one episode.
    pub const FORMATION_CHANGES_MAX: usize = 10_000;
    /// Smallest reference WOB W_0 (`bit.wob_n`) of the earth frame, N.
    pub const REFERENCE_WOB_MIN_N: f64 = 1.0e3;
    /// Smallest and largest motor torque limit, N·m.
    pub const TORQUE_LIMIT_NM: (f64, f64) = (1.0, 1.0e7);
    /// Largest controller gain (in impedances, 1/s², or the feedback gain).
    pub const GAIN_MAX: f64 = 1.0e4;
    /// Range of filter time constants, s.
    pub const FILTER_S: (f64, f64) = (1.0e-3, 1.0e4);
    /// Largest depth of cut per revolution, m.
    pub const DEPTH_OF_CUT_MAX_M: f64 = 0.05;
    /// Largest magnitude of a reward weight.
    pub const REWARD_WEIGHT_MAX: f64 = 1.0e6;
    /// Most environment-lanes × DOFs one batch holds (about 2 GB of state).
    pub const BATCH_VALUES_MAX: f64 = 8.0e7;
}
use limits::*;

fn whole(field: &str, x: f64, unit: f64, unit_name: &str) -> Result<usize> {
    let r = x / unit;
    let k = r.round();
    if (r - k).abs() > 1e-6 * r.abs().max(1.0) {
        return Err(Error::invalid(field, x, format!("must be a whole multiple of {unit_name} = {unit} s")));
    }
    Ok(k as usize)
}

impl EnvConfig {
    /// Checks every field, the time step against the stability limit of the
    /// free string with its top drive, and the interval arithmetic.
    pub fn validate(&self) -> Result<()> {
        self.bit.validate()?;
        let d = &self.drive;
        StringModel::validate(
            &self.string,
            self.alpha_per_s,
            self.beta_s,
            self.dt_s,
            Frame::FreeTop { inertia_kg_m2: d.inertia_kg_m2 },
        )?;
        let (tl0, tl1) = TORQUE_LIMIT_NM;
        check::within("drive.torque_limit_nm", d.torque_limit_nm, tl0, tl1, "N*m")?;
        check::within("drive.stiff_kp_impedances", d.stiff_kp_impedances, 0.0, GAIN_MAX, "-")?;
        check::within("drive.stiff_ki_per_s2", d.stiff_ki_per_s2, 0.0, GAIN_MAX, "1/s^2")?;
        check::within("drive.soft_kp_impedances", d.soft_kp_impedances, 0.0, GAIN_MAX, "-")?;
        check::within("drive.soft_tuning_hz", d.soft_tuning_hz, 0.0, 100.0, "Hz")?;
        check::within("drive.ztorque_kappa", d.ztorque_kappa, 0.0, GAIN_MAX, "-")?;
        let (f0, f1) = FILTER_S;
        check::within("drive.ztorque_highpass_s", d.ztorque_highpass_s, f0, f1, "s")?;
        check::within("drive.feedback_gain", d.feedback_gain, 0.0, GAIN_MAX, "-")?;
        check::within("drive.feedback_lowpass_s", d.feedback_lowpass_s, f0, f1, "s")?;
        check::within("wob_time_constant_s", self.wob_time_constant_s, 0.0, f1, "s")?;
        let r = &self.rop;
        check::within("rop.bit_diameter_m", r.bit_diameter_m, 0.01, 5.0, "m")?;
        check::within("rop.depth_of_cut_ref_m", r.depth_of_cut_ref_m, 0.0, DEPTH_OF_CUT_MAX_M, "m")?;
        check::within("rop.wob_threshold_n", r.wob_threshold_n, 0.0, WOB_MAX_N, "N")?;
        check::within_open_low("rop.wob_ref_n", r.wob_ref_n, 0.0, WOB_MAX_N, "N")?;
        if r.wob_ref_n <= r.wob_threshold_n {
            return Err(Error::invalid(
                "rop.wob_ref_n",
                r.wob_ref_n,
                format!("must be > rop.wob_threshold_n = {}", r.wob_threshold_n),
            ));
        }
        check::within_open_low("control_interval_s", self.control_interval_s, 0.0, CONTROL_INTERVAL_MAX_S, "s")?;
        let m = whole("control_interval_s", self.control_interval_s, self.dt_s, "dt_s")?;
        if m == 0 || m > STEPS_PER_INTERVAL_MAX {
            return Err(Error::invalid(
                "control_interval_s",
                self.control_interval_s,
                format!("must be 1 to {STEPS_PER_INTERVAL_MAX} time steps of dt_s = {} s", self.dt_s),
            ));
        }
        check::within("speed_min_rad_s", self.speed_min_rad_s, 0.0, SPEED_MAX_RAD_S, "rad/s")?;
        check::within_open_low("speed_max_rad_s", self.speed_max_rad_s, 0.0, SPEED_MAX_RAD_S, "rad/s")?;
        if self.speed_max_rad_s <= self.speed_min_rad_s {
            return Err(Error::invalid(
                "speed_max_rad_s",
                self.speed_max_rad_s,
                format!("must be > speed_min_rad_s = {}", self.speed_min_rad_s),
            ));
        }
        check::within("wob_min_n", self.wob_min_n, 0.0, WOB_MAX_N, "N")?;
        check::within_open_low("wob_max_n", self.wob_max_n, 0.0, WOB_MAX_N, "N")?;
        if self.wob_max_n <= self.wob_min_n {
            return Err(Error::invalid(
                "wob_max_n",
                self.wob_max_n,
                format!("must be > wob_min_n = {}", self.wob_min_n),
            ));
        }
        check::within(
            "bit.wob_n",
            self.bit.wob_n,
            REFERENCE_WOB_MIN_N,
            WOB_MAX_N,
            "N: the reference WOB W_0 the bit torque is scaled by",
        )?;
        if self.noise_correlation_s != 0.0 {
            check::within(
                "noise_correlation_s",
                self.noise_correlation_s,
                self.dt_s,
                f1,
                "s: 0 for white noise, else at least dt_s",
            )?;
        }
        let iv = self.control_interval_s;
        check::within("downhole_delay_s", self.downhole_delay_s, 0.0, DOWNHOLE_MAX_S, "s")?;
        whole("downhole_delay_s", self.downhole_delay_s, iv, "control_interval_s")?;
        check::within_open_low("downhole_period_s", self.downhole_period_s, 0.0, DOWNHOLE_MAX_S, "s")?;
        let p = whole("downhole_period_s", self.downhole_period_s, iv, "control_interval_s")?;
        if p == 0 {
            return Err(Error::invalid(
                "downhole_period_s",
                self.downhole_period_s,
                "must be at least one control interval",
            ));
        }
        for (name, w) in [
            ("reward.rop", self.reward.rop),
            ("reward.oscillation", self.reward.oscillation),
            ("reward.stick", self.reward.stick),
            ("reward.action_change", self.reward.action_change),
        ] {
            check::within(name, w, -REWARD_WEIGHT_MAX, REWARD_WEIGHT_MAX, "-")?;
        }
        check::within("warmup_s", self.warmup_s, 0.0, WARMUP_MAX_S, "s")?;
        whole("warmup_s", self.warmup_s, iv, "control_interval_s")?;
        check::within_open_low("episode_s", self.episode_s, 0.0, EPISODE_MAX_S, "s")?;
        let ep = whole("episode_s", self.episode_s, iv, "control_interval_s")?;
        if ep == 0 {
            return Err(Error::invalid("episode_s", self.episode_s, "must be at least one control interval"));
        }
        check::non_negative("metrics_start_s", self.metrics_start_s, "s")?;
        if self.metrics_start_s >= self.episode_s {
            return Err(Error::invalid(
                "metrics_start_s",
                self.metrics_start_s,
                format!("must be in [0, episode_s = {}) s", self.episode_s),
            ));
        }
        whole("metrics_start_s", self.metrics_start_s, iv, "control_interval_s")?;
        for (name, (lo, hi), lo_ok, hi_ok) in [
            ("warmup_speed_action", self.warmup_speed_action, -1.0, 1.0),
            ("warmup_wob_action", self.warmup_wob_action, -1.0, 1.0),
            ("mu_static_range", self.mu_static_range, 0.0, crate::bitrock::MU_MAX),
            ("mu_kinetic_ratio_range", self.mu_kinetic_ratio_range, 0.0, 1.0),
            ("gamma_range", self.gamma_range, 0.0, crate::bitrock::GAMMA_MAX_S_PER_RAD),
        ] {
            check::within(&format!("{name}[0]"), lo, lo_ok, hi_ok, "-")?;
            check::within(&format!("{name}[1]"), hi, lo, hi_ok, &format!("and >= {name}[0] = {lo}"))?;
        }
        for (name, (lo, hi), lo_ok, hi_ok) in [
            ("smooth_speed_action", self.smooth_speed_action, -1.0, 1.0),
            ("smooth_wob_action", self.smooth_wob_action, -1.0, 1.0),
            ("formation_mu_static_range", self.formation_mu_static_range, 0.0, crate::bitrock::MU_MAX),
            ("formation_mu_kinetic_ratio_range", self.formation_mu_kinetic_ratio_range, 0.0, 1.0),
            ("formation_gamma_range", self.formation_gamma_range, 0.0, crate::bitrock::GAMMA_MAX_S_PER_RAD),
            ("formation_cutting_scale_range", self.formation_cutting_scale_range, 0.0, CUTTING_SCALE_MAX),
        ] {
            check::within(&format!("{name}[0]"), lo, lo_ok, hi_ok, "-")?;
            check::within(&format!("{name}[1]"), hi, lo, hi_ok, &format!("and >= {name}[0] = {lo}"))?;
        }
        let (p0, p1) = self.pipe_length_range_m;
        if (p0, p1) != (0.0, 0.0) {
            use crate::model::{MAX_LENGTH_M, MIN_LENGTH_M};
            check::within(
                "pipe_length_range_m[0]",
                p0,
                MIN_LENGTH_M,
                MAX_LENGTH_M,
                "m (or (0, 0) for a fixed string)",
            )?;
            check::within(
                "pipe_length_range_m[1]",
                p1,
                p0,
                MAX_LENGTH_M,
                &format!("m, and >= pipe_length_range_m[0] = {p0}"),
            )?;
            let s0 = &self.string.sections[0];
            let el = s0.length_m / s0.n_elements as f64;
            let most = (p1 / el).round() + (self.string.n_elements() - s0.n_elements) as f64;
            if most > crate::model::MAX_ELEMENTS as f64 {
                return Err(Error::invalid(
                    "pipe_length_range_m[1]",
                    p1,
                    format!("{most} elements (of {el} m) are more than {}", crate::model::MAX_ELEMENTS),
                ));
            }
        }
        let (n0, n1) = self.sensor_noise_scale_range;
        check::within("sensor_noise_scale_range[0]", n0, 0.0, 100.0, "-")?;
        check::within(
            "sensor_noise_scale_range[1]",
            n1,
            n0,
            100.0,
            &format!("and >= sensor_noise_scale_range[0] = {n0}"),
        )?;
        check::within("surface_speed_noise_rad_s", self.surface_speed_noise_rad_s, 0.0, SPEED_MAX_RAD_S, "rad/s")?;
        check::within("surface_torque_noise_nm", self.surface_torque_noise_nm, 0.0, TORQUE_LIMIT_NM.1, "N*m")?;
        check::within("wob_noise_n", self.wob_noise_n, 0.0, WOB_MAX_N, "N")?;
        check::within("downhole_noise_rad_s", self.downhole_noise_rad_s, 0.0, SPEED_MAX_RAD_S, "rad/s")?;
        check::within("start_smooth_probability", self.start_smooth_probability, 0.0, 1.0, "-")?;
        check::within(
            "start_rest_probability",
            self.start_rest_probability,
            0.0,
            1.0 - self.start_smooth_probability,
            "- (with start_smooth_probability at most 1)",
        )?;
        check::within(
            "formation_change_rate_per_s",
            self.formation_change_rate_per_s,
            0.0,
            FORMATION_RATE_MAX_PER_S,
            "1/s",
        )?;
        Ok(())
    }

    /// 2/ω_max (s) and ω_max (rad/s) of the free string with the top drive.
    pub fn stability_limit(&self) -> Result<(f64, f64)> {
        StringModel::stability_limit(&self.string, Frame::FreeTop { inertia_kg_m2: self.drive.inertia_kg_m2 })
    }

    /// Length of the observation vector.
    pub fn obs_dim(&self) -> usize {
        OBS_BASE + self.observation.downhole_entries()
    }

    /// Steps of an episode (`episode_s / control_interval_s`).
    pub fn max_episode_steps(&self) -> usize {
        (self.episode_s / self.control_interval_s).round() as usize
    }
}

/// What the agent observes: surface measurements only, or also the downhole
/// bit-speed channel (delayed, at a lower rate).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Observation {
    /// Surface measurements and the downhole mean bit speed.
    Full,
    /// Surface measurements only.
    Surface,
    /// Surface measurements and the downhole mean, min and max bit speed over each period
    /// (a mud-pulse telemetry summary).
    Telemetry,
}

impl Observation {
    pub const NAMES: [&'static str; 3] = ["full", "surface", "telemetry"];
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "full" => Some(Observation::Full),
            "surface" => Some(Observation::Surface),
            "telemetry" => Some(Observation::Telemetry),
            _ => None,
        }
    }
    /// How many downhole entries the observation has.
    pub fn downhole_entries(self) -> usize {
        match self {
            Observation::Full => 1,
            Observation::Surface => 0,
            Observation::Telemetry => 3,
        }
    }
    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }
}

/// Observation entries without the downhole channel.
pub const OBS_BASE: usize = 9;
/// Observations are clipped to ±this.
pub const OBS_BOUND: f64 = 10.0;

/// How one environment starts an episode; drawn by the caller from its seeded RNG.
#[derive(Clone, Debug, PartialEq)]
pub struct ResetSpec {
    /// Seed of the friction-noise stream (the sensor noise uses stream 1 of the same seed).
    pub seed: u64,
    /// The fixed action of the warm-up (and the episode's "last action").
    pub warm_action: [f64; 2],
    /// This episode's friction coefficients (domain randomisation), or the config's.
    pub friction: Friction,
    /// The start: warm-up length in control intervals (`None`: the config's `warmup_s`;
    /// 0: the episode starts at rest) and the drive it runs under.
    pub warmup_intervals: Option<usize>,
    pub warmup_drive: DriveMode,
    /// The factor on the cutting torque at the start.
    pub cutting_scale: f64,
    /// Formation changes: (control interval of the episode at whose start it applies,
    /// new friction, new cutting-torque factor), in increasing interval order.
    pub formations: Vec<(u64, Friction, f64)>,
}

impl ResetSpec {
    /// A start of the configuration's kind: the configured warm-up under the stiff PI, the
    /// configuration's cutting torque, no formation change.
    pub fn new(seed: u64, warm_action: [f64; 2], friction: Friction) -> Self {
        ResetSpec {
            seed,
            warm_action,
            friction,
            warmup_intervals: None,
            warmup_drive: DriveMode::StiffPi,
            cutting_scale: 1.0,
            formations: Vec::new(),
        }
    }
}

/// Precomputed constants shared by all environments of a configuration.
#[derive(Clone, Debug)]
pub struct EnvModel {
    pub cfg: EnvConfig,
    /// the SIMD path the kernels run on (read from [`crate::kernel::simd`] when the model is built)
    pub simd: Simd,
    sweep: Sweep,
    n: usize,
    /// FE steps per control interval
    pub steps_per_interval: usize,
    pub warmup_intervals: usize,
    metrics_start_intervals: u64,
    top_k: f64,
    zeta: f64,
    j_td: f64,
    kp: f64,
    ki: f64,
    kp_inner: f64,
    ki_inner: f64,
    hp_a: f64,
    lp_b: f64,
    t_lim: f64,
    a: f64,
    b: f64,
    n_cut: f64,
    inv_w0: f64,
    r_b: f64,
    band: f64,
    law: StickLaw,
    white_amp: f64,
    ou_rho: f64,
    ou_innov: f64,
    wob_lam: f64,
    d_slope: f64,
    wob_th: f64,
    area: f64,
    rop_max: f64,
    dh_delay: usize,
    dh_period: usize,
    noise_speed: f64,
    noise_torque: f64,
    noise_wob: f64,
    noise_dh: f64,
    sensor_noise: bool,
}

fn map(a: f64, lo: f64, hi: f64) -> f64 {
    lo + 0.5 * (a + 1.0) * (hi - lo)
}

impl EnvModel {
    pub fn new(cfg: &EnvConfig) -> Result<Self> {
        cfg.validate()?;
        let c = cfg.clone();
        let string = StringModel::new(
            &c.string,
            c.alpha_per_s,
            c.beta_s,
            c.dt_s,
            Frame::FreeTop { inertia_kg_m2: c.drive.inertia_kg_m2 },
        )?;
        let top = &c.string.sections[0];
        let zeta = top.impedance_nms_per_rad();
        let j_td = c.drive.inertia_kg_m2;
        let d = &c.drive;
        let f1 = if d.soft_tuning_hz > 0.0 || d.mode != DriveMode::SoftSpeed {
            d.soft_tuning_hz
        } else {
            c.string.modes_clamped()?.omega_rad_s[0] / (2.0 * std::f64::consts::PI)
        };
        let (kp, ki) = match d.mode {
            DriveMode::SoftSpeed => (d.soft_kp_impedances * zeta, (2.0 * std::f64::consts::PI * f1).powi(2) * j_td),
            _ => (d.stiff_kp_impedances * zeta, d.stiff_ki_per_s2 * j_td),
        };
        let dt = c.dt_s;
        let m = (c.control_interval_s / dt).round() as usize;
        let s = c.bit.noise_intensity;
        let (white_amp, ou_rho, ou_innov) = if c.noise_correlation_s > 0.0 {
            let tau = c.noise_correlation_s;
            let rho = crate::kernel::exp_neg(dt / tau);
            let sigma = (std::f64::consts::PI * s / tau).sqrt();
            (0.0, rho, sigma * (1.0 - rho * rho).sqrt())
        } else {
            (white_noise_amplitude(s, dt), 0.0, 0.0)
        };
        let r = &c.rop;
        let d_slope = r.depth_of_cut_ref_m / (r.wob_ref_n - r.wob_threshold_n);
        let area = std::f64::consts::PI * r.bit_diameter_m * r.bit_diameter_m / 4.0;
        let rop_max =
            d_slope * (c.wob_max_n - r.wob_threshold_n).max(0.0) * c.speed_max_rad_s / (2.0 * std::f64::consts::PI);
        let iv = c.control_interval_s;
        Ok(EnvModel {
            simd: crate::kernel::simd()?,
            n: string.n,
            sweep: string.sweep,
            steps_per_interval: m,
            warmup_intervals: (c.warmup_s / iv).round() as usize,
            metrics_start_intervals: (c.metrics_start_s / iv).round() as u64,
            top_k: string.top_k,
            zeta,
            j_td,
            kp,
            ki,
            kp_inner: d.stiff_kp_impedances * zeta,
            ki_inner: d.stiff_ki_per_s2 * j_td,
            hp_a: d.ztorque_highpass_s / (d.ztorque_highpass_s + dt),
            lp_b: dt / (d.feedback_lowpass_s + dt),
            t_lim: d.torque_limit_nm,
            a: c.bit.cutting_torque_nm,
            b: c.bit.cutting_ripple_nm,
            n_cut: c.bit.n_cutters,
            inv_w0: 1.0 / c.bit.wob_n,
            r_b: c.bit.bit_radius_m,
            band: c.bit.stick_band_rad_s,
            law: c.bit.stick_law,
            white_amp,
            ou_rho,
            ou_innov,
            wob_lam: if c.wob_time_constant_s > 0.0 { crate::kernel::exp_neg(dt / c.wob_time_constant_s) } else { 0.0 },
            d_slope,
            wob_th: r.wob_threshold_n,
            area,
            rop_max: rop_max.max(f64::MIN_POSITIVE),
            dh_delay: (c.downhole_delay_s / iv).round() as usize,
            dh_period: (c.downhole_period_s / iv).round() as usize,
            noise_speed: c.surface_speed_noise_rad_s,
            noise_torque: c.surface_torque_noise_nm,
            noise_wob: c.wob_noise_n,
            noise_dh: c.downhole_noise_rad_s,
            sensor_noise: c.surface_speed_noise_rad_s > 0.0
                || c.surface_torque_noise_nm > 0.0
                || c.wob_noise_n > 0.0
                || c.downhole_noise_rad_s > 0.0,
            cfg: c,
        })
    }

    /// The surface speed (rad/s) and WOB (N) an action in [−1, 1]² commands.
    pub fn setpoints(&self, a: [f64; 2]) -> (f64, f64) {
        let c = &self.cfg;
        (map(a[0], c.speed_min_rad_s, c.speed_max_rad_s), map(a[1], c.wob_min_n, c.wob_max_n))
    }

    /// The configuration's own friction coefficients.
    pub fn friction(&self) -> Friction {
        self.cfg.bit.friction()
    }

    pub fn history_len(&self) -> usize {
        self.dh_delay + self.dh_period
    }
}

/// What one control interval reports for one environment (all SI).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct IntervalOut {
    pub surface_speed_mean: f64,
    pub surface_speed_min: f64,
    pub surface_speed_max: f64,
    pub surface_torque_mean: f64,
    pub surface_torque_min: f64,
    pub surface_torque_max: f64,
    pub motor_torque_mean: f64,
    pub bit_speed_mean: f64,
    pub bit_speed_min: f64,
    pub bit_speed_max: f64,
    pub bit_torque_mean: f64,
    pub stuck_fraction: f64,
    pub wob: f64,
    pub rop_m_s: f64,
    /// Pa; infinite when the bit did not advance.
    pub mse_pa: f64,
    pub reward: f64,
    /// The reward's terms, weighted and signed as they enter it (they sum to `reward`).
    pub reward_rop: f64,
    pub reward_oscillation: f64,
    pub reward_stick: f64,
    pub reward_action_change: f64,
}

/// An info entry: its name and how it is read.
pub type InfoField = (&'static str, fn(&IntervalOut) -> f64);
/// An episode metric: its name and how it is read.
pub type EpisodeField = (&'static str, fn(&EpisodeOut) -> f64);

/// The per-step info of the environment: each entry's name (with its unit)
/// and how it is read from an [`IntervalOut`]. The one definition of the info
/// keys: the bindings and the Python package take names and order from here.
pub const INFO: [InfoField; 16] = [
    ("surface_speed_rad_s", |o| o.surface_speed_mean),
    ("surface_torque_nm", |o| o.surface_torque_mean),
    ("motor_torque_nm", |o| o.motor_torque_mean),
    ("bit_speed_rad_s", |o| o.bit_speed_mean),
    ("bit_speed_min_rad_s", |o| o.bit_speed_min),
    ("bit_speed_max_rad_s", |o| o.bit_speed_max),
    ("bit_torque_nm", |o| o.bit_torque_mean),
    ("stuck_fraction", |o| o.stuck_fraction),
    ("wob_n", |o| o.wob),
    ("rop_m_s", |o| o.rop_m_s),
    ("mse_pa", |o| o.mse_pa),
    ("surface_torque_max_nm", |o| o.surface_torque_max),
    ("reward_rop", |o| o.reward_rop),
    ("reward_oscillation", |o| o.reward_oscillation),
    ("reward_stick", |o| o.reward_stick),
    ("reward_action_change", |o| o.reward_action_change),
];

/// The episode metrics (reported with the prefix `episode_`): names and readers.
pub const EPISODE: [EpisodeField; 10] = [
    ("severity_index", |e| e.severity_index().0),
    ("severity_index_range", |e| e.severity_index().1),
    ("stick_fraction", |e| e.stick_fraction),
    ("mean_rop_m_s", |e| e.mean_rop_m_s),
    ("bit_speed_mean_rad_s", |e| e.bit_speed_mean),
    ("bit_speed_min_rad_s", |e| e.bit_speed_min),
    ("bit_speed_max_rad_s", |e| e.bit_speed_max),
    ("depth_m", |e| e.depth_m),
    ("mse_pa", |e| e.mse_pa),
    ("surface_torque_max_nm", |e| e.surface_torque_max_nm),
];

/// The stick-slip severity index of a bit-speed record in its two forms,
/// `((max − min)/(2·mean), (max − min)/mean)`; infinite when the mean is not
/// positive (a bit that never turns forward). The one definition used by the
/// environment and by `stickslip.metrics.severity`.
pub fn severity_index(min: f64, max: f64, mean: f64) -> (f64, f64) {
    if mean > 0.0 {
        let span = max - min;
        (span / (2.0 * mean), span / mean)
    } else {
        (f64::INFINITY, f64::INFINITY)
    }
}

/// The whole-episode metrics of one environment.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EpisodeOut {
    pub steps: u64,
    pub bit_speed_mean: f64,
    pub bit_speed_min: f64,
    pub bit_speed_max: f64,
    pub stick_fraction: f64,
    pub mean_rop_m_s: f64,
    pub depth_m: f64,
    /// Teale's MSE over the episode, Pa (inf if the bit did not advance)
    pub mse_pa: f64,
    /// the largest surface (top-element) torque, N·m
    pub surface_torque_max_nm: f64,
}

impl EpisodeOut {
    /// [`severity_index`] of the episode's bit speed.
    pub fn severity_index(&self) -> (f64, f64) {
        severity_index(self.bit_speed_min, self.bit_speed_max, self.bit_speed_mean)
    }
}

/// `L` environments stepped together in SIMD lanes (see [`crate::kernel`]).
#[derive(Clone)]
pub struct EnvBlock<const L: usize> {
    /// q (rad), v (rad/s) and the sweep's scratch of every DOF, top to bit
    state: LaneState<L>,
    stuck: [bool; L],
    rng: LaneRng<L>,
    fr: [Friction; L],
    omega_set: [f64; L],
    wob_cmd: [f64; L],
    integ: [f64; L],
    integ_inner: [f64; L],
    hp_out: [f64; L],
    hp_in_prev: [f64; L],
    lp: [f64; L],
    tm_prev: [f64; L],
    vtop_prev: [f64; L],
    wob: [f64; L],
    ou: [f64; L],
    action: [[f64; 2]; L],
    // episode accumulators
    ep_steps: [u64; L],
    ep_stuck: [u64; L],
    ep_sum: [f64; L],
    ep_min: [f64; L],
    ep_max: [f64; L],
    ep_depth: [f64; L],
    ep_erot: [f64; L],
    ep_wob_sum: [f64; L],
    ep_tmax: [f64; L],
    /// control intervals since the episode began
    ep_intervals: [u64; L],
    // downhole channel: rings of interval mean/min/max bit speed, newest at `dh_pos - 1`
    dh_hist: Vec<[f64; L]>,
    dh_hist_min: Vec<[f64; L]>,
    dh_hist_max: Vec<[f64; L]>,
    dh_pos: usize,
    intervals: [u64; L],
    dh_value: [f64; L],
    dh_min: [f64; L],
    dh_max: [f64; L],
    // measurement noise of the last interval's observed surface values (3 speeds, 3 torques, WOB)
    srngs: Vec<Xoshiro256PlusPlus>,
    meas_noise: [[f64; 7]; L],
    // the formation: factor on the cutting torque, and the changes still to come
    cut_scale: [f64; L],
    formations: Vec<Vec<(u64, Friction, f64)>>,
    next_formation: [usize; L],
}

impl<const L: usize> EnvBlock<L> {
    pub fn new(m: &EnvModel) -> Self {
        Self::try_new(m).expect("out of memory")
    }

    /// [`EnvBlock::new`], allocated fallibly.
    pub fn try_new(m: &EnvModel) -> Result<Self> {
        let f = m.friction();
        let what = "the environments' state";
        Ok(EnvBlock {
            state: LaneState::try_new(m.n, what)?,
            stuck: [false; L],
            rng: LaneRng::new(0, 0),
            fr: [f; L],
            omega_set: [0.0; L],
            wob_cmd: [0.0; L],
            integ: [0.0; L],
            integ_inner: [0.0; L],
            hp_out: [0.0; L],
            hp_in_prev: [0.0; L],
            lp: [0.0; L],
            tm_prev: [0.0; L],
            vtop_prev: [0.0; L],
            wob: [0.0; L],
            ou: [0.0; L],
            action: [[0.0; 2]; L],
            ep_steps: [0; L],
            ep_stuck: [0; L],
            ep_sum: [0.0; L],
            ep_min: [f64::INFINITY; L],
            ep_max: [f64::NEG_INFINITY; L],
            ep_depth: [0.0; L],
            ep_erot: [0.0; L],
            ep_wob_sum: [0.0; L],
            ep_tmax: [f64::NEG_INFINITY; L],
            ep_intervals: [0; L],
            dh_hist: try_vec(m.history_len().max(1), [0.0; L], "the downhole channel's history")?,
            dh_hist_min: try_vec(m.history_len().max(1), [0.0; L], "the downhole channel's history")?,
            dh_hist_max: try_vec(m.history_len().max(1), [0.0; L], "the downhole channel's history")?,
            dh_pos: 0,
            intervals: [0; L],
            dh_value: [0.0; L],
            dh_min: [0.0; L],
            dh_max: [0.0; L],
            srngs: (0..L as u64).map(|k| sample_rng(0, k)).collect(),
            meas_noise: [[0.0; 7]; L],
            cut_scale: [1.0; L],
            formations: vec![Vec::new(); L],
            next_formation: [0; L],
        })
    }

    /// Put lane `k` at rest with the reset's parameters (no warm-up yet).
    fn rest_lane(&mut self, m: &EnvModel, k: usize, r: &ResetSpec) {
        let (q, v, _) = self.state.parts_mut();
        for j in 0..m.n {
            q[j][k] = 0.0;
            v[j][k] = 0.0;
        }
        self.stuck[k] = false;
        self.rng.seed_lane(k, stream_seed(r.seed, 0));
        self.srngs[k] = sample_rng(r.seed, 1);
        self.fr[k] = r.friction;
        self.cut_scale[k] = r.cutting_scale;
        self.formations[k] = r.formations.clone();
        self.next_formation[k] = 0;
        self.meas_noise[k] = [0.0; 7];
        let (w, wob) = m.setpoints(r.warm_action);
        self.omega_set[k] = w;
        self.wob_cmd[k] = wob;
        self.wob[k] = wob;
        self.action[k] = r.warm_action;
        for x in [
            &mut self.integ,
            &mut self.integ_inner,
            &mut self.hp_out,
            &mut self.hp_in_prev,
            &mut self.lp,
            &mut self.tm_prev,
            &mut self.vtop_prev,
            &mut self.ou,
            &mut self.dh_value,
            &mut self.dh_min,
            &mut self.dh_max,
        ] {
            x[k] = 0.0;
        }
        for h in self.dh_hist.iter_mut().chain(self.dh_hist_min.iter_mut()).chain(self.dh_hist_max.iter_mut()) {
            h[k] = 0.0;
        }
        self.intervals[k] = 0;
        self.clear_episode(k);
    }

    /// Hand lane `k` over from the warm-up's stiff PI to the configured drive
    /// without a bump: the integral torque, the Z-Torque filter input and the
    /// torque-feedback mean start from their current values.
    fn switch_on(&mut self, m: &EnvModel, k: usize, from: DriveMode) {
        if from == m.cfg.drive.mode {
            return;
        }
        match m.cfg.drive.mode {
            DriveMode::StiffPi => {}
            DriveMode::SoftSpeed => {
                // the soft PI's first output equals the stiff PI's last: the integral takes the difference
                if m.ki > 0.0 {
                    let e = self.omega_set[k] - self.state.v()[0][k];
                    self.integ[k] = (self.tm_prev[k] - m.kp * e) / m.ki;
                }
            }
            DriveMode::ZTorque => {
                // start the high-pass from the current pipe-torque estimate: zero output
                let dt = m.sweep.dt;
                self.hp_in_prev[k] = self.tm_prev[k] - m.j_td * (self.state.v()[0][k] - self.vtop_prev[k]) / dt;
                self.hp_out[k] = 0.0;
            }
            DriveMode::TorqueFeedback => {
                self.lp[k] = m.top_k * (self.state.q()[0][k] - self.state.q()[1][k]);
            }
        }
    }

    fn clear_episode(&mut self, k: usize) {
        self.ep_steps[k] = 0;
        self.ep_stuck[k] = 0;
        self.ep_sum[k] = 0.0;
        self.ep_min[k] = f64::INFINITY;
        self.ep_max[k] = f64::NEG_INFINITY;
        self.ep_depth[k] = 0.0;
        self.ep_erot[k] = 0.0;
        self.ep_wob_sum[k] = 0.0;
        self.ep_tmax[k] = f64::NEG_INFINITY;
        self.ep_intervals[k] = 0;
    }

    /// Set every lane's commands from its action (already clipped to [−1, 1]).
    fn command(&mut self, m: &EnvModel, actions: &[[f64; 2]; L]) {
        for k in 0..L {
            let (w, wob) = m.setpoints(actions[k]);
            self.omega_set[k] = w;
            self.wob_cmd[k] = wob;
        }
    }

    /// One FE step of all lanes; accumulates into `acc`.
    #[inline(always)]
    fn fe_step(&mut self, m: &EnvModel, acc: &mut Acc<L>, mode: DriveMode, z: &[f64; L]) {
        let nb = m.n - 1;
        let dt = m.sweep.dt;
        // measurements at the step's start
        let mut omega_td = [0.0; L];
        let mut t_pipe = [0.0; L];
        for k in 0..L {
            omega_td[k] = self.state.v()[0][k];
            t_pipe[k] = m.top_k * (self.state.q()[0][k] - self.state.q()[1][k]);
        }
        // the drive's controller
        let mut tm = [0.0; L];
        match mode {
            DriveMode::StiffPi => {
                for k in 0..L {
                    let e = self.omega_set[k] - omega_td[k];
                    tm[k] = pi_step(&mut self.integ[k], e, m.kp_inner, m.ki_inner, m.t_lim, dt);
                }
            }
            DriveMode::SoftSpeed => {
                for k in 0..L {
                    let e = self.omega_set[k] - omega_td[k];
                    tm[k] = pi_step(&mut self.integ[k], e, m.kp, m.ki, m.t_lim, dt);
                }
            }
            DriveMode::ZTorque => {
                for k in 0..L {
                    let est = self.tm_prev[k] - m.j_td * (omega_td[k] - self.vtop_prev[k]) / dt;
                    self.hp_out[k] = m.hp_a * (self.hp_out[k] + est - self.hp_in_prev[k]);
                    self.hp_in_prev[k] = est;
                    let e = self.omega_set[k] - omega_td[k] - m.cfg.drive.ztorque_kappa * self.hp_out[k] / m.zeta;
                    tm[k] = pi_step(&mut self.integ[k], e, m.kp_inner, m.ki_inner, m.t_lim, dt);
                }
            }
            DriveMode::TorqueFeedback => {
                for k in 0..L {
                    self.lp[k] += m.lp_b * (t_pipe[k] - self.lp[k]);
                    let e =
                        self.omega_set[k] - omega_td[k] - m.cfg.drive.feedback_gain * (t_pipe[k] - self.lp[k]) / m.zeta;
                    tm[k] = pi_step(&mut self.integ[k], e, m.kp_inner, m.ki_inner, m.t_lim, dt);
                }
            }
        }
        // the bit torque besides friction, scaled by W/W_0
        let mut other = [0.0; L];
        let ou = m.ou_innov > 0.0;
        for k in 0..L {
            let xi = if ou {
                self.ou[k] = m.ou_rho.mul_add(self.ou[k], m.ou_innov * z[k]);
                self.ou[k]
            } else {
                m.white_amp * z[k]
            };
            let s = self.wob[k] * m.inv_w0;
            let c = self.cut_scale[k];
            other[k] = s * (cutting_torque(c * m.a, c * m.b, m.n_cut, self.state.q()[nb][k]) + xi);
        }
        let v_free = {
            let (q, v, y) = self.state.parts_mut();
            m.sweep.forward(q, v, y, Some(&tm))
        };
        let g = m.sweep.g;
        let mut vbit = [0.0; L];
        let mut torque = [0.0; L];
        for k in 0..L {
            let u = self.state.v()[nb][k];
            let (t, u_next, st) =
                bit_law(m.law, &self.fr[k], m.band, u, v_free[k], g, other[k], self.wob[k] * m.r_b, self.stuck[k]);
            vbit[k] = u_next;
            torque[k] = t;
            self.stuck[k] = st;
        }
        {
            let (q, v, y) = self.state.parts_mut();
            m.sweep.back(q, v, y, vbit);
        }
        acc.add(&omega_td, &t_pipe, &tm, &vbit, &torque, &self.stuck, &self.wob, dt, m);
        self.tm_prev = tm;
        self.vtop_prev = omega_td;
        for k in 0..L {
            self.wob[k] = m.wob_lam.mul_add(self.wob[k] - self.wob_cmd[k], self.wob_cmd[k]);
        }
    }

    /// One control interval of all lanes; `actions` are clipped to [−1, 1].
    /// Returns each lane's interval report (with its reward).
    #[inline(always)]
    pub fn interval(&mut self, m: &EnvModel, actions: &[[f64; 2]; L]) -> [IntervalOut; L] {
        // formation changes due at the start of this interval of the episode
        for k in 0..L {
            while let Some(&(at, fr, cut)) = self.formations[k].get(self.next_formation[k]) {
                if at > self.ep_intervals[k] {
                    break;
                }
                self.fr[k] = fr;
                self.cut_scale[k] = cut;
                self.next_formation[k] += 1;
            }
        }
        self.interval_with(m, actions, m.cfg.drive.mode)
    }

    #[inline(always)]
    fn interval_with(&mut self, m: &EnvModel, actions: &[[f64; 2]; L], mode: DriveMode) -> [IntervalOut; L] {
        self.command(m, actions);
        let mut acc = Acc::<L>::new();
        // the noise: one Box–Muller pair per lane every second step of the interval
        // (pairs start afresh with each interval, so a lane's draws never depend on the batch)
        let noisy = m.white_amp > 0.0 || m.ou_innov > 0.0;
        let mut spare = [0.0; L];
        for s in 0..m.steps_per_interval {
            let z = if !noisy {
                [0.0; L]
            } else if s.is_multiple_of(2) {
                let (z, next) = self.rng.normal_pair();
                spare = next;
                z
            } else {
                spare
            };
            self.fe_step(m, &mut acc, mode, &z);
        }
        let mut out = acc.finish(m);
        let w = &m.cfg.reward;
        for k in 0..L {
            let o = &mut out[k];
            let da = (actions[k][0] - self.action[k][0]).powi(2) + (actions[k][1] - self.action[k][1]).powi(2);
            o.reward_rop = w.rop * o.rop_m_s / m.rop_max;
            o.reward_oscillation = -w.oscillation * acc.dev[k] / (m.steps_per_interval as f64 * m.cfg.speed_max_rad_s);
            o.reward_stick = -w.stick * o.stuck_fraction;
            o.reward_action_change = -w.action_change * da;
            o.reward = o.reward_rop + o.reward_oscillation + o.reward_stick + o.reward_action_change;
            self.action[k] = actions[k];
            // episode accumulators, from metrics_start_s into the episode on
            self.ep_intervals[k] += 1;
            if self.ep_intervals[k] <= m.metrics_start_intervals {
                continue;
            }
            self.ep_steps[k] += m.steps_per_interval as u64;
            self.ep_stuck[k] += acc.n_stuck[k];
            self.ep_sum[k] += acc.bit_sum[k];
            self.ep_min[k] = self.ep_min[k].min(o.bit_speed_min);
            self.ep_max[k] = self.ep_max[k].max(o.bit_speed_max);
            self.ep_depth[k] += acc.depth[k];
            self.ep_erot[k] += acc.e_rot[k];
            self.ep_wob_sum[k] += acc.wob_sum[k];
            self.ep_tmax[k] = self.ep_tmax[k].max(o.surface_torque_max);
        }
        // downhole channel
        let h = self.dh_hist.len();
        for k in 0..L {
            self.dh_hist[self.dh_pos][k] = out[k].bit_speed_mean;
            self.dh_hist_min[self.dh_pos][k] = out[k].bit_speed_min;
            self.dh_hist_max[self.dh_pos][k] = out[k].bit_speed_max;
        }
        self.dh_pos = (self.dh_pos + 1) % h;
        for k in 0..L {
            self.intervals[k] += 1;
            if self.intervals[k].is_multiple_of(m.dh_period as u64) {
                // mean (min, max) of the `period` intervals that ended `delay` intervals ago
                let avail = (self.intervals[k] as usize).min(h);
                let (mut s, mut lo, mut hi, mut cnt) = (0.0, f64::INFINITY, f64::NEG_INFINITY, 0.0);
                for i in m.dh_delay..m.dh_delay + m.dh_period {
                    if i < avail {
                        let j = (self.dh_pos + h - 1 - i) % h;
                        s += self.dh_hist[j][k];
                        lo = lo.min(self.dh_hist_min[j][k]);
                        hi = hi.max(self.dh_hist_max[j][k]);
                        cnt += 1.0;
                    }
                }
                if cnt > 0.0 {
                    let mut v = [s / cnt, lo, hi];
                    if m.noise_dh > 0.0 {
                        for x in v.iter_mut() {
                            let z = standard_normal(&mut self.srngs[k]);
                            *x = m.noise_dh.mul_add(z, *x);
                        }
                    }
                    (self.dh_value[k], self.dh_min[k], self.dh_max[k]) = (v[0], v[1], v[2]);
                }
            }
        }
        // measurement noise of what the surface sensors report for this interval
        if m.sensor_noise {
            for k in 0..L {
                let sd = [
                    m.noise_speed,
                    m.noise_speed,
                    m.noise_speed,
                    m.noise_torque,
                    m.noise_torque,
                    m.noise_torque,
                    m.noise_wob,
                ];
                for (x, s) in self.meas_noise[k].iter_mut().zip(sd) {
                    *x = if s > 0.0 {
                        let z = standard_normal(&mut self.srngs[k]);
                        s * z
                    } else {
                        0.0
                    };
                }
            }
        }
        out
    }

    /// The observation of lane `k` after the interval `o` (see the Python docs).
    pub fn observe(&self, m: &EnvModel, k: usize, o: &IntervalOut, obs: &mut [f32]) {
        let c = &m.cfg;
        let ws = 1.0 / c.speed_max_rad_s;
        let ts = 1.0 / c.drive.torque_limit_nm;
        let e = &self.meas_noise[k];
        let vals = [
            (o.surface_speed_mean + e[0]) * ws,
            (o.surface_speed_min + e[1]) * ws,
            (o.surface_speed_max + e[2]) * ws,
            (o.surface_torque_mean + e[3]) * ts,
            (o.surface_torque_min + e[4]) * ts,
            (o.surface_torque_max + e[5]) * ts,
            (o.wob + e[6]) / c.wob_max_n,
            self.action[k][0],
            self.action[k][1],
            self.dh_value[k] * ws,
            self.dh_min[k] * ws,
            self.dh_max[k] * ws,
        ];
        let n = OBS_BASE + c.observation.downhole_entries();
        for (dst, v) in obs.iter_mut().zip(vals.iter()).take(n) {
            *dst = v.clamp(-OBS_BOUND, OBS_BOUND) as f32;
        }
    }

    pub fn episode(&self, m: &EnvModel, k: usize) -> EpisodeOut {
        let steps = self.ep_steps[k];
        let t = steps as f64 * m.sweep.dt;
        EpisodeOut {
            steps,
            bit_speed_mean: if steps > 0 { self.ep_sum[k] / steps as f64 } else { 0.0 },
            bit_speed_min: self.ep_min[k],
            bit_speed_max: self.ep_max[k],
            stick_fraction: if steps > 0 { self.ep_stuck[k] as f64 / steps as f64 } else { 0.0 },
            mean_rop_m_s: if t > 0.0 { self.ep_depth[k] / t } else { 0.0 },
            depth_m: self.ep_depth[k],
            mse_pa: if self.ep_depth[k] > 0.0 {
                (self.ep_wob_sum[k] / steps as f64) / m.area + self.ep_erot[k] / (m.area * self.ep_depth[k])
            } else {
                f64::INFINITY
            },
            surface_torque_max_nm: self.ep_tmax[k],
        }
    }

    /// Whether every lane's state is finite.
    pub fn finite(&self, k: usize) -> bool {
        self.state.q().iter().chain(self.state.v().iter()).all(|x| x[k].is_finite()) && self.integ[k].is_finite()
    }

    /// Whether lane `k`'s state and what it reports for interval `o` are finite
    /// (the reward and every observed quantity; MSE may be infinite when the bit did not advance).
    pub fn healthy(&self, k: usize, o: &IntervalOut) -> bool {
        self.finite(k)
            && [
                o.reward,
                o.surface_speed_mean,
                o.surface_speed_min,
                o.surface_speed_max,
                o.surface_torque_mean,
                o.surface_torque_min,
                o.surface_torque_max,
                o.wob,
                o.bit_speed_mean,
                o.rop_m_s,
                self.dh_value[k],
                self.dh_min[k],
                self.dh_max[k],
            ]
            .iter()
            .all(|x| x.is_finite())
    }

    /// Copy lane `src_k` of `src` into lane `k` of `self`.
    pub fn copy_lane_from<const M: usize>(&mut self, k: usize, src: &EnvBlock<M>, sk: usize) {
        let (q, v, _) = self.state.parts_mut();
        for j in 0..q.len() {
            q[j][k] = src.state.q()[j][sk];
            v[j][k] = src.state.v()[j][sk];
        }
        self.stuck[k] = src.stuck[sk];
        self.rng.copy_lane(k, &src.rng, sk);
        self.srngs[k] = src.srngs[sk].clone();
        self.fr[k] = src.fr[sk];
        self.formations[k] = src.formations[sk].clone();
        macro_rules! cp {
            ($($f:ident),*) => { $( self.$f[k] = src.$f[sk]; )* };
        }
        cp!(
            omega_set,
            wob_cmd,
            integ,
            integ_inner,
            hp_out,
            hp_in_prev,
            lp,
            tm_prev,
            vtop_prev,
            wob,
            ou,
            action,
            ep_steps,
            ep_stuck,
            ep_sum,
            ep_min,
            ep_max,
            ep_depth,
            ep_erot,
            ep_wob_sum,
            ep_tmax,
            ep_intervals,
            intervals,
            dh_value,
            dh_min,
            dh_max,
            meas_noise,
            cut_scale,
            next_formation
        );
        // the downhole history is stored newest-last relative to each block's ring position
        let h = self.dh_hist.len();
        for i in 0..h {
            let (a, b) = ((self.dh_pos + h - 1 - i) % h, (src.dh_pos + h - 1 - i) % h);
            self.dh_hist[a][k] = src.dh_hist[b][sk];
            self.dh_hist_min[a][k] = src.dh_hist_min[b][sk];
            self.dh_hist_max[a][k] = src.dh_hist_max[b][sk];
        }
    }
}

/// The PI law with conditional integration (no wind-up while saturated in the
/// direction of the error): returns the saturated torque.
#[inline(always)]
fn pi_step(integ: &mut f64, e: f64, kp: f64, ki: f64, lim: f64, dt: f64) -> f64 {
    let raw = kp.mul_add(e, ki * *integ);
    let sat = raw.clamp(-lim, lim);
    if sat == raw || (raw > lim && e < 0.0) || (raw < -lim && e > 0.0) {
        *integ = e.mul_add(dt, *integ);
    }
    sat
}

/// Per-interval accumulators of a block.
struct Acc<const L: usize> {
    n: f64,
    s_sum: [f64; L],
    s_min: [f64; L],
    s_max: [f64; L],
    t_sum: [f64; L],
    t_min: [f64; L],
    t_max: [f64; L],
    tm_sum: [f64; L],
    bit_sum: [f64; L],
    b_min: [f64; L],
    b_max: [f64; L],
    bt_sum: [f64; L],
    dev: [f64; L],
    n_stuck: [u64; L],
    depth: [f64; L],
    e_rot: [f64; L],
    wob: [f64; L],
    wob_sum: [f64; L],
}

impl<const L: usize> Acc<L> {
    fn new() -> Self {
        Acc {
            n: 0.0,
            s_sum: [0.0; L],
            s_min: [f64::INFINITY; L],
            s_max: [f64::NEG_INFINITY; L],
            t_sum: [0.0; L],
            t_min: [f64::INFINITY; L],
            t_max: [f64::NEG_INFINITY; L],
            tm_sum: [0.0; L],
            bit_sum: [0.0; L],
            b_min: [f64::INFINITY; L],
            b_max: [f64::NEG_INFINITY; L],
            bt_sum: [0.0; L],
            dev: [0.0; L],
            n_stuck: [0; L],
            depth: [0.0; L],
            e_rot: [0.0; L],
            wob: [0.0; L],
            wob_sum: [0.0; L],
        }
    }

    /// Accumulate one FE step of every lane (branch-free, so it vectorises).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn add(
        &mut self,
        surface: &[f64; L],
        t_pipe: &[f64; L],
        tm: &[f64; L],
        bit: &[f64; L],
        bit_torque: &[f64; L],
        stuck: &[bool; L],
        wob: &[f64; L],
        dt: f64,
        m: &EnvModel,
    ) {
        #[inline(always)]
        fn lo(a: f64, b: f64) -> f64 {
            if b < a {
                b
            } else {
                a
            }
        }
        #[inline(always)]
        fn hi(a: f64, b: f64) -> f64 {
            if b > a {
                b
            } else {
                a
            }
        }
        self.n += 1.0;
        let inv_2pi = 1.0 / (2.0 * std::f64::consts::PI);
        for k in 0..L {
            self.s_sum[k] += surface[k];
            self.s_min[k] = lo(self.s_min[k], surface[k]);
            self.s_max[k] = hi(self.s_max[k], surface[k]);
            self.t_sum[k] += t_pipe[k];
            self.t_min[k] = lo(self.t_min[k], t_pipe[k]);
            self.t_max[k] = hi(self.t_max[k], t_pipe[k]);
            self.tm_sum[k] += tm[k];
            self.bit_sum[k] += bit[k];
            self.b_min[k] = lo(self.b_min[k], bit[k]);
            self.b_max[k] = hi(self.b_max[k], bit[k]);
            self.bt_sum[k] += bit_torque[k];
            self.dev[k] += (bit[k] - surface[k]).abs();
            self.n_stuck[k] += stuck[k] as u64;
            let dphi = bit[k] * dt;
            let d = m.d_slope * hi(wob[k] - m.wob_th, 0.0);
            self.depth[k] += d * hi(dphi, 0.0) * inv_2pi;
            self.e_rot[k] += bit_torque[k] * dphi;
            self.wob[k] = wob[k];
            self.wob_sum[k] += wob[k];
        }
    }

    fn finish(&self, m: &EnvModel) -> [IntervalOut; L] {
        let n = self.n;
        let t = n * m.sweep.dt;
        let mut out = [IntervalOut::default(); L];
        for k in 0..L {
            let depth = self.depth[k];
            out[k] = IntervalOut {
                surface_speed_mean: self.s_sum[k] / n,
                surface_speed_min: self.s_min[k],
                surface_speed_max: self.s_max[k],
                surface_torque_mean: self.t_sum[k] / n,
                surface_torque_min: self.t_min[k],
                surface_torque_max: self.t_max[k],
                motor_torque_mean: self.tm_sum[k] / n,
                bit_speed_mean: self.bit_sum[k] / n,
                bit_speed_min: self.b_min[k],
                bit_speed_max: self.b_max[k],
                bit_torque_mean: self.bt_sum[k] / n,
                stuck_fraction: self.n_stuck[k] as f64 / n,
                wob: self.wob[k],
                rop_m_s: depth / t,
                mse_pa: if depth > 0.0 {
                    self.wob[k] / m.area + self.e_rot[k] / (m.area * depth)
                } else {
                    f64::INFINITY
                },
                ..Default::default()
            };
        }
        out
    }
}

/// Reset one environment: at rest, then `warmup_intervals` control intervals
/// at the fixed warm-up action under the warm-up drive (by default the stiff PI,
/// the rig before any mitigation is switched on), in a one-lane block; then the
/// configured drive takes over without a bump. The episode's accumulators start after the warm-up.
pub fn warm_up(m: &EnvModel, r: &ResetSpec) -> Result<(EnvBlock<1>, IntervalOut)> {
    warm_up_with(m, r, &NEVER)
}

/// [`warm_up`] that stops with [`Error::Cancelled`] soon after `cancel` is set.
pub fn warm_up_with(m: &EnvModel, r: &ResetSpec, cancel: &AtomicBool) -> Result<(EnvBlock<1>, IntervalOut)> {
    r.friction.validate_with("friction.")?;
    if !r.warm_action.iter().all(|x| x.is_finite() && x.abs() <= 1.0) {
        return Err(Error::invalid(
            "warm_action",
            r.warm_action[0],
            format!("{:?} must be two finite numbers in [-1, 1]", r.warm_action),
        ));
    }
    check::within("cutting_scale", r.cutting_scale, 0.0, CUTTING_SCALE_MAX, "-")?;
    if r.formations.len() > FORMATION_CHANGES_MAX {
        return Err(Error::invalid(
            "formations",
            r.formations.len() as f64,
            format!("at most {FORMATION_CHANGES_MAX} changes per episode"),
        ));
    }
    for (i, (at, fr, cut)) in r.formations.iter().enumerate() {
        fr.validate_with(&format!("formations[{i}]."))?;
        check::within(&format!("formations[{i}].cutting_scale"), *cut, 0.0, CUTTING_SCALE_MAX, "-")?;
        if i > 0 && *at < r.formations[i - 1].0 {
            return Err(Error::invalid(
                &format!("formations[{i}].interval"),
                *at as f64,
                "the changes must be in time order",
            ));
        }
    }
    let n_warm = r.warmup_intervals.unwrap_or(m.warmup_intervals);
    if n_warm as f64 * m.cfg.control_interval_s > WARMUP_MAX_S + 1e-9 {
        return Err(Error::invalid(
            "warmup_intervals",
            n_warm as f64,
            format!("the warm-up must be at most {WARMUP_MAX_S} s"),
        ));
    }
    let mut b = EnvBlock::<1>::try_new(m)?;
    b.rest_lane(m, 0, r);
    let a = [r.warm_action];
    let mut last = IntervalOut::default();
    let every = (CANCEL_CHECK_STEPS / m.steps_per_interval).max(1);
    for i in 0..n_warm {
        if i % every == 0 {
            cancelled(cancel)?;
        }
        last = m.simd.run(
            #[inline(always)]
            || b.interval_with(m, &a, r.warmup_drive),
        )[0];
    }
    if n_warm == 0 {
        // at rest: what the sensors read before anything moves
        last = IntervalOut { wob: b.wob[0], mse_pa: f64::INFINITY, ..Default::default() };
    }
    b.switch_on(m, 0, r.warmup_drive);
    if !b.healthy(0, &last) {
        return Err(Error::Diverged { time_s: m.cfg.warmup_s, detail: "non-finite state in the warm-up".into() });
    }
    b.clear_episode(0);
    Ok((b, last))
}

/// `n` environments: a one-lane block for a single env, blocks of 8 lanes up
/// to 32 envs (so that small batches still use both cores), of 16 beyond.
/// Environment `i` is lane `i % L` of block `i / L`.
pub enum EnvBatch {
    One(EnvModel, Vec<EnvBlock<1>>),
    Wide8(EnvModel, Vec<EnvBlock<8>>),
    Wide16(EnvModel, Vec<EnvBlock<16>>),
}

/// Below this many lane-steps per control interval a batch steps on one thread.
pub const PARALLEL_MIN_LANE_STEPS: usize = 2048;

fn step_blocks<const L: usize>(
    m: &EnvModel,
    blocks: &mut [EnvBlock<L>],
    actions: &[[f64; 2]],
    out: &mut [IntervalOut],
    cancel: &AtomicBool,
) -> Result<()> {
    use rayon::prelude::*;
    let path = m.simd.for_lanes(L);
    let one = |(bi, (blk, o)): (usize, (&mut EnvBlock<L>, &mut [IntervalOut]))| -> Result<()> {
        cancelled(cancel)?;
        let mut a = [[0.0; 2]; L];
        for (k, ak) in a.iter_mut().enumerate() {
            if let Some(x) = actions.get(bi * L + k) {
                *ak = *x;
            }
        }
        let r = path.run(
            #[inline(always)]
            || blk.interval(m, &a),
        );
        let active = o.len();
        o.copy_from_slice(&r[..active]);
        match (0..active).find(|&k| !blk.healthy(k, &r[k])) {
            Some(k) => Err(unhealthy(bi * L + k)),
            None => Ok(()),
        }
    };
    // Waking the thread pool costs tens of microseconds: small batches run on
    // the calling thread. Blocks are independent, so the results are the same.
    if blocks.len() * L * m.steps_per_interval < PARALLEL_MIN_LANE_STEPS {
        blocks.iter_mut().zip(out.chunks_mut(L)).enumerate().try_for_each(one)
    } else {
        blocks.par_iter_mut().zip(out.par_chunks_mut(L)).enumerate().try_for_each(one)
    }
}

fn unhealthy(i: usize) -> Error {
    Error::Diverged {
        time_s: f64::NAN,
        detail: format!("environment {i} has a non-finite state, observation or reward (reset it)"),
    }
}

impl EnvBatch {
    pub fn new(cfg: &EnvConfig, n: usize) -> Result<Self> {
        if n == 0 || n > 1_000_000 {
            return Err(Error::invalid("num_envs", n as f64, "must be an integer in [1, 1000000]"));
        }
        let m = EnvModel::new(cfg)?;
        let values = n.next_multiple_of(16) as f64 * (3 * m.n + m.history_len()) as f64;
        if values > BATCH_VALUES_MAX {
            return Err(Error::invalid(
                "num_envs",
                n as f64,
                format!(
                    "{n} environments of {} DOFs need {:.1} GB of state (at most {:.1} GB): use fewer environments or elements",
                    m.n,
                    values * 8.0 / 1e9,
                    BATCH_VALUES_MAX * 8.0 / 1e9
                ),
            ));
        }
        Ok(match n {
            1 => {
                let b = vec![EnvBlock::<1>::try_new(&m)?];
                EnvBatch::One(m, b)
            }
            2..=32 => {
                let b = (0..n.div_ceil(8)).map(|_| EnvBlock::<8>::try_new(&m)).collect::<Result<_>>()?;
                EnvBatch::Wide8(m, b)
            }
            _ => {
                let b = (0..n.div_ceil(16)).map(|_| EnvBlock::<16>::try_new(&m)).collect::<Result<_>>()?;
                EnvBatch::Wide16(m, b)
            }
        })
    }

    pub fn model(&self) -> &EnvModel {
        match self {
            EnvBatch::One(m, _) | EnvBatch::Wide8(m, _) | EnvBatch::Wide16(m, _) => m,
        }
    }

    fn capacity(&self) -> usize {
        match self {
            EnvBatch::One(_, _) => 1,
            EnvBatch::Wide8(_, b) => b.len() * 8,
            EnvBatch::Wide16(_, b) => b.len() * 16,
        }
    }

    /// FE steps × DOFs of one control interval of the whole batch (a measure of its work).
    pub fn interval_work(&self) -> f64 {
        let m = self.model();
        self.capacity() as f64 * m.steps_per_interval as f64 * m.n as f64
    }

    /// FE steps × DOFs of one environment's warm-up.
    pub fn warmup_work(&self) -> f64 {
        let m = self.model();
        m.warmup_intervals.max(1) as f64 * m.steps_per_interval as f64 * m.n as f64
    }

    /// Reset environments `idx[j]` with `specs[j]` (warm-ups in parallel).
    /// Returns the last warm-up interval of each, for its first observation.
    pub fn reset(&mut self, idx: &[usize], specs: &[ResetSpec]) -> Result<Vec<IntervalOut>> {
        self.reset_with(idx, specs, &NEVER)
    }

    /// [`EnvBatch::reset`] that stops with [`Error::Cancelled`] soon after
    /// `cancel` is set (then the environments `idx` must be reset again).
    pub fn reset_with(&mut self, idx: &[usize], specs: &[ResetSpec], cancel: &AtomicBool) -> Result<Vec<IntervalOut>> {
        use rayon::prelude::*;
        let cap = self.capacity();
        if let Some(&i) = idx.iter().find(|&&i| i >= cap) {
            return Err(Error::invalid("env index", i as f64, format!("must be < {cap}")));
        }
        if idx.len() != specs.len() {
            return Err(Error::invalid("specs", specs.len() as f64, format!("must be one per index ({})", idx.len())));
        }
        let m = self.model();
        let warm: Vec<(EnvBlock<1>, IntervalOut)> = if idx.len() > 1 {
            specs.par_iter().map(|r| warm_up_with(m, r, cancel)).collect::<Result<Vec<_>>>()?
        } else {
            specs.iter().map(|r| warm_up_with(m, r, cancel)).collect::<Result<Vec<_>>>()?
        };
        let mut outs = Vec::with_capacity(idx.len());
        for (&i, (b1, last)) in idx.iter().zip(warm) {
            match self {
                EnvBatch::One(_, b) => b[0] = b1,
                EnvBatch::Wide8(_, b) => b[i / 8].copy_lane_from(i % 8, &b1, 0),
                EnvBatch::Wide16(_, b) => b[i / 16].copy_lane_from(i % 16, &b1, 0),
            }
            outs.push(last);
        }
        Ok(outs)
    }

    /// One control interval of the first `actions.len()` environments (actions
    /// already clipped to [−1, 1]), in parallel over blocks.
    pub fn step(&mut self, actions: &[[f64; 2]], out: &mut [IntervalOut]) -> Result<()> {
        self.step_with(actions, out, &NEVER)
    }

    /// [`EnvBatch::step`] that stops with [`Error::Cancelled`] when `cancel` is
    /// set before a block starts (then every environment must be reset).
    pub fn step_with(&mut self, actions: &[[f64; 2]], out: &mut [IntervalOut], cancel: &AtomicBool) -> Result<()> {
        match self {
            EnvBatch::One(m, b) => {
                let blk = &mut b[0];
                out[0] = m.simd.run(
                    #[inline(always)]
                    || blk.interval(m, &[actions[0]]),
                )[0];
                if !b[0].healthy(0, &out[0]) {
                    return Err(unhealthy(0));
                }
                Ok(())
            }
            EnvBatch::Wide8(m, b) => step_blocks(m, b, actions, out, cancel),
            EnvBatch::Wide16(m, b) => step_blocks(m, b, actions, out, cancel),
        }
    }

    pub fn observe(&self, i: usize, o: &IntervalOut, obs: &mut [f32]) {
        match self {
            EnvBatch::One(m, b) => b[0].observe(m, 0, o, obs),
            EnvBatch::Wide8(m, b) => b[i / 8].observe(m, i % 8, o, obs),
            EnvBatch::Wide16(m, b) => b[i / 16].observe(m, i % 16, o, obs),
        }
    }

    /// The friction and cutting-torque factor environment `i` drills with now.
    pub fn formation(&self, i: usize) -> (Friction, f64) {
        match self {
            EnvBatch::One(_, b) => (b[0].fr[0], b[0].cut_scale[0]),
            EnvBatch::Wide8(_, b) => (b[i / 8].fr[i % 8], b[i / 8].cut_scale[i % 8]),
            EnvBatch::Wide16(_, b) => (b[i / 16].fr[i % 16], b[i / 16].cut_scale[i % 16]),
        }
    }

    pub fn episode(&self, i: usize) -> EpisodeOut {
        match self {
            EnvBatch::One(m, b) => b[0].episode(m, 0),
            EnvBatch::Wide8(m, b) => b[i / 8].episode(m, i % 8),
            EnvBatch::Wide16(m, b) => b[i / 16].episode(m, i % 16),
        }
    }
}
