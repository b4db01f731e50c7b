"""The observation variants (issue 3): the surface observation, the downhole channel's
delay and period.
"""

from __future__ import annotations

import numpy as np

from stickslip import DrillStringEnv
from stickslip.vector import DrillStringVectorEnv

from _helpers import FAST, FAST_STEPS, random_actions, rollout

# ---------------------------------------------------------------- 12. observation variants


def test_surface_observation():
    env = DrillStringEnv(observation="surface", **FAST)
    assert env.observation_space.shape == (9,) and env.config.obs_dim == 9
    full = DrillStringEnv(**FAST)
    acts = random_actions(7, FAST_STEPS)
    so, sr, _, _ = rollout(env, 2, acts)
    fo, fr, _, _ = rollout(full, 2, acts)
    assert so.shape == (FAST_STEPS + 1, 9)
    assert np.array_equal(so, fo[:, :9]) and np.array_equal(sr, fr)  # the same physics, one channel less
    venv = DrillStringVectorEnv(3, observation="surface", **FAST)
    assert venv.single_observation_space.shape == (9,) and venv.reset(seed=0)[0].shape == (3, 9)


def test_downhole_delay_shifts_the_channel_by_whole_intervals():
    acts = random_actions(8, FAST_STEPS)
    o0, r0, i0, _ = rollout(DrillStringEnv(**FAST), 5, acts)
    o5, r5, i5, _ = rollout(DrillStringEnv(downhole_delay_s=0.5, **FAST), 5, acts)
    assert np.array_equal(o0[:, :9], o5[:, :9]) and np.array_equal(r0, r5)  # the delay changes only channel 9
    # without delay channel 9 is the interval's mean bit speed, normalised
    bit = np.array([i["bit_speed_rad_s"] for i in i0])
    assert np.array_equal(o0[:, 9], (bit / 15.0).astype(np.float32))
    # with 0.5 s delay it is the value of 5 intervals earlier (index 0: the reset observation)
    assert np.array_equal(o5[5:, 9], o0[:-5, 9])
    assert not np.array_equal(o5[:, 9], o0[:, 9])


def test_downhole_period_averages_and_holds():
    acts = random_actions(9, FAST_STEPS)
    o, _, infos, _ = rollout(DrillStringEnv(downhole_period_s=0.3, **FAST), 5, acts)
    ch = o[:, 9].astype(float) * 15.0
    bit = np.array([i["bit_speed_rad_s"] for i in infos])
    changes = np.flatnonzero(np.diff(ch) != 0) + 1
    assert len(changes) >= 10 and np.all(np.diff(changes) % 3 == 0)  # updates every 3rd interval
    for k in range(4, FAST_STEPS + 1):
        # the mean over the last completed 3-interval period (at most 2 intervals old)
        assert any(abs(ch[k] - bit[j - 2 : j + 1].mean()) < 1e-5 * max(1.0, abs(ch[k])) for j in (k, k - 1, k - 2)), k
