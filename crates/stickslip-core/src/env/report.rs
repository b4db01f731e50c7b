//! What the environment reports: each control interval's [`IntervalOut`] and the
//! named info table read from it ([`INFO`]), the whole-episode [`EpisodeOut`] and its
//! table ([`EPISODE`]), the [`severity_index`], and the per-interval accumulator that
//! produces an [`IntervalOut`] from the FE steps.

use super::model::EnvModel;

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
    /// What the interval's action commanded: the surface-speed set-point (rad/s), the WOB
    /// command (N) and the drive's own gain (see `env::action`).
    pub speed_set_rad_s: f64,
    pub wob_set_n: f64,
    pub drive_gain: f64,
    /// `−severity·min(SSI of the bit speed over the last severity_window_s, cap)` (0 at weight 0).
    pub reward_severity: f64,
    /// The WOB on the bit (the bit law's, mean over the interval), N; with the paper's bit the
    /// WOB that acts (`wob`).
    pub bit_wob_n: f64,
    /// The hook load the surface measures at the interval's end, N (with the paper's bit, the
    /// string's weight less `wob`).
    pub hook_load_n: f64,
    /// The bit's losses of contact with the rock (bit bounce) in the interval.
    pub contact_losses: f64,
}

/// An info entry: its name and how it is read.
pub type InfoField = (&'static str, fn(&IntervalOut) -> f64);
/// An episode metric: its name and how it is read.
pub type EpisodeField = (&'static str, fn(&EpisodeOut) -> f64);

/// The per-step info of the environment: each entry's name (with its unit)
/// and how it is read from an [`IntervalOut`]. The one definition of the info
/// keys: the bindings and the Python package take names and order from here.
pub const INFO: [InfoField; 23] = [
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
    ("reward_severity", |o| o.reward_severity),
    ("bit_wob_n", |o| o.bit_wob_n),
    ("hook_load_n", |o| o.hook_load_n),
    ("contact_losses", |o| o.contact_losses),
    ("speed_set_rad_s", |o| o.speed_set_rad_s),
    ("wob_set_n", |o| o.wob_set_n),
    ("drive_gain", |o| o.drive_gain),
];

/// The episode metrics (reported with the prefix `episode_`): names and readers.
pub const EPISODE: [EpisodeField; 11] = [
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
    ("contact_losses", |e| e.contact_losses as f64),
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
    /// the bit's losses of contact with the rock (bit bounce; `bit_model = rgd`)
    pub contact_losses: u64,
}

impl EpisodeOut {
    /// [`severity_index`] of the episode's bit speed.
    pub fn severity_index(&self) -> (f64, f64) {
        severity_index(self.bit_speed_min, self.bit_speed_max, self.bit_speed_mean)
    }
}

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

/// Per-interval accumulators of a block.
pub(super) struct Acc<const L: usize> {
    pub n: f64,
    pub s_sum: [f64; L],
    pub s_min: [f64; L],
    pub s_max: [f64; L],
    pub t_sum: [f64; L],
    pub t_min: [f64; L],
    pub t_max: [f64; L],
    pub tm_sum: [f64; L],
    pub bit_sum: [f64; L],
    pub b_min: [f64; L],
    pub b_max: [f64; L],
    pub bt_sum: [f64; L],
    pub dev: [f64; L],
    pub n_stuck: [u64; L],
    pub depth: [f64; L],
    pub e_rot: [f64; L],
    pub wob: [f64; L],
    pub wob_sum: [f64; L],
    pub contact_losses: [u64; L],
}

impl<const L: usize> Acc<L> {
    pub fn new() -> Self {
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
            contact_losses: [0; L],
        }
    }

    /// Accumulate one FE step of every lane (branch-free, so it vectorises), the depth drilled
    /// by the paper-bit ROP law.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn add(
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
        let inv_2pi = 1.0 / (2.0 * std::f64::consts::PI);
        let mut ddepth = [0.0; L];
        for k in 0..L {
            let dphi = bit[k] * dt;
            let d = m.d_slope * hi(wob[k] - m.wob_th, 0.0);
            ddepth[k] = d * hi(dphi, 0.0) * inv_2pi;
        }
        self.add_depth(surface, t_pipe, tm, bit, bit_torque, stuck, wob, &ddepth, dt);
    }

    /// Accumulate one FE step of every lane with the depth `ddepth` (m) it drilled.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn add_depth(
        &mut self,
        surface: &[f64; L],
        t_pipe: &[f64; L],
        tm: &[f64; L],
        bit: &[f64; L],
        bit_torque: &[f64; L],
        stuck: &[bool; L],
        wob: &[f64; L],
        ddepth: &[f64; L],
        dt: f64,
    ) {
        self.n += 1.0;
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
            self.depth[k] += ddepth[k];
            self.e_rot[k] += bit_torque[k] * dphi;
            self.wob[k] = wob[k];
            self.wob_sum[k] += wob[k];
        }
    }

    pub fn finish(&self, m: &EnvModel) -> [IntervalOut; L] {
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
                bit_wob_n: self.wob[k],
                hook_load_n: m.weight_n - self.wob[k],
                contact_losses: self.contact_losses[k] as f64,
                ..Default::default()
            };
        }
        out
    }
}
