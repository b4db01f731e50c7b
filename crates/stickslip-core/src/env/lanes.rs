//! The state of `L` environments in SIMD lanes, one struct per concern. Each keeps
//! its own list of fields once, beside its reset (`rest`/`clear`), its lane copy
//! (`copy_lane_from`, which a wide block uses to take over a one-lane warm-up) and its
//! health check, so that a field cannot be added to one list and forgotten in another.
//! (The drive's state, [`super::drive::DriveLanes`], lives with the control law.)

use rand::rngs::Xoshiro256PlusPlus;

use crate::bitrock::Friction;
use crate::kernel::{sample_rng, standard_normal, stream_seed, LaneRng, LaneState};
use crate::{try_vec, Result};

use super::action::{Action, ActionInterface, ACTION_DIM_MAX};
use super::config::ResetSpec;
use super::model::EnvModel;
use super::report::{severity_index, Acc, EpisodeOut, IntervalOut};

/// A struct of per-lane arrays `[T; L]`, each with its initial value, and its
/// `new` (every lane at the initial values), `clear(k)` (lane `k` back to them) and
/// `copy_lane_from` (lane `sk` of a block of any width into lane `k`). Each field is
/// named once.
macro_rules! lanes {
    ($(#[$m:meta])* $name:ident { $($(#[$fm:meta])* $f:ident: $t:ty = $init:expr),* $(,)? }) => {
        $(#[$m])*
        #[derive(Clone)]
        pub(super) struct $name<const L: usize> {
            $($(#[$fm])* pub $f: [$t; L],)*
        }
        impl<const L: usize> $name<L> {
            pub fn new() -> Self {
                $name { $($f: [$init; L],)* }
            }
            /// Lane `k` back to the initial values.
            #[allow(dead_code)]
            pub fn clear(&mut self, k: usize) {
                $(self.$f[k] = $init;)*
            }
            /// Lane `sk` of `src` into lane `k`.
            pub fn copy_lane_from<const M: usize>(&mut self, k: usize, src: &$name<M>, sk: usize) {
                $(self.$f[k] = src.$f[sk];)*
            }
        }
    };
}
pub(super) use lanes;

/// The string's nodes and the bit's stick state.
#[derive(Clone)]
pub(super) struct StringLanes<const L: usize> {
    /// q (rad), v (rad/s) and the sweep's scratch of every DOF, top to bit
    pub state: LaneState<L>,
    pub stuck: [bool; L],
}

impl<const L: usize> StringLanes<L> {
    pub fn try_new(m: &EnvModel) -> Result<Self> {
        Ok(StringLanes { state: LaneState::try_new(m.n, "the environments' state")?, stuck: [false; L] })
    }
    /// Lane `k` at rest.
    pub fn rest(&mut self, k: usize) {
        let (q, v, _) = self.state.parts_mut();
        for j in 0..q.len() {
            q[j][k] = 0.0;
            v[j][k] = 0.0;
        }
        self.stuck[k] = false;
    }
    pub fn copy_lane_from<const M: usize>(&mut self, k: usize, src: &StringLanes<M>, sk: usize) {
        let (q, v, _) = self.state.parts_mut();
        for j in 0..q.len() {
            q[j][k] = src.state.q()[j][sk];
            v[j][k] = src.state.v()[j][sk];
        }
        self.stuck[k] = src.stuck[sk];
    }
    pub fn healthy(&self, k: usize) -> bool {
        self.state.q().iter().chain(self.state.v().iter()).all(|x| x[k].is_finite())
    }
    /// The drive's speed (rad/s) of every lane.
    #[inline(always)]
    pub fn top_speed(&self) -> [f64; L] {
        self.state.v()[0]
    }
    /// The torque in the top element (N·m) of lane `k`.
    #[inline(always)]
    pub fn top_torque(&self, m: &EnvModel, k: usize) -> f64 {
        m.top_k * (self.state.q()[0][k] - self.state.q()[1][k])
    }
}

/// The friction noise: the per-lane normal stream and the Ornstein–Uhlenbeck state.
#[derive(Clone)]
pub(super) struct NoiseLanes<const L: usize> {
    pub rng: LaneRng<L>,
    pub ou: [f64; L],
}

impl<const L: usize> NoiseLanes<L> {
    pub fn new() -> Self {
        NoiseLanes { rng: LaneRng::new(0, 0), ou: [0.0; L] }
    }
    pub fn rest(&mut self, k: usize, r: &ResetSpec) {
        self.rng.seed_lane(k, stream_seed(r.seed, 0));
        self.ou[k] = 0.0;
    }
    pub fn copy_lane_from<const M: usize>(&mut self, k: usize, src: &NoiseLanes<M>, sk: usize) {
        self.rng.copy_lane(k, &src.rng, sk);
        self.ou[k] = src.ou[sk];
    }
    pub fn healthy(&self, k: usize) -> bool {
        self.ou[k].is_finite()
    }
    /// The noise torque (N·m, before the W/W_0 scaling) of every lane for the normal draws `z`.
    #[inline(always)]
    pub fn torque(&mut self, m: &EnvModel, z: &[f64; L]) -> [f64; L] {
        let mut xi = [0.0; L];
        let ou = m.ou_innov > 0.0;
        for k in 0..L {
            xi[k] = if ou {
                self.ou[k] = m.ou_rho.mul_add(self.ou[k], m.ou_innov * z[k]);
                self.ou[k]
            } else {
                m.white_amp * z[k]
            };
        }
        xi
    }
}

/// The formation: the friction and the factor on the cutting torque now, and the changes
/// still to come.
#[derive(Clone)]
pub(super) struct FormationLanes<const L: usize> {
    pub fr: [Friction; L],
    pub cut_scale: [f64; L],
    /// (control interval of the episode at whose start it applies, friction, cutting factor)
    pub changes: Vec<Vec<(u64, Friction, f64)>>,
    pub next: [usize; L],
}

impl<const L: usize> FormationLanes<L> {
    pub fn new(m: &EnvModel) -> Self {
        FormationLanes { fr: [m.friction(); L], cut_scale: [1.0; L], changes: vec![Vec::new(); L], next: [0; L] }
    }
    pub fn rest(&mut self, k: usize, r: &ResetSpec) {
        self.fr[k] = r.friction;
        self.cut_scale[k] = r.cutting_scale;
        self.changes[k] = r.formations.clone();
        self.next[k] = 0;
    }
    pub fn copy_lane_from<const M: usize>(&mut self, k: usize, src: &FormationLanes<M>, sk: usize) {
        self.fr[k] = src.fr[sk];
        self.cut_scale[k] = src.cut_scale[sk];
        self.changes[k] = src.changes[sk].clone();
        self.next[k] = src.next[sk];
    }
    /// Always: the friction and cutting factors are checked when the episode starts.
    pub fn healthy(&self, _k: usize) -> bool {
        true
    }
    /// Apply lane `k`'s changes due at the start of interval `at` of the episode.
    pub fn apply_due(&mut self, k: usize, at: u64) {
        while let Some(&(due, fr, cut)) = self.changes[k].get(self.next[k]) {
            if due > at {
                break;
            }
            self.fr[k] = fr;
            self.cut_scale[k] = cut;
            self.next[k] += 1;
        }
    }
}

lanes! {
    /// What the agent commands: its last action, and the surface speed, WOB and drive gain it sets.
    Commands {
        /// the last action (entries in [−1, 1], those beyond the interface's dimension 0)
        action: Action = [0.0; ACTION_DIM_MAX],
        /// the surface-speed set-point, rad/s
        omega_set: f64 = 0.0,
        /// the WOB command, N
        wob_cmd: f64 = 0.0,
        /// the configured drive's own gain (see `DriveGains::own_gain`; set per interval by the
        /// `gains` action interface)
        gain: f64 = 0.0,
    }
}

impl<const L: usize> Commands<L> {
    /// Lane `k` at the reset's warm action (a `set_point` action), with the configured gain.
    pub fn rest(&mut self, m: &EnvModel, k: usize, r: &ResetSpec) {
        let a = [r.warm_action[0], r.warm_action[1], 0.0];
        self.set(m, k, ActionInterface::SetPoint, &a);
        self.gain[k] = m.drive.own_gain(m.cfg.drive.mode);
        self.action[k] = a;
    }
    /// Lane `k`'s set-points (and gain) from action `a` (already clipped to [−1, 1]) under `interface`.
    #[inline(always)]
    pub fn set(&mut self, m: &EnvModel, k: usize, interface: ActionInterface, a: &Action) {
        let c = m.command(interface, a);
        self.omega_set[k] = c.speed_rad_s;
        self.wob_cmd[k] = c.wob_n;
        if let Some(g) = c.gain {
            self.gain[k] = g;
        }
    }
    pub fn healthy(&self, k: usize) -> bool {
        self.action[k].iter().chain([&self.omega_set[k], &self.wob_cmd[k], &self.gain[k]]).all(|x| x.is_finite())
    }
}

lanes! {
    /// The axial side: the WOB that acts on the bit (its command through the lag), N.
    Axial {
        wob: f64 = 0.0,
    }
}

impl<const L: usize> Axial<L> {
    /// Lane `k` at its commanded WOB.
    pub fn rest(&mut self, k: usize, cmd: &Commands<L>) {
        self.wob[k] = cmd.wob_cmd[k];
    }
    pub fn healthy(&self, k: usize) -> bool {
        self.wob[k].is_finite()
    }
    /// One FE step of the first-order lag towards the command.
    #[inline(always)]
    pub fn lag(&mut self, m: &EnvModel, cmd: &Commands<L>) {
        for k in 0..L {
            self.wob[k] = m.wob_lam.mul_add(self.wob[k] - cmd.wob_cmd[k], cmd.wob_cmd[k]);
        }
    }
}

/// The surface sensors' measurement noise: each lane's stream (also the downhole
/// channel's) and the noise on the last interval's observed surface values (3 speeds,
/// 3 torques, WOB).
#[derive(Clone)]
pub(super) struct Sensors<const L: usize> {
    pub rng: Vec<Xoshiro256PlusPlus>,
    pub noise: [[f64; 7]; L],
    /// the episode's factor on every sensor-noise level
    pub scale: [f64; L],
}

impl<const L: usize> Sensors<L> {
    pub fn new() -> Self {
        Sensors { rng: (0..L as u64).map(|k| sample_rng(0, k)).collect(), noise: [[0.0; 7]; L], scale: [1.0; L] }
    }
    pub fn rest(&mut self, k: usize, r: &ResetSpec) {
        self.rng[k] = sample_rng(r.seed, 1);
        self.noise[k] = [0.0; 7];
        self.scale[k] = r.sensor_noise_scale;
    }
    pub fn copy_lane_from<const M: usize>(&mut self, k: usize, src: &Sensors<M>, sk: usize) {
        self.rng[k] = src.rng[sk].clone();
        self.noise[k] = src.noise[sk];
        self.scale[k] = src.scale[sk];
    }
    pub fn healthy(&self, k: usize) -> bool {
        self.noise[k].iter().all(|x| x.is_finite())
    }
    /// Draw the noise on what the surface sensors report for the interval just ended.
    pub fn draw(&mut self, m: &EnvModel) {
        if !m.sensor_noise {
            return;
        }
        for k in 0..L {
            // the episode's levels: factor × configured level (0 stays 0: nothing drawn)
            let c = self.scale[k];
            let (sp, tq, wb) = (c * m.noise_speed, c * m.noise_torque, c * m.noise_wob);
            let sd = [sp, sp, sp, tq, tq, tq, wb];
            for (x, s) in self.noise[k].iter_mut().zip(sd) {
                *x = if s > 0.0 {
                    let z = standard_normal(&mut self.rng[k]);
                    s * z
                } else {
                    0.0
                };
            }
        }
    }
}

/// The downhole channel: rings of the interval mean/min/max bit speed (newest at
/// `pos - 1`, shared by the block's lanes), each lane's interval count, and the values
/// it last delivered (rad/s).
#[derive(Clone)]
pub(super) struct Downhole<const L: usize> {
    pub hist: Vec<[f64; L]>,
    pub hist_min: Vec<[f64; L]>,
    pub hist_max: Vec<[f64; L]>,
    pub pos: usize,
    pub intervals: [u64; L],
    pub value: [f64; L],
    pub min: [f64; L],
    pub max: [f64; L],
}

impl<const L: usize> Downhole<L> {
    pub fn try_new(m: &EnvModel) -> Result<Self> {
        let h = m.history_len().max(1);
        let what = "the downhole channel's history";
        Ok(Downhole {
            hist: try_vec(h, [0.0; L], what)?,
            hist_min: try_vec(h, [0.0; L], what)?,
            hist_max: try_vec(h, [0.0; L], what)?,
            pos: 0,
            intervals: [0; L],
            value: [0.0; L],
            min: [0.0; L],
            max: [0.0; L],
        })
    }
    pub fn rest(&mut self, k: usize) {
        for h in self.hist.iter_mut().chain(self.hist_min.iter_mut()).chain(self.hist_max.iter_mut()) {
            h[k] = 0.0;
        }
        self.intervals[k] = 0;
        self.value[k] = 0.0;
        self.min[k] = 0.0;
        self.max[k] = 0.0;
    }
    pub fn copy_lane_from<const M: usize>(&mut self, k: usize, src: &Downhole<M>, sk: usize) {
        // the history is stored newest-last relative to each block's ring position
        let h = self.hist.len();
        for i in 0..h {
            let (a, b) = ((self.pos + h - 1 - i) % h, (src.pos + h - 1 - i) % h);
            self.hist[a][k] = src.hist[b][sk];
            self.hist_min[a][k] = src.hist_min[b][sk];
            self.hist_max[a][k] = src.hist_max[b][sk];
        }
        self.intervals[k] = src.intervals[sk];
        self.value[k] = src.value[sk];
        self.min[k] = src.min[sk];
        self.max[k] = src.max[sk];
    }
    pub fn healthy(&self, k: usize) -> bool {
        [self.value[k], self.min[k], self.max[k]].iter().all(|x| x.is_finite())
    }
    /// The severity index `(max − min)/(2·mean)` of lane `k`'s bit speed over its last `n`
    /// recorded intervals (fewer if fewer were recorded since rest), capped at `cap` (also when the
    /// mean is not positive). Read after [`Downhole::record`] of the interval it ends with.
    pub fn window_severity(&self, k: usize, n: usize, cap: f64) -> f64 {
        let h = self.hist.len();
        let avail = (self.intervals[k] as usize).min(h).min(n);
        let (mut s, mut lo, mut hi) = (0.0, f64::INFINITY, f64::NEG_INFINITY);
        for i in 0..avail {
            let j = (self.pos + h - 1 - i) % h;
            s += self.hist[j][k];
            lo = lo.min(self.hist_min[j][k]);
            hi = hi.max(self.hist_max[j][k]);
        }
        if avail == 0 {
            return 0.0;
        }
        let si = severity_index(lo, hi, s / avail as f64).0;
        if si < cap {
            si
        } else {
            cap
        }
    }
    /// Record the interval `out` of every lane; deliver a new value where a period ended
    /// (with its telemetry noise drawn from the lane's sensor stream).
    pub fn record(&mut self, m: &EnvModel, out: &[IntervalOut; L], sensors: &mut Sensors<L>) {
        let h = self.hist.len();
        for k in 0..L {
            self.hist[self.pos][k] = out[k].bit_speed_mean;
            self.hist_min[self.pos][k] = out[k].bit_speed_min;
            self.hist_max[self.pos][k] = out[k].bit_speed_max;
        }
        self.pos = (self.pos + 1) % h;
        for k in 0..L {
            self.intervals[k] += 1;
            if self.intervals[k].is_multiple_of(m.dh_period as u64) {
                // mean (min, max) of the `period` intervals that ended `delay` intervals ago
                let avail = (self.intervals[k] as usize).min(h);
                let (mut s, mut lo, mut hi, mut cnt) = (0.0, f64::INFINITY, f64::NEG_INFINITY, 0.0);
                for i in m.dh_delay..m.dh_delay + m.dh_period {
                    if i < avail {
                        let j = (self.pos + h - 1 - i) % h;
                        s += self.hist[j][k];
                        lo = lo.min(self.hist_min[j][k]);
                        hi = hi.max(self.hist_max[j][k]);
                        cnt += 1.0;
                    }
                }
                if cnt > 0.0 {
                    let mut v = [s / cnt, lo, hi];
                    let noise_dh = sensors.scale[k] * m.noise_dh;
                    if noise_dh > 0.0 {
                        for x in v.iter_mut() {
                            let z = standard_normal(&mut sensors.rng[k]);
                            *x = noise_dh.mul_add(z, *x);
                        }
                    }
                    if m.sensors.dh_quantum > 0.0 {
                        v = v.map(|x| super::sensors::quantise(x, m.sensors.dh_quantum));
                    }
                    (self.value[k], self.min[k], self.max[k]) = (v[0], v[1], v[2]);
                }
            }
        }
    }
}

lanes! {
    /// The episode's accumulators, from `metrics_start_s` into the episode on.
    Episode {
        /// FE steps accumulated, and those with the bit stuck
        steps: u64 = 0,
        stuck: u64 = 0,
        /// sum, min and max of the bit speed, rad/s
        sum: f64 = 0.0,
        min: f64 = f64::INFINITY,
        max: f64 = f64::NEG_INFINITY,
        /// depth drilled (m), rotary work of the bit torque (J), sum of the WOB (N)
        depth: f64 = 0.0,
        erot: f64 = 0.0,
        wob_sum: f64 = 0.0,
        /// the largest surface torque, N·m
        tmax: f64 = f64::NEG_INFINITY,
        /// control intervals since the episode began
        intervals: u64 = 0,
        /// the bit's losses of contact with the rock
        contact_losses: u64 = 0,
    }
}

impl<const L: usize> Episode<L> {
    /// Whether lane `k`'s sums are finite (the extremes start at ±∞).
    pub fn healthy(&self, k: usize) -> bool {
        [self.sum[k], self.depth[k], self.erot[k], self.wob_sum[k]].iter().all(|x| x.is_finite())
    }

    /// Count lane `k`'s interval (report `o`, accumulators `acc`), and accumulate it once
    /// the metrics have started.
    #[inline(always)]
    pub fn add(&mut self, m: &EnvModel, k: usize, acc: &Acc<L>, o: &IntervalOut) {
        self.intervals[k] += 1;
        if self.intervals[k] <= m.metrics_start_intervals {
            return;
        }
        self.steps[k] += m.steps_per_interval as u64;
        self.stuck[k] += acc.n_stuck[k];
        self.sum[k] += acc.bit_sum[k];
        self.min[k] = self.min[k].min(o.bit_speed_min);
        self.max[k] = self.max[k].max(o.bit_speed_max);
        self.depth[k] += acc.depth[k];
        self.erot[k] += acc.e_rot[k];
        self.wob_sum[k] += acc.wob_sum[k];
        self.tmax[k] = self.tmax[k].max(o.surface_torque_max);
        self.contact_losses[k] += acc.contact_losses[k];
    }

    /// Lane `k`'s whole-episode metrics.
    pub fn out(&self, m: &EnvModel, k: usize) -> EpisodeOut {
        let steps = self.steps[k];
        let t = steps as f64 * m.sweep.dt;
        EpisodeOut {
            steps,
            bit_speed_mean: if steps > 0 { self.sum[k] / steps as f64 } else { 0.0 },
            bit_speed_min: self.min[k],
            bit_speed_max: self.max[k],
            stick_fraction: if steps > 0 { self.stuck[k] as f64 / steps as f64 } else { 0.0 },
            mean_rop_m_s: if t > 0.0 { self.depth[k] / t } else { 0.0 },
            depth_m: self.depth[k],
            mse_pa: if self.depth[k] > 0.0 {
                (self.wob_sum[k] / steps as f64) / m.area + self.erot[k] / (m.area * self.depth[k])
            } else {
                f64::INFINITY
            },
            surface_torque_max_nm: self.tmax[k],
            contact_losses: self.contact_losses[k],
        }
    }
}

/// The observation history (`observation_history` = `k` > 1): each lane's last `k`
/// observations of `dim` entries, newest first (slot 0 the newest, entry `j` of slot `s` at
/// `obs[s * dim + j]`). Empty for `k` = 1, where nothing is kept or pushed. A reset fills
/// every slot with the episode's first observation.
#[derive(Clone)]
pub(super) struct History<const L: usize> {
    pub obs: Vec<[f32; L]>,
    pub dim: usize,
}

impl<const L: usize> History<L> {
    pub fn try_new(m: &EnvModel) -> Result<Self> {
        let k = m.cfg.observation_history;
        let dim = m.cfg.observation.spec().entries.len();
        let len = if k > 1 { k * dim } else { 0 };
        Ok(History { obs: try_vec(len, [0.0; L], "the observation history")?, dim })
    }
    /// Whether there is a history to keep (`observation_history` > 1).
    #[inline(always)]
    pub fn kept(&self) -> bool {
        !self.obs.is_empty()
    }
    /// Lane `k` with every slot at zero (until its first observation fills it).
    pub fn rest(&mut self, k: usize) {
        for x in self.obs.iter_mut() {
            x[k] = 0.0;
        }
    }
    /// Every slot of lane `k` at the observation `first` (an episode's start).
    pub fn fill(&mut self, k: usize, first: &[f32]) {
        for (i, x) in self.obs.iter_mut().enumerate() {
            x[k] = first[i % self.dim];
        }
    }
    /// Lane `k`'s newest observation `new`: the older slots move one back, the oldest is dropped.
    #[inline(always)]
    pub fn push(&mut self, k: usize, new: &[f32]) {
        let d = self.dim;
        for i in (d..self.obs.len()).rev() {
            self.obs[i][k] = self.obs[i - d][k];
        }
        for (x, v) in self.obs.iter_mut().zip(new) {
            x[k] = *v;
        }
    }
    /// Lane `k`'s slots 1.. (all but the newest), oldest last, into `dst`.
    pub fn write_older(&self, k: usize, dst: &mut [f32]) {
        for (y, x) in dst.iter_mut().zip(self.obs.iter().skip(self.dim)) {
            *y = x[k];
        }
    }
    pub fn copy_lane_from<const M: usize>(&mut self, k: usize, src: &History<M>, sk: usize) {
        for (x, y) in self.obs.iter_mut().zip(&src.obs) {
            x[k] = y[sk];
        }
    }
    pub fn healthy(&self, k: usize) -> bool {
        self.obs.iter().all(|x| x[k].is_finite())
    }
}
