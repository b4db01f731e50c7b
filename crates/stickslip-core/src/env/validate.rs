//! The checks of the configuration, one function per part: each part checks its
//! own fields (the drive's gains and tuning parameters from [`DRIVE_MODE_TABLE`]),
//! and [`EnvConfig::validate`] calls them in an order where what a check relies on
//! (the time step, the control interval) has been checked before it.

use crate::bounds::range;
pub use crate::bounds::FieldBound;
use crate::model::{bounds as model, Frame, StringModel};
use crate::{check, Error, Result};

use super::action::{scheduled_gain, ActionInterface};
use super::config::{limits::*, EnvConfig, RateOfPenetration, ResetSpec, RewardWeights, TopDrive};
use super::drive::DRIVE_MODE_TABLE;
use super::sensors::bounds as sensors;
use crate::axial::bounds as axial;
use crate::bitrock::bounds as bit;
use crate::rgd::bounds as drag;

/// `x` as a whole number of `unit`s (within 1e-6 relative).
fn whole(field: &str, x: f64, unit: f64, unit_name: &str) -> Result<usize> {
    let r = x / unit;
    let k = r.round();
    if (r - k).abs() > 1e-6 * r.abs().max(1.0) {
        return Err(Error::invalid(field, x, format!("must be a whole multiple of {unit_name} = {unit} s")));
    }
    Ok(k as usize)
}

/// `hi > lo`, else an error on `hi_name`.
fn above(hi_name: &str, hi: f64, lo_name: &str, lo: f64) -> Result<()> {
    if hi <= lo {
        return Err(Error::invalid(hi_name, hi, format!("must be > {lo_name} = {lo}")));
    }
    Ok(())
}

mod b {
    use super::super::config::limits::*;
    use super::FieldBound as F;
    use crate::bitrock::{GAMMA_MAX_S_PER_RAD, MU_MAX};
    use crate::model::{MAX_LENGTH_M, MIN_LENGTH_M};

    const fn env(field: &'static str, lo: f64, hi: f64, unit: &'static str) -> F {
        F::new("EnvConfig", field, lo, hi, unit)
    }

    pub const TORQUE_LIMIT: F = F::new("TopDrive", "torque_limit_nm", TORQUE_LIMIT_NM.0, TORQUE_LIMIT_NM.1, "N*m");
    pub const BIT_DIAMETER: F = F::new("RateOfPenetration", "bit_diameter_m", 0.01, 5.0, "m");
    pub const DEPTH_OF_CUT: F = F::new("RateOfPenetration", "depth_of_cut_ref_m", 0.0, DEPTH_OF_CUT_MAX_M, "m");
    pub const WOB_THRESHOLD: F = F::new("RateOfPenetration", "wob_threshold_n", 0.0, WOB_MAX_N, "N");
    pub const WOB_REF: F =
        F::new("RateOfPenetration", "wob_ref_n", 0.0, WOB_MAX_N, "N").open_low().also("> wob_threshold_n");
    pub const REWARD: [F; 5] = {
        let w = REWARD_WEIGHT_MAX;
        [
            F::new("RewardWeights", "rop", -w, w, "-"),
            F::new("RewardWeights", "oscillation", -w, w, "-"),
            F::new("RewardWeights", "stick", -w, w, "-"),
            F::new("RewardWeights", "action_change", -w, w, "-"),
            F::new("RewardWeights", "severity", -w, w, "-"),
        ]
    };
    pub const SEVERITY_WINDOW: F = F::new("RewardWeights", "severity_window_s", 0.0, SEVERITY_WINDOW_MAX_S, "s")
        .open_low()
        .also("rounded to whole control intervals, at least one");
    pub const WOB_TIME_CONSTANT: F = env("wob_time_constant_s", 0.0, FILTER_S.1, "s");
    pub const WOB_MIN: F = env("wob_min_n", 0.0, WOB_MAX_N, "N");
    pub const WOB_MAX: F = env("wob_max_n", 0.0, WOB_MAX_N, "N").open_low().also("> wob_min_n");
    pub const CONTROL_INTERVAL: F = env("control_interval_s", 0.0, CONTROL_INTERVAL_MAX_S, "s")
        .open_low()
        .also("a whole number of dt_s (1 to 1000000 steps)");
    pub const SPEED_MIN: F = env("speed_min_rad_s", 0.0, SPEED_MAX_RAD_S, "rad/s");
    pub const SPEED_MAX: F = env("speed_max_rad_s", 0.0, SPEED_MAX_RAD_S, "rad/s").open_low().also("> speed_min_rad_s");
    pub const NOISE_CORRELATION: F =
        env("noise_correlation_s", 0.0, FILTER_S.1, "s").also("0 (white noise) or at least dt_s");
    pub const DOWNHOLE_DELAY: F =
        env("downhole_delay_s", 0.0, DOWNHOLE_MAX_S, "s").also("a whole number of control_interval_s");
    pub const DOWNHOLE_PERIOD: F =
        env("downhole_period_s", 0.0, DOWNHOLE_MAX_S, "s").open_low().also("a whole number of control_interval_s");
    pub const WARMUP: F = env("warmup_s", 0.0, WARMUP_MAX_S, "s").also("a whole number of control_interval_s");
    pub const EPISODE: F =
        env("episode_s", 0.0, EPISODE_MAX_S, "s").open_low().also("a whole number of control_interval_s");
    pub const METRICS_START: F =
        env("metrics_start_s", 0.0, f64::INFINITY, "s").also("< episode_s, a whole number of control_interval_s");
    pub const WARMUP_SPEED_ACTION: F = env("warmup_speed_action", -1.0, 1.0, "-").pair();
    pub const WARMUP_WOB_ACTION: F = env("warmup_wob_action", -1.0, 1.0, "-").pair();
    pub const SMOOTH_SPEED_ACTION: F = env("smooth_speed_action", -1.0, 1.0, "-").pair();
    pub const SMOOTH_WOB_ACTION: F = env("smooth_wob_action", -1.0, 1.0, "-").pair();
    pub const START_SMOOTH: F = env("start_smooth_probability", 0.0, 1.0, "-");
    pub const START_REST: F = env("start_rest_probability", 0.0, 1.0, "-").also("<= 1 - start_smooth_probability");
    pub const MU_STATIC: F = env("mu_static_range", 0.0, MU_MAX, "-").pair();
    pub const MU_KINETIC_RATIO: F = env("mu_kinetic_ratio_range", 0.0, 1.0, "-").pair();
    pub const GAMMA: F = env("gamma_range", 0.0, GAMMA_MAX_S_PER_RAD, "s/rad").pair();
    pub const FORMATION_MU_STATIC: F = env("formation_mu_static_range", 0.0, MU_MAX, "-").pair();
    pub const FORMATION_MU_KINETIC_RATIO: F = env("formation_mu_kinetic_ratio_range", 0.0, 1.0, "-").pair();
    pub const FORMATION_GAMMA: F = env("formation_gamma_range", 0.0, GAMMA_MAX_S_PER_RAD, "s/rad").pair();
    pub const FORMATION_CUTTING_SCALE: F = env("formation_cutting_scale_range", 0.0, CUTTING_SCALE_MAX, "-").pair();
    pub const FORMATION_RATE: F = env("formation_change_rate_per_s", 0.0, FORMATION_RATE_MAX_PER_S, "1/s");
    pub const PIPE_LENGTH: F = env("pipe_length_range_m", MIN_LENGTH_M, MAX_LENGTH_M, "m")
        .pair()
        .also("or (0, 0) for a fixed string; every length it can draw stable with dt_s");
    pub const PIPE_LENGTH_BUCKETS: F = env("pipe_length_buckets", 2.0, PIPE_LENGTH_BUCKETS_MAX as f64, "-")
        .also("or 0 (a length from the whole range); 0 when pipe_length_range_m is (0, 0)");
    pub const SENSOR_NOISE_SCALE: F = env("sensor_noise_scale_range", 0.0, SENSOR_NOISE_SCALE_MAX, "-")
        .pair()
        .also("each level times the factor within its own range");
    pub const SPEED_NOISE: F = env("surface_speed_noise_rad_s", 0.0, SPEED_MAX_RAD_S, "rad/s");
    pub const TORQUE_NOISE: F = env("surface_torque_noise_nm", 0.0, TORQUE_LIMIT_NM.1, "N*m");
    pub const WOB_NOISE: F = env("wob_noise_n", 0.0, WOB_MAX_N, "N");
    pub const DOWNHOLE_NOISE: F = env("downhole_noise_rad_s", 0.0, SPEED_MAX_RAD_S, "rad/s");
    pub const GAIN_ACTION_RANGE: F = env("gain_action_range", 0.0, GAIN_MAX, "-")
        .pair()
        .also("within the scheduled gain's range (DRIVE_MODE_TABLE)");
    pub const RESIDUAL_SPEED_SET: F = env("residual_speed_set_rad_s", 0.0, SPEED_MAX_RAD_S, "rad/s");
    pub const RESIDUAL_WOB_SET: F = env("residual_wob_set_n", 0.0, WOB_MAX_N, "N");
    pub const RESIDUAL_SPEED_BOUND: F = env("residual_speed_bound_rad_s", 0.0, SPEED_MAX_RAD_S, "rad/s")
        .also("residual_speed_set_rad_s ± it within [0, 100] rad/s");
    pub const RESIDUAL_WOB_BOUND: F =
        env("residual_wob_bound_n", 0.0, WOB_MAX_N, "N").also("residual_wob_set_n ± it within [0, 1e7] N");
    /// `bit.wob_n` in the earth frame (narrower than [`BitRock`](crate::BitRock)'s own row).
    pub const REFERENCE_WOB: F =
        env("bit.wob_n", REFERENCE_WOB_MIN_N, WOB_MAX_N, "N").also("the reference WOB W_0 the bit torque is scaled by");
    pub const OBSERVATION_HISTORY: F =
        env("observation_history", 1.0, OBSERVATION_HISTORY_MAX as f64, "-").also("an integer (control intervals)");
}

/// The ranges of one episode's start (`stickslip.env.Reset`, read by attribute) and of its
/// formation changes (`FormationChange`), which [`ResetSpec::validate`] checks with.
pub mod reset_bounds {
    use super::super::config::limits::*;
    use super::FieldBound as F;

    const fn r(field: &'static str, lo: f64, hi: f64, unit: &'static str) -> F {
        F::new("Reset", field, lo, hi, unit)
    }
    pub const WARM_ACTION: F =
        r("warm_action", -1.0, 1.0, "-").also("two values (speed, WOB action), each in the range");
    pub const CUTTING_SCALE: F = r("cutting_scale", 0.0, CUTTING_SCALE_MAX, "-");
    pub const SENSOR_NOISE_SCALE: F = r("sensor_noise_scale", 0.0, SENSOR_NOISE_SCALE_MAX, "-");
    pub const FORMATIONS: F =
        r("formations", 0.0, FORMATION_CHANGES_MAX as f64, "-").also("the number of changes; in time order");
    pub const WARMUP_INTERVALS: F = r("warmup_intervals", 0.0, 1.0e9, "-")
        .also("an integer, or None for the config's warmup_s; times control_interval_s at most 10000 s");
    pub const FORMATION_CUTTING_SCALE: F = CUTTING_SCALE.of("FormationChange");
}

/// Every range the checks apply from a constant: [`EnvConfig::validate`]'s and its parts', and the
/// paper frame's ([`crate::Params`], [`crate::DrillString`], [`crate::Section`], [`crate::BitRock`],
/// [`crate::rgd::DragBit`], [`crate::axial::AxialString`], [`crate::axial::Hook`]); the drive
/// gains' are in [`DRIVE_MODE_TABLE`]; [`super::Sensors`]', an episode's start's
/// ([`reset_bounds`]) and the keyword options of `simulate` and `monte_carlo`
/// ([`crate::sim::bounds`], [`crate::montecarlo::N_SAMPLES`]), the density grid's bin counts
/// included ([`crate::montecarlo::PDF_BINS`], class `PdfGrid`). One row per class and field.
pub const FIELD_BOUNDS: [FieldBound; 124] = [
    model::ALPHA[1],
    model::BETA[1],
    model::DT[1],
    model::TOP_INERTIA,
    b::TORQUE_LIMIT,
    b::BIT_DIAMETER,
    b::DEPTH_OF_CUT,
    b::WOB_THRESHOLD,
    b::WOB_REF,
    b::REWARD[0],
    b::REWARD[1],
    b::REWARD[2],
    b::REWARD[3],
    b::REWARD[4],
    b::SEVERITY_WINDOW,
    b::WOB_TIME_CONSTANT,
    b::WOB_MIN,
    b::WOB_MAX,
    b::CONTROL_INTERVAL,
    b::SPEED_MIN,
    b::SPEED_MAX,
    b::NOISE_CORRELATION,
    b::DOWNHOLE_DELAY,
    b::DOWNHOLE_PERIOD,
    b::WARMUP,
    b::EPISODE,
    b::METRICS_START,
    b::WARMUP_SPEED_ACTION,
    b::WARMUP_WOB_ACTION,
    b::SMOOTH_SPEED_ACTION,
    b::SMOOTH_WOB_ACTION,
    b::START_SMOOTH,
    b::START_REST,
    b::MU_STATIC,
    b::MU_KINETIC_RATIO,
    b::GAMMA,
    b::FORMATION_MU_STATIC,
    b::FORMATION_MU_KINETIC_RATIO,
    b::FORMATION_GAMMA,
    b::FORMATION_CUTTING_SCALE,
    b::FORMATION_RATE,
    b::PIPE_LENGTH,
    b::PIPE_LENGTH_BUCKETS,
    b::SENSOR_NOISE_SCALE,
    b::SPEED_NOISE,
    b::TORQUE_NOISE,
    b::WOB_NOISE,
    b::DOWNHOLE_NOISE,
    b::OBSERVATION_HISTORY,
    b::GAIN_ACTION_RANGE,
    b::RESIDUAL_SPEED_SET,
    b::RESIDUAL_WOB_SET,
    b::RESIDUAL_SPEED_BOUND,
    b::RESIDUAL_WOB_BOUND,
    b::REFERENCE_WOB,
    sensors::SURFACE[0][0],
    sensors::SURFACE[0][1],
    sensors::SURFACE[0][2],
    sensors::SURFACE[0][3],
    sensors::SURFACE[1][0],
    sensors::SURFACE[1][1],
    sensors::SURFACE[1][2],
    sensors::SURFACE[1][3],
    sensors::SURFACE[2][0],
    sensors::SURFACE[2][1],
    sensors::SURFACE[2][2],
    sensors::SURFACE[2][3],
    sensors::DOWNHOLE_NOISE,
    sensors::DOWNHOLE_QUANTUM,
    reset_bounds::WARM_ACTION,
    reset_bounds::CUTTING_SCALE,
    reset_bounds::SENSOR_NOISE_SCALE,
    reset_bounds::FORMATIONS,
    reset_bounds::WARMUP_INTERVALS,
    reset_bounds::FORMATION_CUTTING_SCALE,
    bit::CUTTING_TORQUE,
    bit::CUTTING_RIPPLE,
    bit::N_CUTTERS,
    bit::WOB,
    bit::BIT_RADIUS,
    bit::MU_STATIC,
    bit::MU_SB,
    bit::MU_CB,
    bit::GAMMA,
    bit::STICK_BAND,
    bit::NOISE_INTENSITY,
    model::LENGTH,
    model::OUTER_DIAMETER,
    model::INNER_DIAMETER,
    model::DENSITY,
    model::SHEAR_MODULUS,
    model::N_ELEMENTS,
    model::SECTIONS,
    model::TIP_INERTIA,
    crate::sim::bounds::ROCK_SPEED,
    model::ALPHA[0],
    model::BETA[0],
    model::DT[0],
    crate::sim::bounds::DURATION,
    drag::N_BLADES,
    drag::REAL[0],
    drag::REAL[1],
    drag::REAL[2],
    drag::REAL[3],
    drag::REAL[4],
    drag::REAL[5],
    drag::REAL[6],
    drag::HISTORY_POINTS,
    axial::AXIAL[0],
    axial::AXIAL[1],
    axial::AXIAL[2],
    axial::AXIAL[3],
    axial::AXIAL[4],
    axial::HOOK_SPEED,
    axial::HOOK_LOAD,
    crate::sim::bounds::RECORD_EVERY[0],
    crate::sim::bounds::MIN_PHASE[0],
    crate::sim::bounds::PAPER_STICK_BAND[0],
    crate::montecarlo::N_SAMPLES,
    crate::sim::bounds::RECORD_EVERY[1],
    crate::sim::bounds::MIN_PHASE[1],
    crate::sim::bounds::PAPER_STICK_BAND[1],
    crate::montecarlo::PDF_BINS[0],
    crate::montecarlo::PDF_BINS[1],
];

/// The row of the field an error names `path` (`observation_history`, `drive.torque_limit_nm`, a
/// section's `string.sections[0].n_elements`, ...), if it has one: what a value the type itself
/// refuses (a negative count) is told.
pub fn field_bound(path: &str) -> Option<FieldBound> {
    let (head, field) = path.rsplit_once('.').unwrap_or(("", path));
    let in_section = head.rsplit('.').next().is_some_and(|last| last.starts_with("sections[") && last.ends_with(']'));
    FIELD_BOUNDS.iter().copied().find(|b| {
        if in_section {
            b.class == "Section" && b.field == field
        } else {
            b.path() == path
        }
    })
}

impl TopDrive {
    /// The torque limit, and every drive mode's gains and tuning parameters against the
    /// ranges of [`DRIVE_MODE_TABLE`] (the inertia is checked with the string's stability).
    pub fn validate(&self) -> Result<()> {
        b::TORQUE_LIMIT.check(self.torque_limit_nm)?;
        for spec in &DRIVE_MODE_TABLE {
            for p in spec.gains.iter().chain(spec.tuning) {
                check::within(&format!("drive.{}", p.field), (p.read)(self), p.range.0, p.range.1, p.unit)?;
            }
        }
        Ok(())
    }
}

impl RateOfPenetration {
    pub fn validate(&self) -> Result<()> {
        b::BIT_DIAMETER.check(self.bit_diameter_m)?;
        b::DEPTH_OF_CUT.check(self.depth_of_cut_ref_m)?;
        b::WOB_THRESHOLD.check(self.wob_threshold_n)?;
        b::WOB_REF.check(self.wob_ref_n)?;
        above("rop.wob_ref_n", self.wob_ref_n, "rop.wob_threshold_n", self.wob_threshold_n)
    }
}

impl RewardWeights {
    pub fn validate(&self) -> Result<()> {
        for (bound, w) in
            b::REWARD.iter().zip([self.rop, self.oscillation, self.stick, self.action_change, self.severity])
        {
            bound.check(w)?;
        }
        b::SEVERITY_WINDOW.check(self.severity_window_s)
    }
}

impl EnvConfig {
    /// Checks every field, the time step against the stability limit of the
    /// free string with its top drive, and the interval arithmetic.
    pub fn validate(&self) -> Result<()> {
        self.validate_string_and_bit()?;
        self.drive.validate()?;
        self.validate_wob()?;
        self.rop.validate()?;
        self.validate_control()?;
        self.validate_action_interface()?;
        self.validate_friction_noise()?;
        self.validate_downhole()?;
        self.validate_observation_history()?;
        self.reward.validate()?;
        self.validate_episode()?;
        self.validate_starts()?;
        self.validate_friction_draw()?;
        self.validate_formations()?;
        self.validate_pipe_length()?;
        self.validate_sensor_noise()?;
        self.validate_bit_model()?;
        self.sensors.validate_with(self)
    }

    /// The bit-rock law, and the string with its damping and time step in the earth frame.
    fn validate_string_and_bit(&self) -> Result<()> {
        self.bit.validate()?;
        StringModel::validate(
            &self.string,
            self.alpha_per_s,
            self.beta_s,
            self.dt_s,
            Frame::FreeTop { inertia_kg_m2: self.drive.inertia_kg_m2 },
        )
    }

    /// The WOB lag, the WOB command range and the reference WOB the bit torque is scaled by.
    fn validate_wob(&self) -> Result<()> {
        b::WOB_TIME_CONSTANT.check(self.wob_time_constant_s)?;
        b::WOB_MIN.check(self.wob_min_n)?;
        b::WOB_MAX.check(self.wob_max_n)?;
        above("wob_max_n", self.wob_max_n, "wob_min_n", self.wob_min_n)?;
        b::REFERENCE_WOB.check(self.bit.wob_n)
    }

    /// The control interval (a whole number of time steps) and the speed command range.
    fn validate_control(&self) -> Result<()> {
        b::CONTROL_INTERVAL.check(self.control_interval_s)?;
        let m = whole("control_interval_s", self.control_interval_s, self.dt_s, "dt_s")?;
        if m == 0 || m > STEPS_PER_INTERVAL_MAX {
            return Err(Error::invalid(
                "control_interval_s",
                self.control_interval_s,
                format!("must be 1 to {STEPS_PER_INTERVAL_MAX} time steps of dt_s = {} s", self.dt_s),
            ));
        }
        b::SPEED_MIN.check(self.speed_min_rad_s)?;
        b::SPEED_MAX.check(self.speed_max_rad_s)?;
        above("speed_max_rad_s", self.speed_max_rad_s, "speed_min_rad_s", self.speed_min_rad_s)
    }

    /// The action interface's ranges (checked whatever the interface, so that a configuration
    /// stays valid when only its interface changes), and that `gains` has a gain to schedule.
    fn validate_action_interface(&self) -> Result<()> {
        let gain = scheduled_gain(self.drive.mode);
        if self.action_interface == ActionInterface::Gains && gain.is_none() {
            return Err(Error::invalid(
                "action_interface",
                f64::NAN,
                format!(
                    "\"gains\" schedules the drive's own gain, and drive.mode = {:?} has none (its K_p and K_i are \
                     the inner loop of every feedback mode): use drive.mode \"soft_speed\", \"z_torque\" or \
                     \"torque_feedback\", or action_interface \"set_point\" or \"residual\"",
                    self.drive.mode.name()
                ),
            ));
        }
        b::GAIN_ACTION_RANGE.check_pair(self.gain_action_range)?;
        if let Some(p) = gain {
            range("gain_action_range", self.gain_action_range, p.range.0, p.range.1)?;
        }
        b::RESIDUAL_SPEED_SET.check(self.residual_speed_set_rad_s)?;
        b::RESIDUAL_WOB_SET.check(self.residual_wob_set_n)?;
        b::RESIDUAL_SPEED_BOUND.check(self.residual_speed_bound_rad_s)?;
        b::RESIDUAL_WOB_BOUND.check(self.residual_wob_bound_n)?;
        let (w, wob) = (self.residual_speed_set_rad_s, self.residual_wob_set_n);
        let speed_hi = w.min(SPEED_MAX_RAD_S - w);
        check::within(
            "residual_speed_bound_rad_s",
            self.residual_speed_bound_rad_s,
            0.0,
            speed_hi,
            &format!("rad/s: the set-point residual_speed_set_rad_s = {w} ± it must stay in [0, {SPEED_MAX_RAD_S}]"),
        )?;
        let wob_hi = wob.min(WOB_MAX_N - wob);
        check::within(
            "residual_wob_bound_n",
            self.residual_wob_bound_n,
            0.0,
            wob_hi,
            &format!("N: the command residual_wob_set_n = {wob} ± it must stay in [0, {WOB_MAX_N}]"),
        )
    }

    /// White (0) or coloured friction noise (a correlation time of at least one time step).
    fn validate_friction_noise(&self) -> Result<()> {
        if self.noise_correlation_s != 0.0 {
            let at_least_dt =
                FieldBound { lo: self.dt_s, unit: "s: 0 for white noise, else at least dt_s", ..b::NOISE_CORRELATION };
            at_least_dt.check(self.noise_correlation_s)?;
        }
        Ok(())
    }

    /// The downhole channel's delay and period, whole numbers of control intervals.
    fn validate_downhole(&self) -> Result<()> {
        let iv = self.control_interval_s;
        b::DOWNHOLE_DELAY.check(self.downhole_delay_s)?;
        whole("downhole_delay_s", self.downhole_delay_s, iv, "control_interval_s")?;
        b::DOWNHOLE_PERIOD.check(self.downhole_period_s)?;
        let p = whole("downhole_period_s", self.downhole_period_s, iv, "control_interval_s")?;
        if p == 0 {
            return Err(Error::invalid(
                "downhole_period_s",
                self.downhole_period_s,
                "must be at least one control interval",
            ));
        }
        Ok(())
    }

    /// The observation history: a whole number of intervals in [1, OBSERVATION_HISTORY_MAX].
    fn validate_observation_history(&self) -> Result<()> {
        b::OBSERVATION_HISTORY.check_count("observation_history", self.observation_history)
    }

    /// Warm-up, episode and metrics start, whole numbers of control intervals.
    fn validate_episode(&self) -> Result<()> {
        let iv = self.control_interval_s;
        b::WARMUP.check(self.warmup_s)?;
        whole("warmup_s", self.warmup_s, iv, "control_interval_s")?;
        b::EPISODE.check(self.episode_s)?;
        let ep = whole("episode_s", self.episode_s, iv, "control_interval_s")?;
        if ep == 0 {
            return Err(Error::invalid("episode_s", self.episode_s, "must be at least one control interval"));
        }
        b::METRICS_START.check(self.metrics_start_s)?;
        if self.metrics_start_s >= self.episode_s {
            return Err(Error::invalid(
                "metrics_start_s",
                self.metrics_start_s,
                format!("must be in [0, episode_s = {}) s", self.episode_s),
            ));
        }
        whole("metrics_start_s", self.metrics_start_s, iv, "control_interval_s")?;
        Ok(())
    }

    /// The start kinds: their action ranges and probabilities.
    fn validate_starts(&self) -> Result<()> {
        b::WARMUP_SPEED_ACTION.check_pair(self.warmup_speed_action)?;
        b::WARMUP_WOB_ACTION.check_pair(self.warmup_wob_action)?;
        b::SMOOTH_SPEED_ACTION.check_pair(self.smooth_speed_action)?;
        b::SMOOTH_WOB_ACTION.check_pair(self.smooth_wob_action)?;
        b::START_SMOOTH.check(self.start_smooth_probability)?;
        b::START_REST.check(self.start_rest_probability)?;
        check::within(
            "start_rest_probability",
            self.start_rest_probability,
            0.0,
            1.0 - self.start_smooth_probability,
            "- (with start_smooth_probability at most 1)",
        )
    }

    /// The per-episode friction ranges (domain randomisation).
    fn validate_friction_draw(&self) -> Result<()> {
        b::MU_STATIC.check_pair(self.mu_static_range)?;
        b::MU_KINETIC_RATIO.check_pair(self.mu_kinetic_ratio_range)?;
        b::GAMMA.check_pair(self.gamma_range)
    }

    /// Formation changes: their rate and the ranges a new formation is drawn from.
    fn validate_formations(&self) -> Result<()> {
        b::FORMATION_MU_STATIC.check_pair(self.formation_mu_static_range)?;
        b::FORMATION_MU_KINETIC_RATIO.check_pair(self.formation_mu_kinetic_ratio_range)?;
        b::FORMATION_GAMMA.check_pair(self.formation_gamma_range)?;
        b::FORMATION_CUTTING_SCALE.check_pair(self.formation_cutting_scale_range)?;
        b::FORMATION_RATE.check(self.formation_change_rate_per_s)
    }

    /// The per-episode pipe length range ((0, 0): a fixed string), within the element limit.
    fn validate_pipe_length(&self) -> Result<()> {
        let (p0, p1) = self.pipe_length_range_m;
        let k = self.pipe_length_buckets;
        if k != 0 {
            let bk = b::PIPE_LENGTH_BUCKETS;
            check::within(bk.field, k as f64, bk.lo, bk.hi, "- (or 0: a length drawn from the whole range)")?;
        }
        if (p0, p1) == (0.0, 0.0) {
            if k != 0 {
                return Err(Error::invalid(
                    "pipe_length_buckets",
                    k as f64,
                    "must be 0 when pipe_length_range_m is (0, 0) (a fixed string)",
                ));
            }
            return Ok(());
        }
        use crate::model::MAX_ELEMENTS;
        let bp = b::PIPE_LENGTH;
        check::within("pipe_length_range_m[0]", p0, bp.lo, bp.hi, "m (or (0, 0) for a fixed string)")?;
        check::within("pipe_length_range_m[1]", p1, p0, bp.hi, &format!("m, and >= pipe_length_range_m[0] = {p0}"))?;
        let s0 = &self.string.sections[0];
        let el = s0.length_m / s0.n_elements as f64;
        let most = (p1 / el).round() + (self.string.n_elements() - s0.n_elements) as f64;
        if most > MAX_ELEMENTS as f64 {
            return Err(Error::invalid(
                "pipe_length_range_m[1]",
                p1,
                format!("{most} elements (of {el} m) are more than {MAX_ELEMENTS}"),
            ));
        }
        // what an episode can draw must be stable with dt_s: the pipe keeps its element length
        // (n = max(1, round-half-even(L / el)) elements, as `stickslip.env.episode_config` builds
        // it). For each element count n the range can give, its shortest elements are those of the
        // shortest pipe with n elements: p0 for the first count, else (n - 1/2) el (the infimum, a
        // conservative bound); those strings are checked, at most the first and last 256 counts
        // (beyond, the elements are within 0.2 % of el, the fixed string's, which is checked).
        let n_of = |l: f64| ((l / el).round_ties_even() as usize).max(1);
        let (n0, n1) = (n_of(p0), n_of(p1));
        let counts: Vec<usize> =
            if n1 - n0 < 512 { (n0..=n1).collect() } else { (n0..n0 + 256).chain(n1 - 255..=n1).collect() };
        let draws = counts.into_iter().map(|n| (if n == n0 { p0 } else { (n as f64 - 0.5) * el }, n));
        for (length, n) in draws {
            let mut string = self.string.clone();
            string.sections[0].length_m = length;
            string.sections[0].n_elements = n;
            let frame = Frame::FreeTop { inertia_kg_m2: self.drive.inertia_kg_m2 };
            StringModel::validate(&string, self.alpha_per_s, self.beta_s, self.dt_s, frame).map_err(|e| {
                Error::invalid(
                    "pipe_length_range_m",
                    length,
                    format!(
                        "an episode of this range can draw a first section of {length} m in {n} elements ({} m \
                         each), which fails: {e}; narrow the range or lower dt_s",
                        length / n as f64
                    ),
                )
            })?;
        }
        Ok(())
    }

    /// The sensor-noise levels and the range of their per-episode factor.
    fn validate_sensor_noise(&self) -> Result<()> {
        let (n0, n1) = self.sensor_noise_scale_range;
        b::SENSOR_NOISE_SCALE.check_pair((n0, n1))?;
        let levels = [
            (b::SPEED_NOISE, self.surface_speed_noise_rad_s),
            (b::TORQUE_NOISE, self.surface_torque_noise_nm),
            (b::WOB_NOISE, self.wob_noise_n),
            (b::DOWNHOLE_NOISE, self.downhole_noise_rad_s),
        ];
        for (bound, level) in levels {
            bound.check(level)?;
            let (name, max, unit) = (bound.field, bound.hi, bound.unit);
            // an episode's level is level * its factor, at most the top of the range
            if level * n1 > max {
                return Err(Error::invalid(
                    "sensor_noise_scale_range[1]",
                    n1,
                    format!(
                        "an episode's {name} = {level} * factor must be <= {max} {unit}: the factor at most {}",
                        max / level
                    ),
                ));
            }
        }
        Ok(())
    }
}

impl ResetSpec {
    /// Checks the start against `m`'s limits: the friction, the warm action, the cutting-torque
    /// factors, the formation changes (at most [`FORMATION_CHANGES_MAX`], in time order) and
    /// the warm-up length (`warmup_intervals` of `control_interval_s`).
    pub fn validate(&self, default_warmup_intervals: usize, control_interval_s: f64) -> Result<()> {
        self.friction.validate_with("friction.")?;
        use reset_bounds as r;
        for a in self.warm_action {
            r::WARM_ACTION.check(a)?;
        }
        r::CUTTING_SCALE.check(self.cutting_scale)?;
        r::SENSOR_NOISE_SCALE.check(self.sensor_noise_scale)?;
        r::FORMATIONS.check_count("formations", self.formations.len())?;
        for (i, (at, fr, cut)) in self.formations.iter().enumerate() {
            fr.validate_with(&format!("formations[{i}]."))?;
            r::FORMATION_CUTTING_SCALE.check_named(&format!("formations[{i}].cutting_scale"), *cut)?;
            if i > 0 && *at < self.formations[i - 1].0 {
                return Err(Error::invalid(
                    &format!("formations[{i}].interval"),
                    *at as f64,
                    "the changes must be in time order",
                ));
            }
        }
        if let Some(n) = self.warmup_intervals {
            r::WARMUP_INTERVALS.check_count("warmup_intervals", n)?;
        }
        let n_warm = self.warmup_intervals.unwrap_or(default_warmup_intervals);
        if n_warm as f64 * control_interval_s > WARMUP_MAX_S + 1e-9 {
            return Err(Error::invalid(
                "warmup_intervals",
                n_warm as f64,
                format!("the warm-up must be at most {WARMUP_MAX_S} s"),
            ));
        }
        Ok(())
    }
}
