"""Spaces and episode structure of the Gymnasium env (issue 3): a whole default episode,
the episode length from ``episode_s`` and through ``make`` / ``make_vec``.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from stickslip import DrillStringEnv
from stickslip.env import INFO_KEYS, OBS_BOUND

from _helpers import EPISODE_INFO, FAST, FAST_STEPS, ID, random_actions, rollout

# ---------------------------------------------------------------- 3. spaces and episodes


def test_spaces_types_and_a_whole_default_episode():
    env = gym.make(ID)
    a_sp, o_sp = env.action_space, env.observation_space
    assert isinstance(a_sp, spaces.Box) and a_sp.dtype == np.float32 and a_sp.shape == (2,)
    assert np.all(a_sp.low == -1.0) and np.all(a_sp.high == 1.0)
    assert isinstance(o_sp, spaces.Box) and o_sp.dtype == np.float32 and o_sp.shape == (10,)
    assert np.all(o_sp.low == -OBS_BOUND) and np.all(o_sp.high == OBS_BOUND)

    a_sp.seed(1)
    obs, info = env.reset(seed=1)
    assert obs.dtype == np.float32 and obs.shape == o_sp.shape and o_sp.contains(obs)
    # the warm-up setting is drawn from the documented ranges and is the "last action"
    cfg = env.unwrapped.config
    warm = info["warm_action"]
    assert cfg.warmup_speed_action[0] <= warm[0] <= cfg.warmup_speed_action[1]
    assert cfg.warmup_wob_action[0] <= warm[1] <= cfg.warmup_wob_action[1]
    assert np.array_equal(obs[7:9], warm.astype(np.float32))

    infos = []
    for t in range(1, 601):
        obs, reward, terminated, truncated, info = env.step(a_sp.sample())
        infos.append(info)
        assert obs.dtype == np.float32 and obs.shape == (10,) and o_sp.contains(obs), t
        assert type(reward) is float and math.isfinite(reward)
        assert type(terminated) is bool and type(truncated) is bool
        assert terminated is False
        assert truncated is (t == 600), t
        for k in INFO_KEYS:
            v = info[k]
            assert isinstance(v, float), k
            if k == "mse_pa":
                assert v > 0 and not math.isnan(v)  # inf when the bit did not advance
            else:
                assert math.isfinite(v), k
        assert info["action_clipped"] == 0  # samples of the space are never clipped
        if t < 600:
            assert not any(k.startswith("episode_") for k in info)
    last = infos[-1]
    for k in EPISODE_INFO:
        assert isinstance(last[k], float) and math.isfinite(last[k]), k
    # the episode metrics agree with the per-step infos of the metrics window
    infos = infos[int(round(cfg.metrics_start_s / cfg.control_interval_s)):]
    bit = np.array([i["bit_speed_rad_s"] for i in infos])
    assert last["episode_severity_index_range"] == pytest.approx(2 * last["episode_severity_index"])
    assert last["episode_bit_speed_mean_rad_s"] == pytest.approx(bit.mean(), rel=1e-9)
    assert last["episode_bit_speed_min_rad_s"] == min(i["bit_speed_min_rad_s"] for i in infos)
    assert last["episode_bit_speed_max_rad_s"] == max(i["bit_speed_max_rad_s"] for i in infos)
    span = last["episode_bit_speed_max_rad_s"] - last["episode_bit_speed_min_rad_s"]
    assert last["episode_severity_index"] == pytest.approx(span / (2 * bit.mean()), rel=1e-9)
    assert last["episode_stick_fraction"] == pytest.approx(np.mean([i["stuck_fraction"] for i in infos]), abs=1e-12)
    depth = sum(i["rop_m_s"] * cfg.control_interval_s for i in infos)
    assert last["episode_depth_m"] == pytest.approx(depth, rel=1e-9)
    assert last["episode_mean_rop_m_s"] == pytest.approx(depth / (cfg.episode_s - cfg.metrics_start_s), rel=1e-9)
    # the raw env refuses to step past its end
    with pytest.raises(RuntimeError):
        env.unwrapped.step(np.zeros(2, np.float32))
    env.close()


def test_episode_length_follows_episode_s():
    env = DrillStringEnv(**FAST)
    assert env.config.max_episode_steps == FAST_STEPS
    obs, rew, infos, flags = rollout(env, 0, random_actions(0, 200))
    assert len(rew) == FAST_STEPS
    assert not flags[:, 0].any() and flags[:-1, 1].sum() == 0 and flags[-1, 1]
    assert set(EPISODE_INFO) <= set(infos[-1])


# ---------------------------------------------------------------- episode length through make / make_vec


@pytest.mark.parametrize(
    "kwargs, steps",
    [
        pytest.param(dict(max_episode_steps=100), 100, id="max_episode_steps=100"),
        pytest.param(dict(episode_s=5.0, metrics_start_s=0.0), 50, id="episode_s=5"),
        pytest.param(dict(max_episode_steps=1000), 600, id="max_episode_steps=1000 (episode_s rules)"),
    ],
)
def test_make_and_make_vec_agree_on_the_episode_length(kwargs, steps):
    def length_single():
        env = gym.make(ID, warmup_s=5.0, **kwargs)
        env.reset(seed=0)
        for t in range(1, 2000):
            if env.step(np.zeros(2, np.float32))[3]:
                return t

    def length_vector():
        venv = gym.make_vec(ID, num_envs=2, warmup_s=5.0, **kwargs)
        venv.reset(seed=0)
        for t in range(1, 2000):
            if venv.step(np.zeros((2, 2), np.float32))[3].all():
                return t

    assert length_single() == steps
    assert length_vector() == steps


def test_make_with_shorter_time_limit_reports_episode_metrics():
    env = gym.make(ID, max_episode_steps=100, warmup_s=5.0, metrics_start_s=5.0)
    env.reset(seed=0)
    for _ in range(100):
        *_, trunc, info = env.step(np.zeros(2, np.float32))
    assert trunc
    # documented: the outer TimeLimit ended the episode, so the metrics come from the env
    assert not set(EPISODE_INFO) & set(info)
    m = env.unwrapped.episode_metrics()
    assert set(EPISODE_INFO) <= set(m) and all(np.isfinite(m[k]) for k in EPISODE_INFO)
