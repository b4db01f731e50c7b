"""The drive modes (issue 3): every mode runs, stiff PI tracks its set point.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from stickslip import DrillStringEnv, EnvConfig, TopDrive
from stickslip.env import DRIVE_MODES

from _helpers import EPISODE_INFO, rollout

# ---------------------------------------------------------------- 13. drive modes


@pytest.mark.parametrize("mode", DRIVE_MODES)
def test_drive_modes_run_and_stiff_pi_tracks_the_set_point(mode):
    cfg = EnvConfig(drive=TopDrive(mode=mode), episode_s=30.0)
    env = DrillStringEnv(cfg)
    action = np.array([-0.5, 0.5], np.float32)  # 6 rad/s, 400 kN: stick-slip
    env.reset(seed=0)
    obs_l, infos = [], []
    for _ in range(cfg.max_episode_steps):
        obs, r, term, trunc, info = env.step(action)
        assert math.isfinite(r) and np.all(np.isfinite(obs))
        obs_l.append(obs)
        infos.append(info)
    assert trunc
    assert all(math.isfinite(infos[-1][k]) for k in EPISODE_INFO)
    speed = np.array([i["surface_speed_rad_s"] for i in infos])
    assert np.all(np.isfinite(speed))
    target, wob = cfg.setpoints(action)
    assert (target, wob) == pytest.approx((6.0, 4.0e5))
    assert infos[-1]["wob_n"] == pytest.approx(wob, rel=1e-6)  # the 1 s lag has settled
    last_10s = speed[-int(10.0 / cfg.control_interval_s) :]
    if mode == "stiff_pi":
        assert abs(last_10s.mean() / target - 1) < 0.03
    else:
        ref = DrillStringEnv(dataclasses.replace(cfg, drive=TopDrive(mode="stiff_pi")))
        ref_obs, *_ = rollout(ref, 0, np.repeat(action[None], cfg.max_episode_steps, 0))
        assert not np.array_equal(np.array(obs_l), ref_obs[1:])  # the mode changes the dynamics
