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
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, TypeGuard

import numpy as np
from numpy.typing import NDArray

from .env import DRIVE_MODES, DriveMode, EnvConfig

__all__ = ["FixedSetting", "Controller", "BASELINES", "baseline", "fixed_sweep"]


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

    def config(self, base: EnvConfig) -> EnvConfig:
        """``base`` with this controller's drive mode."""
        if base.drive.mode == self.drive_mode:
            return base
        return dataclasses.replace(base, drive=dataclasses.replace(base.drive, mode=self.drive_mode))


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
