"""The native vector env = single envs bit for bit (Gymnasium NEXT_STEP autoreset) and
its infos: dicts of arrays with masks, episode keys only for ended envs (issue 3).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from stickslip import DrillStringEnv
from stickslip.env import INFO_KEYS
from stickslip.vector import DrillStringVectorEnv

from _helpers import EPISODE_INFO, FAST, FAST_STEPS, make_fast_env, random_actions

# ---------------------------------------------------------------- 5. vector = single


def test_vector_env_equals_single_envs_bit_for_bit_with_next_step_autoreset():
    n, seed, T = 5, 40, 3 * FAST_STEPS + 10
    acts = random_actions(5, T, n)  # a different sequence per sub-env
    venv = DrillStringVectorEnv(n, **FAST)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    vobs, vinfo = venv.reset(seed=seed)
    rec = [venv.step(acts[t]) for t in range(T)]
    for i in range(n):
        env = DrillStringEnv(**FAST)
        obs, info = env.reset(seed=seed + i)
        assert np.array_equal(vobs[i], obs)
        for k in INFO_KEYS:
            assert vinfo[k][i] == info[k], k
        ended = False
        n_resets = 0
        for t in range(T):
            o, r, term, trunc, infos = rec[t]
            if ended:  # NEXT_STEP: this step resets sub-env i and ignores its action
                obs, info = env.reset()
                n_resets += 1
                assert (term[i], trunc[i], r[i]) == (False, False, 0.0), t
                assert np.array_equal(o[i], obs), t
                ended = False
            else:
                obs, reward, s_term, s_trunc, info = env.step(acts[t, i])
                assert np.array_equal(o[i], obs), (i, t)
                assert r[i] == reward, (i, t)
                assert (bool(term[i]), bool(trunc[i])) == (s_term, s_trunc), (i, t)
                for k in EPISODE_INFO:
                    if s_trunc:
                        assert infos["_" + k][i] and infos[k][i] == info[k], (k, t)
                    elif k in infos:
                        assert not infos["_" + k][i]
                ended = s_trunc
            for k in INFO_KEYS:
                assert infos[k][i] == info[k] and infos["_" + k][i], (k, t)
        assert n_resets == 3
    # the truncations happen exactly every episode + 1 steps
    trunc = np.array([r[3] for r in rec])
    assert np.flatnonzero(trunc[:, 0]).tolist() == [49, 100, 151]
    assert (trunc == trunc[:, :1]).all()
    assert not np.array([r[2] for r in rec]).any()


def test_vector_env_equals_gymnasium_sync_vector_env():
    # 10 envs: two SIMD blocks of the native engine, the second partly filled
    n, seed, T = 10, 3, 2 * FAST_STEPS + 5
    acts = random_actions(6, T, n)
    native = DrillStringVectorEnv(n, **FAST)
    sync = gym.vector.SyncVectorEnv([make_fast_env] * n, autoreset_mode=AutoresetMode.NEXT_STEP)
    no, ni = native.reset(seed=seed)
    so, si = sync.reset(seed=seed)
    assert np.array_equal(no, so)
    for t in range(T):
        nat = native.step(acts[t])
        syn = sync.step(acts[t])
        for x, y in zip(nat[:4], syn[:4]):
            assert np.array_equal(x, y), t
        for k in set(INFO_KEYS) | (set(EPISODE_INFO) & set(syn[4])):
            assert np.array_equal(nat[4]["_" + k], syn[4]["_" + k]), (k, t)
            m = nat[4]["_" + k]
            assert np.array_equal(nat[4][k][m], syn[4][k][m]), (k, t)
    native.close()
    sync.close()


def test_vector_env_action_clipped_is_zero_on_the_autoreset_step():
    venv = DrillStringVectorEnv(2, **FAST)
    venv.reset(seed=0)
    big = np.full((2, 2), 3.0, np.float32)
    for _ in range(FAST_STEPS):
        *_, infos = venv.step(big)
    assert infos["action_clipped"].tolist() == [2, 2]
    *_, infos = venv.step(big)  # the autoreset step: the action is not applied
    assert infos["action_clipped"].tolist() == [0, 0]


def test_vector_env_reset_infos_carry_warm_action():
    venv = DrillStringVectorEnv(2, **FAST)
    _, infos = venv.reset(seed=0)
    env = DrillStringEnv(**FAST)
    _, info = env.reset(seed=1)
    assert "warm_action" in infos and infos["_warm_action"].all()
    assert np.array_equal(infos["warm_action"][1], info["warm_action"])


# ---------------------------------------------------------------- 6. vector infos


def test_vector_infos_are_dicts_of_arrays_with_masks_and_episode_keys_only_for_ended_envs():
    n = 4
    venv = DrillStringVectorEnv(n, **FAST)
    _, infos = venv.reset(seed=9)
    for k in INFO_KEYS + ("action_clipped",):
        assert isinstance(infos[k], np.ndarray) and infos[k].shape == (n,)
        assert infos["_" + k].dtype == np.bool_ and infos["_" + k].all()
    assert not any(k.startswith(("episode_", "_episode_")) for k in infos)
    acts = random_actions(9, 200, n)
    t = 0
    for _ in range(20):
        venv.step(acts[t])
        t += 1
    # restart env 0 alone: its episode now ends 20 steps after the others'
    mask = np.array([True, False, False, False])
    _, infos = venv.reset(options={"reset_mask": mask})
    assert infos["_surface_speed_rad_s"].tolist() == mask.tolist()
    ends = {}
    for _ in range(FAST_STEPS + 20):
        obs, rew, term, trunc, infos = venv.step(acts[t])
        t += 1
        has_ep = "episode_severity_index" in infos
        assert has_ep == bool(trunc.any()), t
        if has_ep:
            ends[t] = trunc.tolist()
            for k in EPISODE_INFO:
                assert isinstance(infos[k], np.ndarray) and infos[k].shape == (n,)
                assert infos["_" + k].tolist() == trunc.tolist()
                assert np.all(np.isfinite(infos[k][trunc]))
        for k in INFO_KEYS:
            assert infos["_" + k].all()
    assert ends == {FAST_STEPS: [False, True, True, True], 20 + FAST_STEPS: [True, False, False, False]}


def test_vector_env_step_before_reset_and_bad_actions():
    venv = DrillStringVectorEnv(3, **FAST)
    with pytest.raises(RuntimeError):
        venv.step(np.zeros((3, 2), np.float32))
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape"):
        venv.step(np.zeros((2, 2), np.float32))
    a = np.zeros((3, 2), np.float32)
    a[1, 0] = np.nan
    with pytest.raises(ValueError, match="(?i)nan"):
        venv.step(a)
    with pytest.raises(ValueError, match="length 2"):
        venv.reset(seed=[1, 2])
    with pytest.raises(ValueError, match="reset_mask"):
        venv.reset(options={"reset_mask": np.array([1, 0, 0])})
    with pytest.raises(ValueError, match="unknown reset options"):
        venv.reset(options={"bogus": 1})
    venv.close()
    with pytest.raises(RuntimeError):
        venv.step(np.zeros((3, 2), np.float32))
