"""Registration of ``stickslip/DrillString-v0`` (``gym.make``, ``gym.make_vec``, a fresh
interpreter, no thread pool at import) and both env checkers (issue 3).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from stickslip import DrillStringEnv, EnvConfig, TopDrive
from stickslip.vector import DrillStringVectorEnv

from _helpers import FAST, ID, no_warnings, run_python

# ---------------------------------------------------------------- 1. registration


def test_registered_on_import_with_time_limit_and_vector_entry_point():
    spec = gym.spec(ID)
    assert spec.entry_point == "stickslip.env:DrillStringEnv"
    assert spec.vector_entry_point == "stickslip.vector:DrillStringVectorEnv"
    assert spec.max_episode_steps == EnvConfig().max_episode_steps == 600
    env = gym.make(ID)
    assert isinstance(env.unwrapped, DrillStringEnv)
    assert env.spec.max_episode_steps == 600
    assert isinstance(env, gym.wrappers.TimeLimit)
    env.close()


def test_make_in_a_fresh_interpreter_after_import():
    out = run_python(
        """
        import gymnasium, stickslip
        env = gymnasium.make("stickslip/DrillString-v0")
        obs, info = env.reset(seed=0)
        print(type(env.unwrapped).__name__, obs.shape)
        """
    )
    assert out.split() == ["DrillStringEnv", "(10,)"]


def test_make_vec_gives_native_vector_env():
    venv = gym.make_vec(ID, num_envs=4)
    assert type(venv) is DrillStringVectorEnv
    assert venv.num_envs == 4
    assert venv.single_action_space == spaces.Box(-1.0, 1.0, (2,), np.float32)
    assert venv.single_observation_space == gym.make(ID).observation_space
    obs, infos = venv.reset(seed=0)
    assert obs.shape == (4, 10) and obs.dtype == np.float32
    obs, rew, term, trunc, infos = venv.step(venv.action_space.sample())
    assert rew.shape == term.shape == trunc.shape == (4,)
    venv.close()


def test_no_thread_pool_at_import():
    out = run_python(
        """
        import os
        import numpy, gymnasium, gymnasium.spaces
        n = lambda: len(os.listdir("/proc/self/task"))
        before = n()
        import stickslip
        after_import = n()
        print(before, after_import)
        """
    )
    before, after_import = map(int, out.split())
    assert after_import == before


# ---------------------------------------------------------------- 2. env checkers


@pytest.mark.parametrize(
    "kwargs",
    [{}, {"observation": "surface"}, {"render_mode": "rgb_array"}, dict(FAST, drive=TopDrive(mode="z_torque"))],
    ids=["default", "surface", "rgb_array", "z_torque"],
)
def test_env_checkers_pass_without_warnings(kwargs):
    from gymnasium.utils.env_checker import check_env as gym_check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(ID, **kwargs)
    no_warnings(gym_check_env, env.unwrapped)
    no_warnings(sb3_check_env, env)
    env.close()
