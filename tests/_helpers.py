"""Helpers shared by the test files: ``from _helpers import ...``.

``tests/`` is on ``sys.path`` (pytest's default ``prepend`` import mode puts a test file's
directory there; ``conftest.py`` makes sure of it in any mode), so this plain module imports
by name. Fixtures live in ``conftest.py``.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
import warnings
from pathlib import Path
from typing import Any

import numpy as np

import stickslip
from stickslip import DrillStringEnv
from stickslip.env import EPISODE_KEYS

#: The repository root.
ROOT = Path(__file__).resolve().parents[1]
ID = stickslip.ENV_ID

#: A short configuration: 5 s warm-up, 5 s = 50-step episodes.
FAST = dict(episode_s=5.0, warmup_s=5.0, metrics_start_s=0.0)
FAST_STEPS = 50
EPISODE_INFO = tuple("episode_" + k for k in EPISODE_KEYS)

#: 1 s episodes of 10 steps after a 0.5 s warm-up.
TINY = dict(episode_s=1.0, warmup_s=0.5, metrics_start_s=0.0, control_interval_s=0.1)
TINY_STEPS = 10


def make_fast_env() -> DrillStringEnv:
    """Module-level (picklable) factory for SubprocVecEnv."""
    return DrillStringEnv(**FAST)


def make_tiny_env() -> DrillStringEnv:
    return DrillStringEnv(**TINY)


def random_actions(seed: int, *shape: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1.0, 1.0, (*shape, 2)).astype(np.float32)


def assert_same(a: Any, b: Any, where: str) -> None:
    """Deep equality of Gymnasium vector infos: dicts (same keys), arrays (same shape,
    dtype kind and every element, NaN/inf included), object arrays element by element."""
    if isinstance(a, dict) or isinstance(b, dict):
        assert isinstance(a, dict) and isinstance(b, dict), where
        assert set(a) == set(b), f"{where}: keys differ: only native {sorted(set(a) - set(b))}, only sync {sorted(set(b) - set(a))}"
        for k in a:
            assert_same(a[k], b[k], f"{where}[{k!r}]")
        return
    if isinstance(a, (tuple, list)) or isinstance(b, (tuple, list)):
        assert isinstance(a, (tuple, list)) and isinstance(b, (tuple, list)) and len(a) == len(b), where
        for i, (u, v) in enumerate(zip(a, b)):
            assert_same(u, v, f"{where}[{i}]")
        return
    x, y = np.asarray(a), np.asarray(b)
    assert x.shape == y.shape, f"{where}: shape {x.shape} != {y.shape}"
    if x.dtype == object or y.dtype == object:
        assert x.dtype == y.dtype == object, where
        for i, (u, v) in enumerate(zip(x.ravel(), y.ravel())):
            if u is None or v is None:
                assert u is None and v is None, f"{where}[{i}]"
            else:
                assert_same(u, v, f"{where}[{i}]")
        return
    assert x.dtype.kind == y.dtype.kind, f"{where}: dtype {x.dtype} != {y.dtype}"
    assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), f"{where}: {x} != {y}"


def rollout(env, seed, actions, options=None):
    """Reset with ``seed`` and step through ``actions`` (stops at the episode end).

    Returns (obs [T+1, d], rewards [T], infos [T+1] with the reset info first, flags [T, 2])."""
    o, info = env.reset(seed=seed, options=options)
    obs, rew, infos, flags = [o], [], [info], []
    for a in actions:
        o, r, term, trunc, info = env.step(a)
        obs.append(o)
        rew.append(r)
        infos.append(info)
        flags.append((term, trunc))
        if term or trunc:
            break
    return np.array(obs), np.array(rew), infos, np.array(flags)


def assert_infos_equal(a: list[dict], b: list[dict]) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert x.keys() == y.keys()
        for k in x:
            assert np.array_equal(np.asarray(x[k]), np.asarray(y[k])), k


def no_warnings(fn, *args, **kwargs):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fn(*args, **kwargs)
    assert [f"{w.category.__name__}: {w.message}" for w in caught] == []


def run_python(code: str, env: dict | None = None) -> str:
    import os

    full_env = dict(os.environ)
    full_env.update(env or {})
    r = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=120, env=full_env
    )
    assert r.returncode == 0, r.stderr
    return r.stdout
