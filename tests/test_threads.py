"""Several threads on one env, and Ctrl-C with a Monte Carlo run off the main thread (issue 18).

Every entry point of an env used by a second thread while the first is inside a call raises the
documented RuntimeError ("not shared between threads"), never numpy's "already borrowed" TypeError;
each thread test is bounded in time (the threads are joined with a timeout).
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import threading
from collections.abc import Callable

import numpy as np
import pytest

import stickslip as ss
from stickslip._native import EnvBatch
from stickslip.env import INFO_KEYS, draw_reset
from stickslip.sb3 import DrillStringVecEnv
from stickslip.vector import DrillStringVectorEnv

from _helpers import ROOT

# heavy intervals (2 s each) and a warm-up, so that calls overlap
HEAVY = dict(episode_s=2000.0, warmup_s=20.0, metrics_start_s=0.0, control_interval_s=2.0, downhole_period_s=2.0)


def hammer(call: Callable[[], object], n_threads: int = 4, repeats: int = 6) -> list[BaseException]:
    """Run ``call`` ``repeats`` times in each of ``n_threads`` threads started together; the errors."""
    errors: list[BaseException] = []
    start = threading.Barrier(n_threads)

    def run() -> None:
        start.wait()
        for _ in range(repeats):
            try:
                call()
            except BaseException as e:  # noqa: BLE001 - every kind of error is what is checked
                errors.append(e)

    threads = [threading.Thread(target=run, daemon=True) for _ in range(n_threads)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    assert not any(t.is_alive() for t in threads), "a thread did not finish within 120 s"
    return errors


def assert_documented(errors: list[BaseException]) -> None:
    assert errors, "the threads never collided"
    bad = [e for e in errors if not (type(e) is RuntimeError and "not shared between threads" in str(e))]
    assert not bad, bad[:3]


def test_a_single_env_reset_from_several_threads_raises_the_documented_error():
    env = ss.DrillStringEnv(**HEAVY)
    assert_documented(hammer(lambda: env.reset(seed=0)))
    env.reset(seed=1)  # still usable
    env.step(np.zeros(2, np.float32))


def test_a_vector_env_from_several_threads_raises_the_documented_error():
    env = DrillStringVectorEnv(num_envs=32, **HEAVY)
    env.reset(seed=0)
    a = np.zeros((32, 2), np.float32)
    assert_documented(hammer(lambda: env.step(a)))
    assert_documented(hammer(lambda: env.reset(seed=0)))
    env.reset(seed=0)
    env.step(a)


def test_the_sb3_adapter_from_several_threads_raises_the_documented_error():
    env = DrillStringVecEnv(32, **HEAVY)
    env.reset()
    a = np.zeros((32, 2), np.float32)
    assert_documented(hammer(lambda: env.step(a)))
    assert_documented(hammer(env.reset))


def test_the_engine_itself_checks_itself_before_its_buffers():
    # the bindings borrow the engine before the arrays: a second thread passing the same buffers
    # gets the engine's RuntimeError, not numpy's "The given array is already borrowed"
    cfg = ss.EnvConfig(**HEAVY)
    batch = EnvBatch(cfg, 1)
    obs = np.zeros((1, cfg.obs_dim), np.float32)
    info = np.zeros((1, len(INFO_KEYS)))
    r = draw_reset(np.random.default_rng(0), cfg, None)
    assert_documented(hammer(lambda: batch.reset(np.zeros(1, np.int64), [r], obs, info)))
    with pytest.raises(TypeError, match="obs must be a numpy array"):
        batch.reset(np.zeros(1, np.int64), [r], obs.astype(np.float64), info)


MC_CHILD = textwrap.dedent("""
    import os, signal, sys, threading, time
    import stickslip as ss
    result = {}
    def run():
        t0 = time.perf_counter()
        try:
            if sys.argv[1] == "monte_carlo":
                ss.monte_carlo(ss.Params(duration_s=4000.0), n_samples=512, record_every=1000)
            else:  # the eigen-solution runs abandonably: the call returns, its thread finishes alone
                s = ss.Section(length_m=1000.0, outer_diameter_m=0.127, inner_diameter_m=0.095, n_elements=2500)
                ss.natural_frequencies(ss.DrillString(sections=(s,)))
            result["how"] = "finished"
        except KeyboardInterrupt:
            result["how"] = "KeyboardInterrupt"
        result["after"] = time.perf_counter() - t0
    t = threading.Thread(target=run)
    t.start()
    time.sleep(0.5)
    sent = time.perf_counter()
    try:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(5)  # the main thread's Python handler raises here
        print("main thread not interrupted")
    except KeyboardInterrupt:
        print("main thread KeyboardInterrupt")
    t.join(timeout=60)
    print("worker", result.get("how"), "alive" if t.is_alive() else "ended", f"{time.perf_counter() - sent:.3f}")
    os._exit(0)
""")


@pytest.mark.parametrize("case", ["monte_carlo", "modes"])
def test_ctrl_c_cancels_a_long_call_running_off_the_main_thread(case):
    r = subprocess.run([sys.executable, "-c", MC_CHILD, case], capture_output=True, text=True, timeout=180, cwd=ROOT,
                       env=dict(os.environ, RAYON_NUM_THREADS="2"),
                       preexec_fn=lambda: __import__("signal").signal(2, __import__("signal").SIG_DFL))
    assert r.returncode == 0, r.stderr[-3000:]
    assert "main thread KeyboardInterrupt" in r.stdout, r.stdout + r.stderr[-2000:]
    line = r.stdout.split("worker ")[1].split()
    assert line[:2] == ["KeyboardInterrupt", "ended"], r.stdout
    # the uninterrupted runs take far longer (the Monte Carlo ~45 s); the worker ended within 2 s of the signal
    assert float(line[2]) < 2.0, r.stdout
