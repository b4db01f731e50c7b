//! [`EnvModel`]: the constants precomputed from a configuration, shared by all
//! environments of it.

use crate::bitrock::{Friction, StickLaw};
use crate::kernel::{Simd, Sweep};
use crate::model::{white_noise_amplitude, Frame, StringModel};
use crate::Result;

use super::config::EnvConfig;
use super::drive::DriveGains;
use super::sensors::SensorModel;

/// Precomputed constants shared by all environments of a configuration.
#[derive(Clone, Debug)]
pub struct EnvModel {
    pub cfg: EnvConfig,
    /// the SIMD path the kernels run on (read from [`crate::kernel::simd`] when the model is built)
    pub simd: Simd,
    pub(super) sweep: Sweep,
    pub(super) n: usize,
    /// FE steps per control interval
    pub steps_per_interval: usize,
    pub warmup_intervals: usize,
    pub(super) metrics_start_intervals: u64,
    /// stiffness of the top element, N·m/rad
    pub(super) top_k: f64,
    pub(super) drive: DriveGains,
    // the bit
    pub(super) a: f64,
    pub(super) b: f64,
    pub(super) n_cut: f64,
    pub(super) inv_w0: f64,
    pub(super) r_b: f64,
    pub(super) band: f64,
    pub(super) law: StickLaw,
    // the friction noise: white amplitude, or the OU recursion's coefficients
    pub(super) white_amp: f64,
    pub(super) ou_rho: f64,
    pub(super) ou_innov: f64,
    /// the WOB lag's coefficient per FE step
    pub(super) wob_lam: f64,
    // ROP and MSE
    pub(super) d_slope: f64,
    pub(super) wob_th: f64,
    pub(super) area: f64,
    pub(super) rop_max: f64,
    // the downhole channel, in control intervals
    pub(super) dh_delay: usize,
    pub(super) dh_period: usize,
    /// the steady-severity reward term's window, control intervals (0: the term is off)
    pub(super) severity_window: usize,
    // the sensor-noise levels
    pub(super) noise_speed: f64,
    pub(super) noise_torque: f64,
    pub(super) noise_wob: f64,
    pub(super) noise_dh: f64,
    pub(super) sensor_noise: bool,
    /// the sensors every controller measures through
    pub(super) sensors: SensorModel,
    /// the string's weight, N (`axial.gravity_m_s2` times its steel mass)
    pub(super) weight_n: f64,
    /// the coupled string's constants with `bit_model = rgd`
    pub(super) rgd: Option<super::rgd::RgdEnv>,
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
        let drive = DriveGains::new(&c)?;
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
        let wob_lam =
            if c.wob_time_constant_s > 0.0 { crate::kernel::exp_neg(dt / c.wob_time_constant_s) } else { 0.0 };
        let r = &c.rop;
        let d_slope = r.depth_of_cut_ref_m / (r.wob_ref_n - r.wob_threshold_n);
        let area = std::f64::consts::PI * r.bit_diameter_m * r.bit_diameter_m / 4.0;
        let rop_max =
            d_slope * (c.wob_max_n - r.wob_threshold_n).max(0.0) * c.speed_max_rad_s / (2.0 * std::f64::consts::PI);
        let iv = c.control_interval_s;
        let rgd = super::rgd::RgdEnv::new(&c)?;
        let (area, rop_max) = match &rgd {
            Some(r) => (r.area_m2, r.rop_max(&c)),
            None => (area, rop_max),
        };
        Ok(EnvModel {
            weight_n: super::rgd::string_weight_n(&c),
            rgd,
            simd: crate::kernel::simd()?,
            n: string.n,
            sweep: string.sweep,
            steps_per_interval: m,
            warmup_intervals: (c.warmup_s / iv).round() as usize,
            metrics_start_intervals: (c.metrics_start_s / iv).round() as u64,
            top_k: string.top_k,
            drive,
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
            wob_lam,
            d_slope,
            wob_th: r.wob_threshold_n,
            area,
            rop_max: rop_max.max(f64::MIN_POSITIVE),
            dh_delay: (c.downhole_delay_s / iv).round() as usize,
            dh_period: (c.downhole_period_s / iv).round() as usize,
            severity_window: if c.reward.severity != 0.0 {
                ((c.reward.severity_window_s / iv).round() as usize).max(1)
            } else {
                0
            },
            noise_speed: c.surface_speed_noise_rad_s,
            noise_torque: c.surface_torque_noise_nm,
            noise_wob: c.wob_noise_n,
            noise_dh: if c.sensors.ideal { c.downhole_noise_rad_s } else { c.sensors.downhole_noise_rad_s },
            sensor_noise: c.surface_speed_noise_rad_s > 0.0
                || c.surface_torque_noise_nm > 0.0
                || c.wob_noise_n > 0.0
                || c.downhole_noise_rad_s > 0.0,
            sensors: SensorModel::new(&c),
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

    /// Values (f64) of state per lane besides the torsional DOFs and the downhole history.
    pub fn extra_values_per_lane(&self) -> usize {
        self.rgd.as_ref().map_or(0, |r| r.values_per_lane())
    }

    /// Control intervals of bit-speed history kept: what the downhole channel needs (delay +
    /// period) and the steady-severity reward term's window.
    pub fn history_len(&self) -> usize {
        (self.dh_delay + self.dh_period).max(self.severity_window)
    }
}
