"""Benchmark of the environment: env steps per second, measured in one run.

    .venv/bin/python benchmarks/bench_env.py [--quick]

Prints env steps/s for: the single env through ``gymnasium.make`` (with its
wrappers), the bare single env, Gymnasium's ``SyncVectorEnv`` of 16 single
envs, the native vector env with 16 and 64 envs, and raw Rust stepping (the
native batch called directly with preallocated buffers), with the ratios, and
the single env's Python overhead (its step time minus the raw Rust step time
of one env, as a share of its step time). It asserts nothing.
"""

from __future__ import annotations

import argparse
import functools
import time

import gymnasium as gym
import numpy as np

import stickslip as ss
from stickslip import _native
from stickslip.env import INFO_KEYS, Friction, Reset
from stickslip.vector import DrillStringVectorEnv


def rate(step, n_steps: int, per_call: int, reps: int) -> float:
    """Best env-steps/s over ``reps`` runs of ``n_steps`` calls of ``step``."""
    best = 0.0
    for _ in range(reps):
        t = time.perf_counter()
        for _ in range(n_steps):
            step()
        best = max(best, n_steps * per_call / (time.perf_counter() - t))
    return best


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    reps = 1 if a.quick else 3
    steps = 100 if a.quick else 500
    cfg = ss.EnvConfig(episode_s=1e4)  # no resets inside the timed loops
    act = np.array([0.2, 0.3], np.float32)
    rows = []

    env = gym.make(ss.ENV_ID, config=cfg, max_episode_steps=10**6)
    env.reset(seed=0)
    rows.append(("single env via gymnasium.make", rate(lambda: env.step(act), steps, 1, reps)))

    bare = ss.DrillStringEnv(cfg)
    bare.reset(seed=0)
    single = rate(lambda: bare.step(act), steps, 1, reps)
    rows.append(("single env, bare", single))

    sync = gym.vector.SyncVectorEnv([lambda: gym.make(ss.ENV_ID, config=cfg, max_episode_steps=10**6)] * 16)
    sync.reset(seed=0)
    acts16 = np.tile(act, (16, 1))
    sync_rate = rate(lambda: sync.step(acts16), max(steps // 8, 10), 16, reps)
    rows.append(("SyncVectorEnv, 16 envs", sync_rate))

    native = {}
    for n in (16, 64):
        v = DrillStringVectorEnv(n, config=cfg)
        v.reset(seed=0)
        an = np.tile(act, (n, 1))
        native[n] = rate(functools.partial(v.step, an), max(steps // 4, 10), n, reps)  # binds this v, an
        rows.append((f"native vector env, {n} envs", native[n]))

    # raw Rust: the batch called directly
    raw = {}
    for n in (1, 16, 64):
        b = _native.EnvBatch(cfg, n)
        obs = np.zeros((n, cfg.obs_dim), np.float32)
        info = np.zeros((n, len(INFO_KEYS)))
        b.reset(np.arange(n), [Reset(i, np.zeros(2), Friction(0.3, 0.3, 0.21, 0.9), None, "stiff_pi", 1.0, (), "stick_slip")
                               for i in range(n)], obs, info)
        r, c = np.zeros(n), np.zeros(n, np.uint8)
        an = np.tile(act.astype(np.float64), (n, 1))
        step = functools.partial(b.step, an, obs, r, info, c)  # binds this iteration's batch and buffers
        raw[n] = rate(step, steps if n == 1 else max(steps // 4, 10), n, reps)
        rows.append((f"raw Rust batch, {n} envs", raw[n]))

    print(f"control interval {cfg.control_interval_s} s = {int(round(cfg.control_interval_s / cfg.dt_s))} FE steps")
    print(f"{'case':36s} {'env steps/s':>12s} {'vs Sync16':>10s}")
    for name, r in rows:
        print(f"{name:36s} {r:12.4g} {r / sync_rate:9.1f}x")
    t_single = 1.0 / single
    t_raw = 1.0 / raw[1]
    print(f"single env: step {t_single * 1e6:.1f} us, raw Rust {t_raw * 1e6:.1f} us, "
          f"Python overhead {(t_single - t_raw) / t_single:.0%} of the step")
    print(f"native vector env (64) / SyncVectorEnv (16): {native[64] / sync_rate:.1f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
