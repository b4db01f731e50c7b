//! The checks of the configuration, one function per part: each part checks its
//! own fields (the drive's gains and tuning parameters from [`DRIVE_MODE_TABLE`]),
//! and [`EnvConfig::validate`] calls them in an order where what a check relies on
//! (the time step, the control interval) has been checked before it.

use crate::model::{Frame, StringModel};
use crate::{check, Error, Result};

use super::config::{limits::*, EnvConfig, RateOfPenetration, ResetSpec, RewardWeights, TopDrive};
use super::drive::DRIVE_MODE_TABLE;

/// `x` as a whole number of `unit`s (within 1e-6 relative).
fn whole(field: &str, x: f64, unit: f64, unit_name: &str) -> Result<usize> {
    let r = x / unit;
    let k = r.round();
    if (r - k).abs() > 1e-6 * r.abs().max(1.0) {
        return Err(Error::invalid(field, x, format!("must be a whole multiple of {unit_name} = {unit} s")));
    }
    Ok(k as usize)
}

/// `(lo, hi)` with `lo_ok <= lo <= hi <= hi_ok`, named `name[0]`, `name[1]`.
fn range(name: &str, (lo, hi): (f64, f64), lo_ok: f64, hi_ok: f64) -> Result<()> {
    check::within(&format!("{name}[0]"), lo, lo_ok, hi_ok, "-")?;
    check::within(&format!("{name}[1]"), hi, lo, hi_ok, &format!("and >= {name}[0] = {lo}"))
}

/// `hi > lo`, else an error on `hi_name`.
fn above(hi_name: &str, hi: f64, lo_name: &str, lo: f64) -> Result<()> {
    if hi <= lo {
        return Err(Error::invalid(hi_name, hi, format!("must be > {lo_name} = {lo}")));
    }
    Ok(())
}

impl TopDrive {
    /// The torque limit, and every drive mode's gains and tuning parameters against the
    /// ranges of [`DRIVE_MODE_TABLE`] (the inertia is checked with the string's stability).
    pub fn validate(&self) -> Result<()> {
        let (tl0, tl1) = TORQUE_LIMIT_NM;
        check::within("drive.torque_limit_nm", self.torque_limit_nm, tl0, tl1, "N*m")?;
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
        check::within("rop.bit_diameter_m", self.bit_diameter_m, 0.01, 5.0, "m")?;
        check::within("rop.depth_of_cut_ref_m", self.depth_of_cut_ref_m, 0.0, DEPTH_OF_CUT_MAX_M, "m")?;
        check::within("rop.wob_threshold_n", self.wob_threshold_n, 0.0, WOB_MAX_N, "N")?;
        check::within_open_low("rop.wob_ref_n", self.wob_ref_n, 0.0, WOB_MAX_N, "N")?;
        above("rop.wob_ref_n", self.wob_ref_n, "rop.wob_threshold_n", self.wob_threshold_n)
    }
}

impl RewardWeights {
    pub fn validate(&self) -> Result<()> {
        for (name, w) in [
            ("reward.rop", self.rop),
            ("reward.oscillation", self.oscillation),
            ("reward.stick", self.stick),
            ("reward.action_change", self.action_change),
        ] {
            check::within(name, w, -REWARD_WEIGHT_MAX, REWARD_WEIGHT_MAX, "-")?;
        }
        Ok(())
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
        check::within("wob_time_constant_s", self.wob_time_constant_s, 0.0, FILTER_S.1, "s")?;
        check::within("wob_min_n", self.wob_min_n, 0.0, WOB_MAX_N, "N")?;
        check::within_open_low("wob_max_n", self.wob_max_n, 0.0, WOB_MAX_N, "N")?;
        above("wob_max_n", self.wob_max_n, "wob_min_n", self.wob_min_n)?;
        check::within(
            "bit.wob_n",
            self.bit.wob_n,
            REFERENCE_WOB_MIN_N,
            WOB_MAX_N,
            "N: the reference WOB W_0 the bit torque is scaled by",
        )
    }

    /// The control interval (a whole number of time steps) and the speed command range.
    fn validate_control(&self) -> Result<()> {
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
        above("speed_max_rad_s", self.speed_max_rad_s, "speed_min_rad_s", self.speed_min_rad_s)
    }

    /// White (0) or coloured friction noise (a correlation time of at least one time step).
    fn validate_friction_noise(&self) -> Result<()> {
        if self.noise_correlation_s != 0.0 {
            check::within(
                "noise_correlation_s",
                self.noise_correlation_s,
                self.dt_s,
                FILTER_S.1,
                "s: 0 for white noise, else at least dt_s",
            )?;
        }
        Ok(())
    }

    /// The downhole channel's delay and period, whole numbers of control intervals.
    fn validate_downhole(&self) -> Result<()> {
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
        Ok(())
    }

    /// The observation history: a whole number of intervals in [1, OBSERVATION_HISTORY_MAX].
    fn validate_observation_history(&self) -> Result<()> {
        let k = self.observation_history;
        if !(1..=OBSERVATION_HISTORY_MAX).contains(&k) {
            return Err(Error::invalid(
                "observation_history",
                k as f64,
                format!("must be an integer in [1, {OBSERVATION_HISTORY_MAX}] (control intervals)"),
            ));
        }
        Ok(())
    }

    /// Warm-up, episode and metrics start, whole numbers of control intervals.
    fn validate_episode(&self) -> Result<()> {
        let iv = self.control_interval_s;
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
        Ok(())
    }

    /// The start kinds: their action ranges and probabilities.
    fn validate_starts(&self) -> Result<()> {
        range("warmup_speed_action", self.warmup_speed_action, -1.0, 1.0)?;
        range("warmup_wob_action", self.warmup_wob_action, -1.0, 1.0)?;
        range("smooth_speed_action", self.smooth_speed_action, -1.0, 1.0)?;
        range("smooth_wob_action", self.smooth_wob_action, -1.0, 1.0)?;
        check::within("start_smooth_probability", self.start_smooth_probability, 0.0, 1.0, "-")?;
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
        use crate::bitrock::{GAMMA_MAX_S_PER_RAD, MU_MAX};
        range("mu_static_range", self.mu_static_range, 0.0, MU_MAX)?;
        range("mu_kinetic_ratio_range", self.mu_kinetic_ratio_range, 0.0, 1.0)?;
        range("gamma_range", self.gamma_range, 0.0, GAMMA_MAX_S_PER_RAD)
    }

    /// Formation changes: their rate and the ranges a new formation is drawn from.
    fn validate_formations(&self) -> Result<()> {
        use crate::bitrock::{GAMMA_MAX_S_PER_RAD, MU_MAX};
        range("formation_mu_static_range", self.formation_mu_static_range, 0.0, MU_MAX)?;
        range("formation_mu_kinetic_ratio_range", self.formation_mu_kinetic_ratio_range, 0.0, 1.0)?;
        range("formation_gamma_range", self.formation_gamma_range, 0.0, GAMMA_MAX_S_PER_RAD)?;
        range("formation_cutting_scale_range", self.formation_cutting_scale_range, 0.0, CUTTING_SCALE_MAX)?;
        check::within(
            "formation_change_rate_per_s",
            self.formation_change_rate_per_s,
            0.0,
            FORMATION_RATE_MAX_PER_S,
            "1/s",
        )
    }

    /// The per-episode pipe length range ((0, 0): a fixed string), within the element limit.
    fn validate_pipe_length(&self) -> Result<()> {
        let (p0, p1) = self.pipe_length_range_m;
        if (p0, p1) == (0.0, 0.0) {
            return Ok(());
        }
        use crate::model::{MAX_ELEMENTS, MAX_LENGTH_M, MIN_LENGTH_M};
        check::within("pipe_length_range_m[0]", p0, MIN_LENGTH_M, MAX_LENGTH_M, "m (or (0, 0) for a fixed string)")?;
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
        check::within("sensor_noise_scale_range[0]", n0, 0.0, 100.0, "-")?;
        check::within(
            "sensor_noise_scale_range[1]",
            n1,
            n0,
            100.0,
            &format!("and >= sensor_noise_scale_range[0] = {n0}"),
        )?;
        let levels = [
            ("surface_speed_noise_rad_s", self.surface_speed_noise_rad_s, SPEED_MAX_RAD_S, "rad/s"),
            ("surface_torque_noise_nm", self.surface_torque_noise_nm, TORQUE_LIMIT_NM.1, "N*m"),
            ("wob_noise_n", self.wob_noise_n, WOB_MAX_N, "N"),
            ("downhole_noise_rad_s", self.downhole_noise_rad_s, SPEED_MAX_RAD_S, "rad/s"),
        ];
        for (name, level, max, unit) in levels {
            check::within(name, level, 0.0, max, unit)?;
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
        if !self.warm_action.iter().all(|x| x.is_finite() && x.abs() <= 1.0) {
            return Err(Error::invalid(
                "warm_action",
                self.warm_action[0],
                format!("{:?} must be two finite numbers in [-1, 1]", self.warm_action),
            ));
        }
        check::within("cutting_scale", self.cutting_scale, 0.0, CUTTING_SCALE_MAX, "-")?;
        if self.formations.len() > FORMATION_CHANGES_MAX {
            return Err(Error::invalid(
                "formations",
                self.formations.len() as f64,
                format!("at most {FORMATION_CHANGES_MAX} changes per episode"),
            ));
        }
        for (i, (at, fr, cut)) in self.formations.iter().enumerate() {
            fr.validate_with(&format!("formations[{i}]."))?;
            check::within(&format!("formations[{i}].cutting_scale"), *cut, 0.0, CUTTING_SCALE_MAX, "-")?;
            if i > 0 && *at < self.formations[i - 1].0 {
                return Err(Error::invalid(
                    &format!("formations[{i}].interval"),
                    *at as f64,
                    "the changes must be in time order",
                ));
            }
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
