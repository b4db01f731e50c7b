//! [`EnvBlock`]: `L` environments stepped together in SIMD lanes, and the
//! one-lane warm-up that starts an episode ([`warm_up`]).

use std::sync::atomic::AtomicBool;

use crate::bitrock::{bit_law, cutting_torque, Friction};
use crate::kernel::Simd;
use crate::{cancelled, Error, Result, CANCEL_CHECK_STEPS, NEVER};

use super::action::{Action, ActionInterface};
use super::config::{ResetSpec, SEVERITY_REWARD_CAP};
use super::drive::{DriveLanes, DriveMode};
use super::lanes::{Axial, Commands, Downhole, Episode, FormationLanes, History, NoiseLanes, Sensors, StringLanes};
use super::model::EnvModel;
use super::observation::{Measured, OBS_ENTRIES_MAX};
use super::report::{Acc, EpisodeOut, IntervalOut};
use super::rgd::RgdLanes;
use super::sensors::SensedLanes;

/// `L` environments stepped together in SIMD lanes (see [`crate::kernel`]). The state
/// is one struct per concern (see `lanes`), each with its own reset, lane copy and
/// health check.
#[derive(Clone)]
pub struct EnvBlock<const L: usize> {
    pub(super) string: StringLanes<L>,
    pub(super) noise: NoiseLanes<L>,
    pub(super) formation: FormationLanes<L>,
    pub(super) cmd: Commands<L>,
    pub(super) drive: DriveLanes<L>,
    pub(super) axial: Axial<L>,
    pub(super) sensors: Sensors<L>,
    /// the shared sensors (unused with ideal sensors)
    pub(super) sensed: SensedLanes<L>,
    downhole: Downhole<L>,
    episode: Episode<L>,
    /// the coupled string's state with `bit_model = rgd` (`super::rgd`)
    pub(super) rgd: Option<RgdLanes<L>>,
    history: History<L>,
}

impl<const L: usize> EnvBlock<L> {
    pub fn new(m: &EnvModel) -> Self {
        Self::try_new(m).expect("out of memory")
    }

    /// [`EnvBlock::new`], allocated fallibly.
    pub fn try_new(m: &EnvModel) -> Result<Self> {
        Ok(EnvBlock {
            string: StringLanes::try_new(m)?,
            noise: NoiseLanes::new(),
            formation: FormationLanes::new(m),
            cmd: Commands::new(),
            drive: DriveLanes::new(),
            axial: Axial::new(),
            sensors: Sensors::new(),
            sensed: SensedLanes::try_new(m)?,
            downhole: Downhole::try_new(m)?,
            episode: Episode::new(),
            rgd: m.rgd.as_ref().map(RgdLanes::try_new).transpose()?,
            history: History::try_new(m)?,
        })
    }

    /// Put lane `k` at rest with the reset's parameters (no warm-up yet).
    fn rest_lane(&mut self, m: &EnvModel, k: usize, r: &ResetSpec) {
        self.string.rest(k);
        self.noise.rest(k, r);
        self.formation.rest(k, r);
        self.cmd.rest(m, k, r);
        self.drive.clear(k);
        self.axial.rest(k, &self.cmd);
        if let (Some(r), Some(l)) = (m.rgd.as_ref(), self.rgd.as_mut()) {
            l.rest(r, k, self.cmd.wob_cmd[k]);
        }
        self.sensors.rest(k, r);
        self.sensed.rest(m, k, self.axial.wob[k]);
        self.downhole.rest(k);
        self.episode.clear(k);
        self.history.rest(k);
    }

    /// Copy lane `sk` of `src` into lane `k` of `self`.
    pub fn copy_lane_from<const M: usize>(&mut self, k: usize, src: &EnvBlock<M>, sk: usize) {
        self.string.copy_lane_from(k, &src.string, sk);
        self.noise.copy_lane_from(k, &src.noise, sk);
        self.formation.copy_lane_from(k, &src.formation, sk);
        self.cmd.copy_lane_from(k, &src.cmd, sk);
        self.drive.copy_lane_from(k, &src.drive, sk);
        self.axial.copy_lane_from(k, &src.axial, sk);
        self.sensors.copy_lane_from(k, &src.sensors, sk);
        self.sensed.copy_lane_from(k, &src.sensed, sk);
        self.downhole.copy_lane_from(k, &src.downhole, sk);
        self.episode.copy_lane_from(k, &src.episode, sk);
        if let (Some(l), Some(s)) = (self.rgd.as_mut(), src.rgd.as_ref()) {
            l.copy_lane_from(k, s, sk);
        }
        self.history.copy_lane_from(k, &src.history, sk);
    }

    /// Whether lane `k`'s state is finite.
    pub fn finite(&self, k: usize) -> bool {
        self.string.healthy(k)
            && self.noise.healthy(k)
            && self.formation.healthy(k)
            && self.cmd.healthy(k)
            && self.drive.healthy(k)
            && self.axial.healthy(k)
            && self.sensors.healthy(k)
            && self.sensed.healthy(k)
            && self.downhole.healthy(k)
            && self.episode.healthy(k)
            && self.rgd.as_ref().is_none_or(|l| l.healthy(k))
            && self.history.healthy(k)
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
            ]
            .iter()
            .all(|x| x.is_finite())
    }

    /// Hand lane `k` over from the warm-up's drive to the configured one without a bump.
    fn switch_on(&mut self, m: &EnvModel, k: usize, from: DriveMode) {
        let (omega_td, t_pipe) = if m.sensors.shared {
            (self.sensed.held_speed(k), self.sensed.held_torque(k))
        } else {
            (self.string.top_speed()[k], self.string.top_torque(m, k))
        };
        let err = self.cmd.omega_set[k] - omega_td;
        self.drive.switch_on(&m.drive, k, from, m.cfg.drive.mode, err, omega_td, t_pipe, m.sweep.dt);
        if m.sensors.shared && from != m.cfg.drive.mode && m.cfg.drive.mode == DriveMode::ZTorque {
            // Z-Torque's low-pass and high-pass start from the sensors' estimate (zero output)
            self.drive.hp_in_prev[k] = self.sensed.est[k];
            self.drive.est_lp[k] = self.sensed.est[k];
        }
    }

    /// The start of an FE step, shared by both bit models: the surface's measurements (the top
    /// speed and the pipe torque at the top) and the drive's torque on what its sensors read
    /// (the held samples with the shared sensors). Returns `(omega_td, t_pipe, tm)`.
    #[inline(always)]
    pub(super) fn drive_step(&mut self, m: &EnvModel, mode: DriveMode, gain: &[f64; L]) -> [[f64; L]; 3] {
        let dt = m.sweep.dt;
        let omega_td = self.string.top_speed();
        let mut t_pipe = [0.0; L];
        for k in 0..L {
            t_pipe[k] = self.string.top_torque(m, k);
        }
        let tm = if m.sensors.shared {
            let (w, t) = self.sensed.read();
            self.drive.torque(&m.drive, mode, gain, &self.cmd.omega_set, &w, &t, Some(&self.sensed.est), dt)
        } else {
            self.drive.torque(&m.drive, mode, gain, &self.cmd.omega_set, &omega_td, &t_pipe, None, dt)
        };
        [omega_td, t_pipe, tm]
    }

    /// The end of an FE step, shared by both bit models: the WOB lag, then (with the shared
    /// sensors) the sensors' sample of the surface speed, the motor torque `tm` and the WOB the
    /// surface reads (`surface_wob`; `None`: the lagged WOB, the paper bit's).
    #[inline(always)]
    pub(super) fn end_step(&mut self, m: &EnvModel, tm: &[f64; L], surface_wob: Option<&[f64; L]>) {
        self.axial.lag(m, &self.cmd);
        if m.sensors.shared {
            let wob = surface_wob.unwrap_or(&self.axial.wob);
            self.sensed.sample(m, &self.string, tm, wob, &mut self.sensors.rng, &self.sensors.scale);
        }
    }

    /// One FE step of all lanes with the paper's bit; accumulates into `acc`.
    #[inline(always)]
    fn fe_step(&mut self, m: &EnvModel, acc: &mut Acc<L>, mode: DriveMode, gain: &[f64; L], z: &[f64; L]) {
        let nb = m.n - 1;
        let dt = m.sweep.dt;
        let [omega_td, t_pipe, tm] = self.drive_step(m, mode, gain);
        // the bit torque besides friction, scaled by W/W_0
        let xi = self.noise.torque(m, z);
        let mut other = [0.0; L];
        for k in 0..L {
            let s = self.axial.wob[k] * m.inv_w0;
            let c = self.formation.cut_scale[k];
            other[k] = s * (cutting_torque(c * m.a, c * m.b, m.n_cut, self.string.state.q()[nb][k]) + xi[k]);
        }
        let v_free = {
            let (q, v, y) = self.string.state.parts_mut();
            m.sweep.forward(q, v, y, Some(&tm))
        };
        let g = m.sweep.g;
        let mut vbit = [0.0; L];
        let mut torque = [0.0; L];
        for k in 0..L {
            let u = self.string.state.v()[nb][k];
            let fr = &self.formation.fr[k];
            let normal = self.axial.wob[k] * m.r_b;
            let (t, u_next, st) = bit_law(m.law, fr, m.band, u, v_free[k], g, other[k], normal, self.string.stuck[k]);
            vbit[k] = u_next;
            torque[k] = t;
            self.string.stuck[k] = st;
        }
        {
            let (q, v, y) = self.string.state.parts_mut();
            m.sweep.back(q, v, y, vbit);
        }
        acc.add(&omega_td, &t_pipe, &tm, &vbit, &torque, &self.string.stuck, &self.axial.wob, dt, m);
        self.end_step(m, &tm, None);
    }

    /// One control interval of all lanes under the configured action interface; `actions`
    /// are clipped to [−1, 1], and entries beyond the interface's dimension are ignored
    /// (missing ones, `A` < the dimension, are 0). Returns each lane's interval report (with
    /// its reward).
    #[inline(always)]
    pub fn interval<const A: usize>(&mut self, m: &EnvModel, actions: &[[f64; A]; L]) -> [IntervalOut; L] {
        if m.rgd.is_some() {
            self.interval_of::<A, true>(m, actions)
        } else {
            self.interval_of::<A, false>(m, actions)
        }
    }

    /// [`EnvBlock::interval`] compiled for the SIMD path `path` (see [`Simd::run`]), with the
    /// paper bit's interval and the drag bit's as two functions of their own: the drag bit's
    /// code (its delay buffer, the axial sweep) never shares a function with the paper bit's hot
    /// loop, so that a change to one does not move the other's code generation (a change to the
    /// drag bit's delay buffer alone once cost the paper bit's 16-lane AVX-512 block a third of
    /// its speed at 256 envs; see docs/speed.md). The same operations either way: the same bits.
    #[inline(always)]
    pub fn interval_on<const A: usize>(
        &mut self,
        path: Simd,
        m: &EnvModel,
        actions: &[[f64; A]; L],
    ) -> [IntervalOut; L] {
        if m.rgd.is_some() {
            path.run(
                #[inline(always)]
                || self.interval_of::<A, true>(m, actions),
            )
        } else {
            path.run(
                #[inline(always)]
                || self.interval_of::<A, false>(m, actions),
            )
        }
    }

    /// [`EnvBlock::interval`] with the bit model fixed at compile time (`RGD`: the drag bit;
    /// it must agree with `m.rgd`).
    #[inline(always)]
    fn interval_of<const A: usize, const RGD: bool>(
        &mut self,
        m: &EnvModel,
        actions: &[[f64; A]; L],
    ) -> [IntervalOut; L] {
        // formation changes due at the start of this interval of the episode
        for k in 0..L {
            self.formation.apply_due(k, self.episode.intervals[k]);
        }
        let dim = m.cfg.action_interface.dim();
        let a: [Action; L] =
            std::array::from_fn(|k| std::array::from_fn(|j| if j < dim && j < A { actions[k][j] } else { 0.0 }));
        let out = self.interval_with::<RGD>(m, &a, m.cfg.drive.mode, m.cfg.action_interface);
        if self.history.kept() {
            let mut x = [0f32; OBS_ENTRIES_MAX];
            for (k, o) in out.iter().enumerate() {
                let d = self.history.dim;
                self.observe_newest(m, k, o, &mut x[..d]);
                self.history.push(k, &x[..d]);
            }
        }
        out
    }

    #[inline(always)]
    fn interval_with<const RGD: bool>(
        &mut self,
        m: &EnvModel,
        actions: &[Action; L],
        mode: DriveMode,
        interface: ActionInterface,
    ) -> [IntervalOut; L] {
        for k in 0..L {
            self.cmd.set(m, k, interface, &actions[k]);
        }
        // the lanes' own gains run the configured drive; another drive (a warm-up's) runs on its configured gain
        let gain = if mode == m.cfg.drive.mode { self.cmd.gain } else { [m.drive.warmup_gain(mode); L] };
        let mut acc = Acc::<L>::new();
        if m.sensors.shared {
            self.sensed.begin_interval();
        }
        // the noise: one Box–Muller pair per lane every second step of the interval
        // (pairs start afresh with each interval, so a lane's draws never depend on the batch)
        let noisy = m.white_amp > 0.0 || m.ou_innov > 0.0;
        let mut spare = [0.0; L];
        for s in 0..m.steps_per_interval {
            let z = if !noisy {
                [0.0; L]
            } else if s.is_multiple_of(2) {
                let (z, next) = self.noise.rng.normal_pair();
                spare = next;
                z
            } else {
                spare
            };
            if RGD {
                self.fe_step_rgd(m, &mut acc, mode, &gain, &z);
            } else {
                self.fe_step(m, &mut acc, mode, &gain, &z);
            }
        }
        let mut out = acc.finish(m);
        if m.sensors.shared {
            self.sensed.end_interval();
        }
        if RGD {
            self.finish_rgd(m, &acc, &mut out);
        }
        let w = &m.cfg.reward;
        for k in 0..L {
            let o = &mut out[k];
            let last = self.cmd.action[k];
            // (an entry beyond the interface's dimension is 0 in both, and adds +0)
            let da = (actions[k][0] - last[0]).powi(2)
                + (actions[k][1] - last[1]).powi(2)
                + (actions[k][2] - last[2]).powi(2);
            o.reward_rop = w.rop * o.rop_m_s / m.rop_max;
            o.reward_oscillation = -w.oscillation * acc.dev[k] / (m.steps_per_interval as f64 * m.cfg.speed_max_rad_s);
            o.reward_stick = -w.stick * o.stuck_fraction;
            o.reward_action_change = -w.action_change * da;
            o.reward = o.reward_rop + o.reward_oscillation + o.reward_stick + o.reward_action_change;
            o.speed_set_rad_s = self.cmd.omega_set[k];
            o.wob_set_n = self.cmd.wob_cmd[k];
            o.drive_gain = gain[k];
            self.cmd.action[k] = actions[k];
            self.episode.add(m, k, &acc, o);
        }
        self.downhole.record(m, &out, &mut self.sensors);
        if m.severity_window > 0 {
            // the steady-severity term, over the window that ends with this interval (at weight 0 it
            // is not computed, and the reward keeps its bits)
            for k in 0..L {
                let o = &mut out[k];
                o.reward_severity =
                    -w.severity * self.downhole.window_severity(k, m.severity_window, SEVERITY_REWARD_CAP);
                o.reward += o.reward_severity;
            }
        }
        self.sensors.draw(m);
        out
    }

    /// The observation of lane `k` after the interval `o` (see the Python docs and
    /// [`super::OBSERVATION_TABLE`]): this interval's entries, then (with
    /// `observation_history` = k > 1) the k − 1 before it, newest first.
    pub fn observe(&self, m: &EnvModel, k: usize, o: &IntervalOut, obs: &mut [f32]) {
        let d = m.cfg.observation.spec().entries.len().min(obs.len());
        let (newest, older) = obs.split_at_mut(d);
        self.observe_newest(m, k, o, newest);
        self.history.write_older(k, older);
    }

    /// The last interval's observation entries of lane `k` (one slot of the history).
    #[inline(always)]
    fn observe_newest(&self, m: &EnvModel, k: usize, o: &IntervalOut, obs: &mut [f32]) {
        let d = &self.downhole;
        // with the shared sensors, the interval statistics of what they read (and no noise on top)
        let sensed;
        let (o, noise) = if m.sensors.shared {
            let s = &self.sensed.stats[k];
            sensed = IntervalOut {
                surface_speed_mean: s[0],
                surface_speed_min: s[1],
                surface_speed_max: s[2],
                surface_torque_mean: s[3],
                surface_torque_min: s[4],
                surface_torque_max: s[5],
                wob: s[6],
                ..*o
            };
            (&sensed, &[0.0; 7])
        } else {
            (o, &self.sensors.noise[k])
        };
        let x = Measured {
            out: o,
            noise,
            action: [self.cmd.action[k][0], self.cmd.action[k][1]],
            downhole: [d.value[k], d.min[k], d.max[k]],
        };
        m.cfg.observation.spec().write(&m.cfg, &x, obs);
    }

    pub fn episode(&self, m: &EnvModel, k: usize) -> EpisodeOut {
        self.episode.out(m, k)
    }

    /// The friction and cutting-torque factor lane `k` drills with now.
    pub fn formation(&self, k: usize) -> (Friction, f64) {
        (self.formation.fr[k], self.formation.cut_scale[k])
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
    r.validate(m.warmup_intervals, m.cfg.control_interval_s)?;
    let (s0, s1) = m.cfg.sensor_noise_scale_range;
    crate::check::within(
        "sensor_noise_scale",
        r.sensor_noise_scale,
        s0,
        s1,
        "-, within the config's sensor_noise_scale_range",
    )?;
    let n_warm = r.warmup_intervals.unwrap_or(m.warmup_intervals);
    let mut b = EnvBlock::<1>::try_new(m)?;
    b.rest_lane(m, 0, r);
    // the warm-up commands through the set-points, whatever the episode's interface
    let a = [[r.warm_action[0], r.warm_action[1], 0.0]];
    let mut last = IntervalOut::default();
    let every = (CANCEL_CHECK_STEPS / m.steps_per_interval).max(1);
    for i in 0..n_warm {
        if i % every == 0 {
            cancelled(cancel)?;
        }
        // the two bit models in functions of their own, as in `interval_on`
        last = if m.rgd.is_some() {
            m.simd.run(
                #[inline(always)]
                || b.interval_with::<true>(m, &a, r.warmup_drive, ActionInterface::SetPoint),
            )[0]
        } else {
            m.simd.run(
                #[inline(always)]
                || b.interval_with::<false>(m, &a, r.warmup_drive, ActionInterface::SetPoint),
            )[0]
        };
    }
    if n_warm == 0 {
        // at rest: what the sensors read before anything moves
        last = IntervalOut {
            wob: b.axial.wob[0],
            mse_pa: f64::INFINITY,
            speed_set_rad_s: b.cmd.omega_set[0],
            wob_set_n: b.cmd.wob_cmd[0],
            drive_gain: b.cmd.gain[0],
            ..Default::default()
        };
    }
    b.switch_on(m, 0, r.warmup_drive);
    b.cmd.action[0] = m.start_action(r.warm_action);
    if !b.healthy(0, &last) {
        return Err(Error::Diverged { time_s: m.cfg.warmup_s, detail: "non-finite state in the warm-up".into() });
    }
    b.episode.clear(0);
    if b.history.kept() {
        // the history starts as the first observation repeated
        let mut x = [0f32; OBS_ENTRIES_MAX];
        let d = b.history.dim;
        b.observe_newest(m, 0, &last, &mut x[..d]);
        b.history.fill(0, &x[..d]);
    }
    Ok((b, last))
}
