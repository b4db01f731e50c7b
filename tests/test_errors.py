"""The error kinds: one base class, the builtin each kind also is, and pickling with
the attributes, so that an error raised in a worker process reaches the parent named
(gymnasium's AsyncVectorEnv, SB3's SubprocVecEnv, Ray tasks) instead of hanging it."""

from __future__ import annotations

import dataclasses
import pickle
import sys
import threading
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import stickslip as ss
from stickslip import _native

KINDS = ("StickslipError", "InvalidParameterError", "UnstableTimeStepError", "SimulationDiverged", "NumericalError",
         "PanicError")
#: friction coefficients BitRock refuses (mu_cb above mu_sb is not a velocity-weakening law)
BAD_FRICTION = [0.3, 0.3, 0.9, 0.9]


def _within(seconds: float, f: Callable[[], Any]) -> Any:
    """``f()``'s result or its exception, failing the test if it takes longer than ``seconds``
    (the thread is left behind: a hang must fail, not stall the suite)."""
    out: dict[str, Any] = {}

    def run() -> None:
        try:
            out["value"] = f()
        except BaseException as e:  # noqa: BLE001 (handed to the test)
            out["error"] = e

    t = threading.Thread(target=run, daemon=True)
    t.start()
    t.join(seconds)
    if t.is_alive():
        pytest.fail(f"no answer within {seconds} s: the call hangs")
    if "error" in out:
        raise out["error"]
    return out.get("value")


def test_hierarchy_and_module_path():
    for name in KINDS:
        cls = getattr(ss, name)
        assert cls is getattr(_native, name)
        assert issubclass(cls, ss.StickslipError)
        # registered under the module path pickle imports
        assert cls.__module__ == "stickslip._native"
        assert sys.modules[cls.__module__] is _native
        assert getattr(sys.modules[cls.__module__], cls.__qualname__) is cls
    assert issubclass(ss.InvalidParameterError, ValueError)
    assert issubclass(ss.UnstableTimeStepError, ss.InvalidParameterError)
    for name in ("SimulationDiverged", "NumericalError", "PanicError"):
        assert issubclass(getattr(ss, name), RuntimeError)
    assert not issubclass(ss.StickslipError, (ValueError, RuntimeError))


def _raised(f: Callable[[], Any]) -> BaseException:
    with pytest.raises(ss.StickslipError) as e:
        f()
    return e.value


def _roundtrip(e: BaseException, attrs: tuple[str, ...]) -> None:
    back = pickle.loads(pickle.dumps(e))
    assert type(back) is type(e)
    assert str(back) == str(e) and back.args == e.args
    for a in attrs:
        assert getattr(back, a) == getattr(e, a), a


def test_every_kind_pickles_with_its_attributes():
    e = _raised(lambda: ss.BitRock(mu_sb=-0.5))
    assert type(e) is ss.InvalidParameterError
    assert (e.field, e.value) == ("mu_sb", -0.5) and e.allowed
    _roundtrip(e, ("field", "value", "allowed"))

    e = _raised(lambda: ss.Params(dt_s=0.01))
    assert type(e) is ss.UnstableTimeStepError
    assert e.field == "dt_s" and e.value == 0.01 and 0 < e.limit_s < 0.01 and e.omega_max_rad_s > 0
    _roundtrip(e, ("field", "value", "allowed", "limit_s", "omega_max_rad_s"))

    e = _raised(_native._panic_for_tests)
    assert type(e) is ss.PanicError
    assert "a panic raised on purpose by a test" in str(e) and "please report it" in str(e)
    _roundtrip(e, ())

    # the kinds no valid input reaches, made as the bindings make them (message and attributes)
    d = ss.SimulationDiverged("the simulation diverged at t = 1.5 s: bit speed is NaN")
    d.time_s = 1.5
    _roundtrip(d, ("time_s",))
    _roundtrip(ss.NumericalError("the eigen-solution failed"), ())
    _roundtrip(ss.StickslipError("base"), ())


def test_a_panic_leaves_the_process_usable():
    with pytest.raises(ss.PanicError):
        _native._panic_for_tests()
    assert ss.stability_limit(ss.Params()) > 0  # the next call works


def _bad_reset(env: Any) -> None:
    env.reset(seed=0, options={"friction": BAD_FRICTION})


def test_async_vector_env_raises_the_error_in_the_parent():
    envs = gym.make_vec("stickslip/DrillString-v0", 2, vectorization_mode="async")
    try:
        with pytest.raises(ss.InvalidParameterError, match="mu_cb"):
            _within(120, lambda: _bad_reset(envs))
    finally:
        envs.close(terminate=True)


def _make_env() -> gym.Env:
    import stickslip  # noqa: F401  (registers the ids in the worker)

    return gym.make("stickslip/DrillString-v0", episode_s=2.0, metrics_start_s=0.0)


def test_sb3_subproc_vec_env_fails_fast_and_names_the_error(capfd):
    """SB3's own worker does not forward exceptions (its loop has no handler for them): the
    worker dies, printing the named error to the shared stderr, and the parent's call fails
    at once instead of hanging (stickslip.sb3.SubprocVecEnv raises the error itself, below)."""
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import SubprocVecEnv

    # spawn: the workers inherit this test's stderr now (a forkserver started by an earlier test
    # would write into that test's capture instead)
    envs = SubprocVecEnv([_make_env, _make_env], start_method="spawn")
    try:
        envs.set_options({"friction": BAD_FRICTION})
        with pytest.raises((EOFError, ConnectionError)):
            _within(120, envs.reset)
    finally:
        for p in envs.processes:  # the workers are dead or dying: SB3's close() would write to their pipes
            p.join(30)
            if p.is_alive():
                p.terminate()
        envs.closed = True
    err = capfd.readouterr().err
    assert "stickslip._native.InvalidParameterError" in err and "mu_cb" in err


def test_stickslip_subproc_vec_env_raises_the_error_in_the_parent():
    """stickslip.sb3.SubprocVecEnv: SB3's class whose workers send their errors to the parent."""
    pytest.importorskip("stable_baselines3")
    from stickslip.sb3 import SubprocVecEnv

    # spawn: the workers inherit this test's stderr now (a forkserver started by an earlier test
    # would write into that test's capture instead)
    envs = SubprocVecEnv([_make_env, _make_env], start_method="spawn")
    try:
        obs = _within(120, envs.reset)
        assert obs.shape == (2, 10)
        obs, *_ = _within(60, lambda: envs.step(np.zeros((2, 2), np.float32)))  # works as SB3's does
        envs.set_options({"friction": BAD_FRICTION})
        with pytest.raises(ss.InvalidParameterError, match="mu_cb") as e:
            _within(120, envs.reset)
        assert (e.value.field, e.value.value) == ("mu_cb", 0.9)
    finally:
        _within(60, envs.close)
    assert envs.closed and not any(p.is_alive() for p in envs.processes)
    # an env that cannot be built: its error, with its attributes, when the workers start
    with pytest.raises(ss.UnstableTimeStepError) as u:
        _within(120, lambda: SubprocVecEnv([lambda: gym.make("stickslip/DrillString-v0", dt_s=0.01)]))
    assert u.value.field == "dt_s" and u.value.limit_s < 0.01


def test_ray_task_raises_the_error_in_the_parent():
    ray = pytest.importorskip("ray")
    started = not ray.is_initialized()
    if started:
        ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        @ray.remote
        def bad_bit(mu_sb: float) -> ss.BitRock:
            return dataclasses.replace(ss.BitRock(), mu_sb=mu_sb)

        with pytest.raises(ss.InvalidParameterError) as e:
            _within(180, lambda: ray.get(bad_bit.remote(-0.5), timeout=170))
        cause = getattr(e.value, "cause", e.value)  # Ray's RayTaskError(InvalidParameterError) keeps the original
        assert type(cause) is ss.InvalidParameterError and (cause.field, cause.value) == ("mu_sb", -0.5)
    finally:
        if started:
            ray.shutdown()


def test_errors_cross_multiprocessing():
    import multiprocessing as mp

    with mp.get_context("spawn").Pool(1) as pool:
        r = pool.apply_async(dataclasses.replace, (ss.BitRock(),), {"gamma_b_s_per_rad": float("nan")})
        with pytest.raises(ss.InvalidParameterError) as e:
            _within(120, lambda: r.get(timeout=110))
    assert e.value.field == "gamma_b_s_per_rad" and np.isnan(e.value.value)
