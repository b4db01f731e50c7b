"""Hardening (issue 9): the native vector env in each Gymnasium autoreset mode (NEXT_STEP,
SAME_STEP, DISABLED) equals ``SyncVectorEnv`` of the single env bit for bit, reached through
``gymnasium.make_vec(..., autoreset_mode=...)`` too.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from stickslip.env import EPISODE_KEYS
from stickslip.vector import DrillStringVectorEnv

from _helpers import ID, TINY, TINY_STEPS, assert_same, make_tiny_env, random_actions

# ---------------------------------------------------------------- vector env: autoreset modes


def assert_reset_equal(nat: tuple, syn: tuple, where: str) -> None:
    assert_same(nat[0], syn[0], f"{where} obs")
    assert_same(nat[1], syn[1], f"{where} infos")


def assert_steps_equal(nat: tuple, syn: tuple, where: str) -> None:
    for name, x, y in zip(("obs", "reward", "terminated", "truncated"), nat[:4], syn[:4]):
        assert_same(x, y, f"{where} {name}")
    assert_same(nat[4], syn[4], f"{where} infos")


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_autoreset_modes_equal_sync_vector_env_bit_for_bit(mode):
    # 3 envs, one restarted by reset_mask mid-episode so the episodes end at different steps
    n, T = 3, 3 * TINY_STEPS + 7
    acts = random_actions(1, T, n)
    native = DrillStringVectorEnv(n, autoreset_mode=mode, **TINY)
    sync = gym.vector.SyncVectorEnv([make_tiny_env] * n, autoreset_mode=mode)
    assert native.metadata["autoreset_mode"] == mode == native.autoreset_mode
    assert DrillStringVectorEnv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP  # the class is untouched
    assert_reset_equal(native.reset(seed=7), sync.reset(seed=7), "reset")
    n_final = 0
    for t in range(T):
        if t == 4:
            mask = np.array([False, True, False])
            r1 = native.reset(seed=[None, 100, None], options={"reset_mask": mask})
            r2 = sync.reset(seed=[None, 100, None], options={"reset_mask": mask.copy()})
            assert_reset_equal(r1, r2, "masked reset")
        nat, syn = native.step(acts[t]), sync.step(acts[t])
        assert_steps_equal(nat, syn, f"{mode.name} step {t}")
        if mode == AutoresetMode.SAME_STEP and nat[3].any():
            n_final += int(nat[3].sum())
            fi = nat[4]["final_info"]
            assert set("episode_" + k for k in EPISODE_KEYS) <= set(fi)
            assert "episode_severity_index" not in nat[4]  # the episode metrics are in final_info only
            for i in np.flatnonzero(nat[3]):
                assert nat[4]["final_obs"][i].shape == (10,) and nat[4]["_warm_action"][i]
    if mode == AutoresetMode.SAME_STEP:
        assert n_final == 3 * n  # envs 0, 2 end at steps 9, 19, 29; env 1 (restarted at 4) at 13, 23, 33
    native.close()
    sync.close()


def test_disabled_autoreset_equals_sync_vector_env_and_refuses_to_step_an_ended_env():
    n, T = 3, 3 * TINY_STEPS + 5
    acts = random_actions(2, T, n)
    native = DrillStringVectorEnv(n, autoreset_mode="Disabled", **TINY)
    sync = gym.vector.SyncVectorEnv([make_tiny_env] * n, autoreset_mode=AutoresetMode.DISABLED)
    assert native.metadata["autoreset_mode"] == AutoresetMode.DISABLED
    assert_reset_equal(native.reset(seed=3), sync.reset(seed=3), "reset")
    # restart env 2 at step 3 so that it ends later than the others
    done = np.zeros(n, np.bool_)
    resets = []
    for t in range(T):
        if t == 3:
            m = np.array([False, False, True])
            assert_reset_equal(native.reset(options={"reset_mask": m}), sync.reset(options={"reset_mask": m.copy()}), "t3")
        if done.any():
            # stepping an ended env without reset: SyncVectorEnv asserts (after stepping the envs
            # before it), ours refuses before anything changes and says what to do
            with pytest.raises(RuntimeError, match=r"have ended their episode and autoreset_mode is DISABLED.*reset_mask"):
                native.step(acts[t])
            seeds = [50 + i if d else None for i, d in enumerate(done)]
            r1 = native.reset(seed=seeds, options={"reset_mask": done.copy()})
            r2 = sync.reset(seed=seeds, options={"reset_mask": done.copy()})
            assert_reset_equal(r1, r2, f"reset_mask at {t}")
            assert r1[1]["_warm_action"].tolist() == done.tolist()
            resets.append((t, done.tolist()))
        nat, syn = native.step(acts[t]), sync.step(acts[t])
        assert_steps_equal(nat, syn, f"DISABLED step {t}")
        assert "final_obs" not in nat[4]
        done = nat[3] | nat[2]
    a, b = [True, True, False], [False, False, True]
    assert resets == [(10, a), (13, b), (20, a), (23, b), (30, a), (33, b)]
    native.close()
    sync.close()


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP, AutoresetMode.DISABLED,
                                  "NextStep", "SameStep", "Disabled", "SAME_STEP"])
def test_make_vec_accepts_autoreset_mode(mode):
    venv = gym.make_vec(ID, num_envs=2, autoreset_mode=mode, **TINY)
    assert type(venv) is DrillStringVectorEnv
    want = mode if isinstance(mode, AutoresetMode) else {"NextStep": AutoresetMode.NEXT_STEP,
                                                         "SameStep": AutoresetMode.SAME_STEP,
                                                         "SAME_STEP": AutoresetMode.SAME_STEP,
                                                         "Disabled": AutoresetMode.DISABLED}[mode]
    assert venv.metadata["autoreset_mode"] == want
    venv.reset(seed=0)
    venv.step(np.zeros((2, 2), np.float32))
    venv.close()


@pytest.mark.parametrize("mode", ["next_step", "", 3, None, True, AutoresetMode])
def test_unknown_autoreset_mode_is_refused_naming_the_allowed_ones(mode):
    with pytest.raises(ValueError, match=r"autoreset_mode = .* is invalid: must be one of .*NEXT_STEP.*SAME_STEP.*DISABLED"):
        DrillStringVectorEnv(2, autoreset_mode=mode, **TINY)
    with pytest.raises(ValueError, match=r"autoreset_mode"):
        gym.make_vec(ID, num_envs=2, autoreset_mode=mode, **TINY)
