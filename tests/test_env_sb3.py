"""The SB3 VecEnv adapter (issue 3): seeding, same-step reset, agreement with the
Gymnasium vector env and VecMonitor, the abstract methods.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from stickslip import DrillStringEnv
from stickslip.env import INFO_KEYS
from stickslip.sb3 import DrillStringVecEnv
from stickslip.vector import DrillStringVectorEnv

from _helpers import EPISODE_INFO, FAST, FAST_STEPS, random_actions

# ---------------------------------------------------------------- 7. SB3 VecEnv


def test_sb3_vecenv_reset_seed_and_same_step_reset():
    n, seed = 3, 21
    acts = random_actions(12, FAST_STEPS + 3, n)
    venv = DrillStringVecEnv(n, **FAST)
    venv.seed(seed)
    obs = venv.reset()
    assert isinstance(obs, np.ndarray) and obs.shape == (n, 10) and obs.dtype == np.float32
    assert len(venv.reset_infos) == n
    singles = [DrillStringEnv(**FAST) for _ in range(n)]
    for i, env in enumerate(singles):
        assert np.array_equal(obs[i], env.reset(seed=seed + i)[0])
    for t in range(FAST_STEPS + 3):
        obs, rew, dones, infos = venv.step(acts[t])
        assert rew.dtype == np.float32 and dones.dtype == np.bool_ and len(infos) == n
        for i, env in enumerate(singles):
            s_obs, s_rew, _, s_trunc, s_info = env.step(acts[t, i])
            assert rew[i] == np.float32(s_rew)
            assert bool(dones[i]) is s_trunc
            for k in INFO_KEYS:
                assert infos[i][k] == s_info[k]
            if s_trunc:
                assert t == FAST_STEPS - 1
                assert np.array_equal(infos[i]["terminal_observation"], s_obs)
                assert infos[i]["TimeLimit.truncated"] is True
                for k in EPISODE_INFO:
                    assert infos[i][k] == s_info[k]
                s_obs, s_info = env.reset()  # same-step reset, generator continued
                assert venv.reset_infos[i]["surface_speed_rad_s"] == s_info["surface_speed_rad_s"]
            else:
                assert "terminal_observation" not in infos[i] and "TimeLimit.truncated" not in infos[i]
            assert np.array_equal(obs[i], s_obs), (i, t)
    # seed() then reset() reproduces; reset() without seed continues the generators
    venv.seed(seed)
    first = venv.reset()
    again = venv.reset()
    venv.seed(seed)
    assert np.array_equal(venv.reset(), first)
    assert not np.array_equal(again, first)
    venv.close()


def test_sb3_vecenv_matches_gymnasium_vector_env_and_vecmonitor_episodes():
    from stable_baselines3.common.vec_env import VecMonitor

    n, seed, T = 4, 5, 2 * FAST_STEPS
    acts = random_actions(13, T, n)
    sb = VecMonitor(DrillStringVecEnv(n, **FAST))
    sb.seed(seed)
    sb_obs = [sb.reset()]
    sb_rew, sb_infos = [], []
    for t in range(T):
        o, r, d, inf = sb.step(acts[t])
        sb_obs.append(o)
        sb_rew.append(r)
        sb_infos.append(inf)
    gv = DrillStringVectorEnv(n, **FAST)
    g_obs = [gv.reset(seed=seed)[0]]
    g_rew = []
    # the Gymnasium env takes one extra (ignored) step to reset
    g_acts = np.concatenate([acts[:FAST_STEPS], np.zeros((1, n, 2), np.float32), acts[FAST_STEPS:]])
    for a in g_acts:
        o, r, *_ = gv.step(a)
        g_obs.append(o)
        g_rew.append(r)
    T0 = FAST_STEPS
    for t in range(T):
        g_t = t + 1 if t < T0 else t + 2  # gymnasium index of the observation after SB3 step t
        if t in (T0 - 1, T - 1):  # SB3 resets in the same step
            term = np.array([inf["terminal_observation"] for inf in sb_infos[t]])
            assert np.array_equal(term, g_obs[g_t])
            if t == T0 - 1:
                assert np.array_equal(sb_obs[t + 1], g_obs[g_t + 1])  # the reset observation
                assert np.array_equal(g_rew[g_t], np.zeros(n))
        else:
            assert np.array_equal(sb_obs[t + 1], g_obs[g_t]), t
        assert np.array_equal(sb_rew[t], g_rew[g_t - 1].astype(np.float32)), t
    # VecMonitor episode statistics
    for t, infs in enumerate(sb_infos):
        for i, inf in enumerate(infs):
            if t in (T0 - 1, T - 1):
                ep_ret = np.float32(0)
                for r in np.array(sb_rew)[t + 1 - T0 : t + 1, i]:
                    ep_ret += r
                assert inf["episode"]["l"] == T0 and inf["episode"]["r"] == ep_ret
            else:
                assert "episode" not in inf
    sb.close()


def test_sb3_vecenv_abstract_methods():
    venv = DrillStringVecEnv(2, **FAST)
    assert venv.get_attr("render_mode") == [None, None]
    assert venv.get_attr("episode_s") == [5.0, 5.0]
    assert venv.env_is_wrapped(gym.Wrapper) == [False, False]
    with pytest.raises(AttributeError):
        venv.set_attr("episode_s", 1.0)
    with pytest.raises(AttributeError):
        venv.env_method("reset")
    with pytest.raises(AttributeError):
        venv.get_attr("no_such_attribute")
    with pytest.raises(ValueError, match="num_envs"):
        DrillStringVecEnv(0)
