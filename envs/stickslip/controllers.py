"""Baseline controllers with the interface of a trained agent.

A controller is a policy (observation in, action out, SB3's ``predict``
signature) and the top-drive mode the environment runs under it. The
industrial stick-slip controllers act inside the top drive at the FE rate
(:class:`stickslip.TopDrive`); as policies they hold a fixed set-point.

| name | drive | action |
|---|---|---|
| ``fixed`` | ``stiff_pi`` | a fixed surface speed and WOB |
| ``stiff_pi`` | ``stiff_pi`` (K_p = 50 ζ, K_i = 5 J_td) | fixed set-point (the same as ``fixed``) |
| ``soft_speed`` | SoftSpeed/SoftTorque PI (K_p = ζ, K_i = (2π f_t)² J_td) | fixed set-point |
| ``z_torque`` | Z-Torque (κ = 0.25, 20 s high-pass) | fixed set-point |
| ``torque_feedback`` | torque feedback / STRS (k = 0.25, 5 s mean) | fixed set-point |

:func:`fixed_sweep` gives a grid of fixed settings.

Two stateful baselines act through the set-point itself, as a driller does (each keeps
a state per environment: call ``reset(n_envs)`` at the start of every batch of episodes):
:class:`StartupSchedule` (the start-up procedure: target speed at once, minimum WOB,
then a linear WOB ramp; open loop) and :class:`DrillerRule` (the rule of thumb on the
surface torque: on stick-slip raise the speed and slack off weight, then creep the
weight back).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, TypeGuard

import numpy as np
from numpy.typing import NDArray

from . import _native
from .env import DRIVE_MODES, DriveMode, EnvConfig, TopDrive

__all__ = ["FixedSetting", "StartupSchedule", "DrillerRule", "Controller", "BASELINES", "baseline", "fixed_sweep"]


class FixedSetting:
    """A policy that always commands the same action (a point of the action box)."""

    def __init__(self, action: Any) -> None:
        a = np.asarray(action, dtype=np.float32).reshape(-1)
        if a.shape != (2,) or not np.all(np.isfinite(a)) or np.any(np.abs(a) > 1):
            raise ValueError(f"action = {action!r} is invalid: must be 2 finite numbers in [-1, 1]")
        self.action = a

    @classmethod
    def at(cls, config: EnvConfig, speed_rad_s: float, wob_n: float) -> FixedSetting:
        """The fixed setting commanding ``speed_rad_s`` (rad/s) and ``wob_n`` (N)."""
        return cls(config.action_for(speed_rad_s, wob_n))

    def predict(
        self,
        observation: NDArray[np.float32],
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], None]:
        obs = np.asarray(observation)
        if obs.ndim == 1:
            return self.action.copy(), None
        return np.tile(self.action, (obs.shape[0], 1)), None

    def __repr__(self) -> str:
        return f"FixedSetting({self.action.tolist()})"


@dataclass(frozen=True)
class Controller:
    """A named policy and the top-drive mode it runs with."""

    name: str
    policy: Any
    """Anything with ``predict(obs, deterministic=True) -> (actions, state)``: an SB3 model or a baseline."""
    drive_mode: DriveMode = "stiff_pi"
    drive: dict[str, float] = dataclasses.field(default_factory=dict)
    """Tuned :class:`~stickslip.TopDrive` fields (e.g. ``{"feedback_gain": 0.5}``)."""

    def __post_init__(self) -> None:
        if self.drive_mode not in DRIVE_MODES:
            raise ValueError(f"drive_mode = {self.drive_mode!r}: must be one of {DRIVE_MODES}")
        allowed = drive_fields(self.drive_mode)
        bad = sorted(set(self.drive) - allowed)
        if bad:
            raise ValueError(f"{self.name}: drive field(s) {bad} are not read by drive mode {self.drive_mode!r} "
                             f"(its fields: {sorted(allowed)}; stickslip._native.DRIVE_MODE_TABLE)")

    def config(self, base: EnvConfig) -> EnvConfig:
        """``base`` with this controller's drive mode and drive fields; a baseline of this module
        (:class:`FixedSetting`, :class:`StartupSchedule`, :class:`DrillerRule`) commands set-points,
        so it runs under ``action_interface="set_point"`` whatever ``base`` has."""
        if isinstance(self.policy, (FixedSetting, _StatefulPolicy)) and base.action_interface != "set_point":
            base = dataclasses.replace(base, action_interface="set_point")
        if base.drive.mode == self.drive_mode and not self.drive:
            return base
        return dataclasses.replace(base, drive=dataclasses.replace(base.drive, mode=self.drive_mode, **self.drive))


def drive_mode_spec(mode: str) -> dict[str, Any]:
    """The row of ``stickslip._native.DRIVE_MODE_TABLE`` of a drive mode (its gains and tuning
    parameters with their ranges); ValueError for an unknown mode."""
    for spec in _native.DRIVE_MODE_TABLE:
        if spec["name"] == mode:
            return dict(spec)
    raise ValueError(f"unknown drive mode {mode!r}: must be one of {DRIVE_MODES}")


def drive_fields(mode: str) -> frozenset[str]:
    """The :class:`~stickslip.TopDrive` fields (besides ``mode``) that drive mode ``mode`` reads,
    from ``DRIVE_MODE_TABLE``: its own gains and tuning parameters, the stiff PI's gains if it
    runs the stiff PI, and the fields no mode owns (the drive's inertia, torque limit, ...)."""
    owned = {p["field"]: s for s in _native.DRIVE_MODE_TABLE for p in s["gains"] + s["tuning"]}
    spec = drive_mode_spec(mode)
    stiff = drive_mode_spec("stiff_pi")
    mine = {p["field"] for p in spec["gains"] + spec["tuning"]}
    if spec["inner_stiff_pi"]:
        mine |= {p["field"] for p in stiff["gains"]}
    shared = {f.name for f in dataclasses.fields(TopDrive)} - {"mode"} - set(owned)
    return frozenset(mine | shared)


#: The baseline names: fixed speed and WOB under the stiff drive, and each top-drive mode.
BASELINES: tuple[str, ...] = ("fixed",) + DRIVE_MODES


def _is_drive_mode(name: str) -> TypeGuard[DriveMode]:
    return name in DRIVE_MODES


def baseline(name: str, config: EnvConfig, action: Any = None, speed_rad_s: float | None = None, wob_n: float | None = None) -> Controller:
    """The baseline ``name`` at a fixed set-point: ``action`` in [−1, 1]², or
    ``speed_rad_s`` and ``wob_n``; default the middle of the action box."""
    if name not in BASELINES:
        raise ValueError(f"unknown baseline {name!r}: must be one of {BASELINES}")
    if action is None:
        if (speed_rad_s is None) != (wob_n is None):
            raise ValueError("give both speed_rad_s and wob_n, or an action")
        if speed_rad_s is not None and wob_n is not None:  # both given or neither (checked above)
            pol = FixedSetting.at(config, speed_rad_s, wob_n)
        else:
            pol = FixedSetting([0.0, 0.0])
    else:
        pol = FixedSetting(action)
    mode: DriveMode = name if _is_drive_mode(name) else "stiff_pi"  # "fixed" runs the stiff drive
    return Controller(name, pol, mode)


def fixed_sweep(config: EnvConfig, n_speed: int = 5, n_wob: int = 5) -> list[Controller]:
    """Fixed settings on an ``n_speed × n_wob`` grid over the action box (stiff drive)."""
    if n_speed < 1 or n_wob < 1:
        raise ValueError(f"n_speed = {n_speed}, n_wob = {n_wob} are invalid: must be >= 1")
    out = []
    for a in np.linspace(-1, 1, n_speed) if n_speed > 1 else [0.0]:
        for b in np.linspace(-1, 1, n_wob) if n_wob > 1 else [0.0]:
            s, w = config.setpoints((a, b))
            out.append(Controller(f"fixed {s:.1f} rad/s {w / 1e3:.0f} kN", FixedSetting([a, b]), "stiff_pi"))
    return out


def _finite(name: str, value: Any, lo: float, hi: float = float("inf"), unit: str = "") -> float:
    """``value`` as a float, checked finite and in [lo, hi]; ValueError naming ``name`` otherwise."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = float("nan")
    if not (np.isfinite(v) and lo <= v <= hi):
        rng = f"[{lo:g}, {hi:g}]" if np.isfinite(hi) else f">= {lo:g}"
        raise ValueError(f"{name} = {value!r} is invalid: must be a finite number {rng}{unit}")
    return v


def _check_config(config: Any) -> EnvConfig:
    if not isinstance(config, EnvConfig):
        raise TypeError(f"config must be a stickslip.EnvConfig, got {config!r}")
    return config


class _StatefulPolicy:
    """Shared machinery of the stateful baselines: per-environment state, SB3's ``predict``.

    :meth:`reset` (``n_envs`` environments, all at the start of an episode) is called by the
    evaluation loop before every batch of episodes; without it the first :meth:`predict`
    sets up as many environments as it gets observations. ``episode_start`` (SB3's
    recurrent-policy argument: a bool per environment) restarts the flagged environments.
    """

    config: EnvConfig
    n_envs: int | None = None
    """The number of environments the state is kept for (None before the first reset)."""

    def reset(self, n_envs: int) -> None:
        """Restart the state of ``n_envs`` environments (all at the start of an episode)."""
        if isinstance(n_envs, bool) or not isinstance(n_envs, (int, np.integer)) or n_envs < 1:
            raise ValueError(f"n_envs = {n_envs!r} is invalid: must be an integer >= 1")
        self.n_envs = int(n_envs)
        self._init_state(self.n_envs)

    def _init_state(self, n: int) -> None:
        raise NotImplementedError

    def _restart(self, mask: NDArray[np.bool_]) -> None:
        raise NotImplementedError

    def _step(self, obs: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """One control interval: (surface speed set-points rad/s, WOB commands N), one per env."""
        raise NotImplementedError

    def predict(
        self,
        observation: NDArray[np.float32],
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], None]:
        """The actions for one control interval (``config.control_interval_s``); advances the state.

        ``observation``: ``(n_envs, d)`` or a single ``(d,)``; returns ``(n_envs, 2)`` or ``(2,)``
        actions in [−1, 1]². ``state`` and ``deterministic`` are ignored (always deterministic).
        """
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        if single:
            obs = obs[None, :]
        if obs.ndim != 2 or obs.shape[1] < 7:
            raise ValueError(
                f"observation of shape {np.shape(observation)} is invalid: must be (d,) or (n_envs, d) with d >= 7"
            )
        n = obs.shape[0]
        if self.n_envs is None:
            self.reset(n)
        elif n != self.n_envs:
            raise ValueError(f"observation has {n} environments but the policy was reset for {self.n_envs}: call reset({n})")
        if episode_start is not None:
            mask = np.broadcast_to(np.asarray(episode_start, dtype=np.bool_).reshape(-1), (n,))
            if mask.any():
                self._restart(mask.copy())
        speed, wob = self._step(obs)
        c = self.config
        s0, s1, w0, w1 = c.speed_min_rad_s, c.speed_max_rad_s, c.wob_min_n, c.wob_max_n
        raw = np.stack([2 * (speed - s0) / (s1 - s0) - 1, 2 * (wob - w0) / (w1 - w0) - 1], axis=1)
        act: NDArray[np.float32] = np.clip(raw, -1.0, 1.0).astype(np.float32)
        return (act[0] if single else act), None


class StartupSchedule(_StatefulPolicy):
    """The drillers' start-up procedure, open loop (time-based, one step counter per environment).

    From the first control interval command the target surface speed ``speed_rad_s`` (rad/s)
    with the WOB at ``config.wob_min_n``; hold that minimum WOB for ``wob_delay_s`` (s), then
    ramp the WOB command linearly to ``wob_n`` (N) over ``wob_ramp_s`` (s), then hold it. At the
    k-th call after :meth:`reset` (time t = k·``control_interval_s``) the WOB command is

    ``wob_min_n + (wob_n − wob_min_n)·clip((t − wob_delay_s)/wob_ramp_s, 0, 1)``

    (a step at ``wob_delay_s`` when ``wob_ramp_s`` = 0). The observation is not used.
    """

    def __init__(
        self, config: EnvConfig, speed_rad_s: float, wob_n: float, wob_delay_s: float = 10.0, wob_ramp_s: float = 30.0
    ) -> None:
        self.config = c = _check_config(config)
        self.speed_rad_s = _finite("speed_rad_s", speed_rad_s, c.speed_min_rad_s, c.speed_max_rad_s, " rad/s")
        self.wob_n = _finite("wob_n", wob_n, c.wob_min_n, c.wob_max_n, " N")
        self.wob_delay_s = _finite("wob_delay_s", wob_delay_s, 0.0, unit=" s")
        self.wob_ramp_s = _finite("wob_ramp_s", wob_ramp_s, 0.0, unit=" s")

    def _init_state(self, n: int) -> None:
        self.steps = np.zeros(n, np.int64)

    def _restart(self, mask: NDArray[np.bool_]) -> None:
        self.steps[mask] = 0

    def wob_at(self, t_s: NDArray[np.floating] | float) -> NDArray[np.float64]:
        """The WOB command (N) at ``t_s`` seconds after the start."""
        t = np.asarray(t_s, dtype=np.float64)
        w0 = self.config.wob_min_n
        if self.wob_ramp_s > 0:
            frac = np.clip((t - self.wob_delay_s) / self.wob_ramp_s, 0.0, 1.0)
        else:
            frac = (t >= self.wob_delay_s).astype(np.float64)
        return np.asarray(w0 + (self.wob_n - w0) * frac)

    def _step(self, obs: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        t = self.steps.astype(np.float64) * self.config.control_interval_s
        self.steps += 1
        return np.full(len(t), self.speed_rad_s), self.wob_at(t)

    def __repr__(self) -> str:
        return (f"StartupSchedule(speed_rad_s={self.speed_rad_s}, wob_n={self.wob_n}, "
                f"wob_delay_s={self.wob_delay_s}, wob_ramp_s={self.wob_ramp_s})")


class DrillerRule(_StatefulPolicy):
    """The driller's rule of thumb against stick-slip, on surface data only.

    As a driller would put it: *"Start at the planned RPM and weight. Watch the torque
    gauge: if it swings by more than 30 % of its reading over about ten seconds, the
    string is stick-slipping — pick up 15 rpm and slack off 50 kN of weight, then give it
    ten seconds to settle before you touch anything again. Once the torque has been
    steady for twenty seconds, put the weight back on 10 kN at a time (and ease the RPM
    back toward plan) every ten seconds, as long as it stays steady."*

    As a rule (``dt`` = ``config.control_interval_s``; one :meth:`predict` call = one interval):

    * Detection: the interval-mean surface torque (observation index 3 × ``drive.torque_limit_nm``)
      is kept over a sliding window of ``window_s`` (s; longer than a stick-slip period of
      4–12 s), restarted at every change of the set-point so that only the response to the
      current set-point is judged. With a full window, stick-slip is detected when the swing
      (max − min) of the ``smooth_s`` (s) moving averages of the window, relative to the
      window's mean |torque|, exceeds ``threshold`` (:attr:`swing`). The moving average
      (default 1 s, short beside the stick-slip period) averages the sensor noise: with white
      noise of 300 N·m on each interval mean, the raw peak-to-peak of 100 intervals is about
      1.5 kN, over 10 % of the ~12 kN torque at low WOB, and would read as stick-slip.
      The default ``threshold`` of 0.3 sits between what was measured on
      ``stickslip/RealisticSensing-v0`` (1 s averages, 10 s window): developed stick-slip
      swings by 0.6–1.0, smooth drilling by under 0.1 (noise, down to 100 kN), and the
      ring-down after a set-point change at 15 rad/s and 100–150 kN by 0.15–0.25 (a
      threshold of 0.15 backs off on those and never creeps back).
    * Back-off: on detection, once ``hold_s`` (s) have passed since the last change, raise the
      speed set-point by ``speed_step_rad_s`` (rad/s, capped at ``speed_max_rad_s``) and lower the
      WOB command by ``wob_step_n`` (N, floored at ``wob_min_n``).
    * Creep back: with a full window and no stick-slip detected for ``quiet_s`` (s) and
      ``hold_s`` since the last change, raise the WOB by ``wob_creep_n`` (N) toward ``wob_n`` and
      move the speed by ``speed_creep_rad_s`` (rad/s) toward ``speed_rad_s``.
    * Start at the target set-point (``speed_rad_s``, ``wob_n``).

    Only observation indices 0–6 are read (works with any ``observation`` mode). Since the
    window restarts at every change, decisions come at most every max(``hold_s``, ``window_s``).
    """

    def __init__(
        self,
        config: EnvConfig,
        speed_rad_s: float,
        wob_n: float,
        window_s: float = 10.0,
        threshold: float = 0.3,
        speed_step_rad_s: float = 1.5,
        wob_step_n: float = 5.0e4,
        hold_s: float = 10.0,
        quiet_s: float = 20.0,
        wob_creep_n: float = 1.0e4,
        speed_creep_rad_s: float = 0.3,
        smooth_s: float = 1.0,
    ) -> None:
        self.config = c = _check_config(config)
        dt = c.control_interval_s
        ds, dw = c.speed_max_rad_s - c.speed_min_rad_s, c.wob_max_n - c.wob_min_n
        self.speed_rad_s = _finite("speed_rad_s", speed_rad_s, c.speed_min_rad_s, c.speed_max_rad_s, " rad/s")
        self.wob_n = _finite("wob_n", wob_n, c.wob_min_n, c.wob_max_n, " N")
        self.window_s = _finite("window_s", window_s, 2 * dt, unit=" s (two control intervals or more)")
        self.threshold = _finite("threshold", threshold, 1e-6, unit=" (a fraction of the mean torque, > 0)")
        self.speed_step_rad_s = _finite("speed_step_rad_s", speed_step_rad_s, 0.0, ds, " rad/s")
        self.wob_step_n = _finite("wob_step_n", wob_step_n, 0.0, dw, " N")
        self.hold_s = _finite("hold_s", hold_s, 0.0, unit=" s")
        self.quiet_s = _finite("quiet_s", quiet_s, 0.0, unit=" s")
        self.wob_creep_n = _finite("wob_creep_n", wob_creep_n, 0.0, dw, " N")
        self.speed_creep_rad_s = _finite("speed_creep_rad_s", speed_creep_rad_s, 0.0, ds, " rad/s")
        self._window = max(2, int(round(self.window_s / dt)))
        self.smooth_s = _finite("smooth_s", smooth_s, 0.0, self.window_s / 2, " s (at most half of window_s)")
        self._smooth = min(max(1, int(round(self.smooth_s / dt))), self._window // 2)
        self._hold = int(round(self.hold_s / dt))
        self._quiet = int(round(self.quiet_s / dt))

    def _init_state(self, n: int) -> None:
        self.speed = np.full(n, self.speed_rad_s)  # The current speed set-point per environment, rad/s.
        self.wob = np.full(n, self.wob_n)  # The current WOB command per environment, N.
        self.torque = np.zeros((n, self._window))  # The interval-mean surface torques since the last change (a ring), N·m.
        self.filled = np.zeros(n, np.int64)  # Intervals recorded since the last change.
        self.since_change = np.zeros(n, np.int64)  # Intervals since the last change of the set-point.
        self.since_slip = np.zeros(n, np.int64)  # Intervals since stick-slip was last detected (or the start).
        self.detected = np.zeros(n, np.bool_)  # Whether the last call detected stick-slip.
        self.swing = np.zeros(n)  # The last relative torque swing (0 until the window is full).

    def _restart(self, mask: NDArray[np.bool_]) -> None:
        self.speed[mask] = self.speed_rad_s
        self.wob[mask] = self.wob_n
        self.torque[mask] = 0.0
        self.filled[mask] = 0
        self.since_change[mask] = 0
        self.since_slip[mask] = 0
        self.detected[mask] = False
        self.swing[mask] = 0.0

    def _swing(self) -> NDArray[np.float64]:
        """(max − min)/|mean| of the window's ``smooth_s`` moving averages, per environment (0 until full)."""
        w, k = self._window, self._smooth
        order = (self.filled[:, None] + np.arange(w)[None, :]) % w  # oldest first (the ring is full)
        x = np.take_along_axis(self.torque, order, axis=1)
        cs = np.cumsum(np.concatenate([np.zeros((len(x), 1)), x], axis=1), axis=1)
        avg = (cs[:, k:] - cs[:, :-k]) / k
        mean = np.abs(x.mean(axis=1))
        out = (avg.max(axis=1) - avg.min(axis=1)) / np.maximum(mean, 1.0)  # 1 N·m: no division by 0
        return np.where(self.filled >= w, out, 0.0)

    def _step(self, obs: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        c = self.config
        n, w = obs.shape[0], self._window
        rows = np.arange(n)
        self.torque[rows, self.filled % w] = obs[:, 3] * c.drive.torque_limit_nm
        self.filled += 1
        self.since_change += 1
        self.since_slip += 1
        full = self.filled >= w
        self.swing = self._swing()
        slip = full & (self.swing > self.threshold)
        self.detected = slip
        self.since_slip[slip] = 0
        ready = self.since_change >= self._hold
        off_target = (self.wob != self.wob_n) | (self.speed != self.speed_rad_s)
        back_off = slip & ready
        creep = full & ~slip & ready & (self.since_slip >= self._quiet) & off_target
        speed, wob = self.speed.copy(), self.wob.copy()
        speed[back_off] = np.minimum(speed[back_off] + self.speed_step_rad_s, c.speed_max_rad_s)
        wob[back_off] = np.maximum(wob[back_off] - self.wob_step_n, c.wob_min_n)
        wob[creep] = np.minimum(wob[creep] + self.wob_creep_n, self.wob_n)  # the WOB never exceeds wob_n
        ds = np.clip(self.speed_rad_s - speed[creep], -self.speed_creep_rad_s, self.speed_creep_rad_s)
        speed[creep] = speed[creep] + ds
        changed = (speed != self.speed) | (wob != self.wob)
        self.speed, self.wob = speed, wob
        self.filled[changed] = 0
        self.torque[changed] = 0.0
        self.since_change[changed] = 0
        return speed.copy(), wob.copy()

    def __repr__(self) -> str:
        return (f"DrillerRule(speed_rad_s={self.speed_rad_s}, wob_n={self.wob_n}, window_s={self.window_s}, "
                f"threshold={self.threshold}, speed_step_rad_s={self.speed_step_rad_s}, wob_step_n={self.wob_step_n}, "
                f"hold_s={self.hold_s}, quiet_s={self.quiet_s}, wob_creep_n={self.wob_creep_n}, "
                f"speed_creep_rad_s={self.speed_creep_rad_s}, smooth_s={self.smooth_s})")
