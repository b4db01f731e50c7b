"""Hardening (issue 9): only action batches of shape ``(num_envs, 2)`` are taken (vector env and
SB3 adapter); the SB3 adapter refuses to step before ``reset()``; bad map grid sizes.
"""

from __future__ import annotations

import numpy as np
import pytest

from stickslip import DrillStringEnv, EnvConfig
from stickslip.sb3 import DrillStringVecEnv
from stickslip.vector import DrillStringVectorEnv

from _helpers import TINY, assert_same, random_actions

# ---------------------------------------------------------------- action shapes, step before reset


BAD_SHAPES_3 = [(2, 3), (6,), (3,), (3, 2, 1), (1, 3, 2), (3, 1), (3, 3), (), (0, 2), (4, 2)]


def _bad_actions(shape: tuple[int, ...]) -> np.ndarray:
    return np.random.default_rng(0).uniform(-1, 1, shape).astype(np.float32)


@pytest.mark.parametrize("shape", BAD_SHAPES_3)
def test_vector_env_refuses_every_action_shape_but_num_envs_by_2(shape):
    venv = DrillStringVectorEnv(3, **TINY)
    twin = DrillStringVectorEnv(3, **TINY)
    venv.reset(seed=5)
    twin.reset(seed=5)
    with pytest.raises(ValueError, match=r"shape .* expected \(num_envs, 2\) = \(3, 2\)"):
        venv.step(_bad_actions(shape))
    # nothing happened: the next good step equals that of a twin that never saw the bad batch
    a = random_actions(3, 3)
    assert_same(venv.step(a), twin.step(a), "after the refused batch")


@pytest.mark.parametrize("shape", BAD_SHAPES_3)
def test_sb3_adapter_refuses_every_action_shape_but_num_envs_by_2(shape):
    venv = DrillStringVecEnv(3, **TINY)
    twin = DrillStringVecEnv(3, **TINY)
    venv.seed(5)
    twin.seed(5)
    venv.reset()
    twin.reset()
    with pytest.raises(ValueError, match=r"shape .* expected \(num_envs, 2\) = \(3, 2\)"):
        venv.step(_bad_actions(shape))
    a = random_actions(3, 3)
    o1, r1, d1, _ = venv.step(a)
    o2, r2, d2, _ = twin.step(a)
    assert np.array_equal(o1, o2) and np.array_equal(r1, r2) and np.array_equal(d1, d2)


def test_transposed_and_flattened_batches_were_the_silent_failure():
    # the old adapter reshaped (2, n) and (2n,) into (n, 2): a row per env is now required
    venv = DrillStringVecEnv(4, **TINY)
    venv.reset()
    good = random_actions(4, 4)
    for bad in (good.T.copy(), good.ravel(), good.T.ravel()):
        with pytest.raises(ValueError, match="shape"):
            venv.step(bad)
    with pytest.raises(ValueError, match="dtype"):
        venv.step(np.array([["a", "b"]] * 4))
    venv.step(good.astype(np.float64))  # any real dtype of the right shape is fine
    venv.step(good.tolist())


def test_sb3_adapter_step_before_reset_raises_like_the_single_env():
    venv = DrillStringVecEnv(2, **TINY)
    with pytest.raises(RuntimeError, match=r"reset\(\) before step\(\)"):
        venv.step(np.zeros((2, 2), np.float32))
    with pytest.raises(RuntimeError, match=r"reset\(\) before step\(\)"):
        venv.step_async(np.zeros((2, 2), np.float32))
    with pytest.raises(RuntimeError, match="reset"):
        DrillStringEnv(**TINY).step(np.zeros(2, np.float32))
    venv.reset()
    venv.step(np.zeros((2, 2), np.float32))
    venv.close()
    with pytest.raises(RuntimeError, match=r"reset\(\) before step\(\)"):
        venv.step(np.zeros((2, 2), np.float32))


def test_stick_slip_map_refuses_bad_grid_sizes():
    from stickslip.vector import stick_slip_map

    for kw in ({"n_speed": 0}, {"n_wob": 2.5}, {"n_speed": True}, {"n_wob": 10**6}, {"seed": -1}):
        with pytest.raises(ValueError, match=next(iter(kw))):
            stick_slip_map(EnvConfig(**TINY), **kw)
    with pytest.raises(ValueError, match="config"):
        stick_slip_map("not a config")  # type: ignore[arg-type]
