"""Pickling the env and its config, SubprocVecEnv (spawn, forkserver) (issue 3).
"""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest

from stickslip import DrillStringEnv, EnvConfig, RewardWeights, TopDrive

from _helpers import FAST, FAST_STEPS, ID, make_fast_env, random_actions, rollout

# ---------------------------------------------------------------- 9. pickling, subprocesses


def test_env_and_config_pickle():
    cfg = EnvConfig(episode_s=5.0, warmup_s=5.0, metrics_start_s=0.0, drive=TopDrive(mode="soft_speed"), reward=RewardWeights(rop=2.0))
    cfg2 = pickle.loads(pickle.dumps(cfg))
    assert cfg2 == cfg and cfg2.drive.mode == "soft_speed"
    env = DrillStringEnv(cfg)
    acts = random_actions(1, FAST_STEPS)
    ref = rollout(env, 8, acts)
    env.reset(seed=8)
    env.step(acts[0])  # mid-episode: the Rust state is not pickled
    env2 = pickle.loads(pickle.dumps(env))
    assert env2.config == cfg
    with pytest.raises(RuntimeError):
        env2.step(acts[0])
    got = rollout(env2, 8, acts)
    assert np.array_equal(ref[0], got[0]) and np.array_equal(ref[1], got[1])
    # the gym.make wrapper stack pickles too
    wrapped = pickle.loads(pickle.dumps(gym.make(ID, **FAST)))
    assert np.array_equal(rollout(wrapped, 8, acts)[0], rollout(DrillStringEnv(**FAST), 8, acts)[0])


@pytest.mark.parametrize("start_method", ["spawn", "forkserver"])
def test_subproc_vec_env(start_method):
    from stable_baselines3.common.vec_env import SubprocVecEnv

    venv = SubprocVecEnv([make_fast_env] * 2, start_method=start_method)
    try:
        venv.seed(17)
        obs = venv.reset()
        acts = random_actions(2, 5, 2)
        steps = [venv.step(a) for a in acts]
    finally:
        venv.close()
    for i in range(2):
        o, r, _, _ = rollout(make_fast_env(), 17 + i, acts[:, i])
        assert np.array_equal(obs[i], o[0])
        for t, (so, sr, sd, _) in enumerate(steps):
            assert np.array_equal(so[i], o[t + 1]) and sr[i] == r[t] and not sd[i]
