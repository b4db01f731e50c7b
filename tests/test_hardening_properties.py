"""Hardening (issue 9): property-based tests (hypothesis): every numeric field of EnvConfig /
Params over wide ranges and wrong types must either raise ValueError/TypeError naming the field
or run with finite outputs; wrong-shaped actions are refused and leave the env untouched. The
config properties run in a child process, so an abort (or a Rust panic that aborts) is reported
with the example that caused it.
"""

from __future__ import annotations

import dataclasses
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import stickslip
from stickslip import DrillStringEnv, EnvConfig
from stickslip.sb3 import DrillStringVecEnv
from stickslip.vector import DrillStringVectorEnv

from _helpers import ROOT, TINY

# ---------------------------------------------------------------- property-based: configs and actions
#
# Every field of EnvConfig (with its TopDrive, RateOfPenetration, RewardWeights, BitRock,
# DrillString and Section) and of Params, over wide ranges, extremes and wrong types: the
# result must be a ValueError/TypeError naming the field, or a short run with finite numbers.
# Each property runs in a child process (one per property, not per example), so that an
# abort is reported with the example that caused it instead of killing the test run.

#: FE steps × elements above which an accepted config is only constructed, not run.
RUN_BUDGET = 3.0e6


def _field_targets(kind: str) -> list[str]:
    from stickslip.env import RateOfPenetration, RewardWeights, TopDrive

    out: list[str] = []

    def add(prefix: str, cls: type, skip: tuple[str, ...] = ()) -> None:
        out.extend(prefix + f.name for f in dataclasses.fields(cls) if f.name not in skip)

    nested = ("string", "bit", "drive", "rop", "reward")
    if kind == "env":
        add("", EnvConfig, nested)
        add("drive.", TopDrive)
        add("rop.", RateOfPenetration)
        add("reward.", RewardWeights)
    else:
        add("", stickslip.Params, ("string", "bit"))
    add("bit.", stickslip.BitRock)
    add("string.", stickslip.DrillString, ("sections",))
    add("string.sections[0].", stickslip.Section)
    return out


def _build(kind: str, target: str, value: Any):
    """The EnvConfig (kind "env", on TINY) or Params (0.5 s) with ``target`` set to ``value``."""
    base: Any = EnvConfig(**TINY) if kind == "env" else stickslip.Params(duration_s=0.5)
    parts = target.split(".")
    if len(parts) == 1:
        return dataclasses.replace(base, **{target: value})
    if parts[0] == "string" and parts[1] == "sections[0]":
        s0, *rest = base.string.sections
        sec = dataclasses.replace(s0, **{parts[2]: value})
        return dataclasses.replace(base, string=dataclasses.replace(base.string, sections=(sec, *rest)))
    sub = dataclasses.replace(getattr(base, parts[0]), **{parts[1]: value})
    return dataclasses.replace(base, **{parts[0]: sub})


def _default_of(kind: str, target: str) -> Any:
    obj: Any = EnvConfig(**TINY) if kind == "env" else stickslip.Params(duration_s=0.5)
    for part in target.split("."):
        obj = obj.sections[0] if part == "sections[0]" else getattr(obj, part)
    return obj


def _cost(kind: str, obj: Any) -> float:
    n_el = sum(s.n_elements for s in obj.string.sections)
    if kind == "env":
        return (obj.warmup_s + 5 * obj.control_interval_s) / obj.dt_s * n_el
    return obj.duration_s / obj.dt_s * n_el


def _names_it(e: Exception, leaf: str) -> bool:
    """The message names the field, or it is the stability limit of the time step (any
    field of the string can move it; the message then names dt_s and the limit)."""
    m = str(e)
    return leaf in m or ("dt_s" in m and "unstable" in m and "2/omega_max" in m)


def _check_field(kind: str, target: str, value: Any) -> None:
    """The property itself (runs in the child process)."""
    leaf = target.split(".")[-1]
    what = f"{kind} {target} = {value!r}"
    try:
        obj = _build(kind, target, value)
    except (ValueError, TypeError) as e:
        assert _names_it(e, leaf), f"{what}: {type(e).__name__} does not name the field {leaf!r}: {e}"
        return
    except Exception as e:  # noqa: BLE001
        raise AssertionError(f"{what}: construction raised {type(e).__name__} (not ValueError/TypeError): {e}") from e
    default = _default_of(kind, target)
    if isinstance(default, bool):
        if not isinstance(value, (bool, np.bool_)):
            raise AssertionError(f"{what}: a bool field accepted a {type(value).__name__}")
    elif isinstance(value, (bool, np.bool_)) or isinstance(value, str) and not isinstance(default, str):
        raise AssertionError(f"{what}: accepted a {type(value).__name__} (must raise TypeError/ValueError naming {leaf!r})")
    if not _cost(kind, obj) <= RUN_BUDGET:
        return  # accepted and well-formed, but too long a run for a test
    try:
        if kind == "env":
            env = DrillStringEnv(obj)
            obs, info = env.reset(seed=0)
            outs = [(obs, 0.0, info)]
            rng = np.random.default_rng(0)
            for _ in range(5):
                obs, r, _, trunc, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
                outs.append((obs, r, info))
                if trunc:
                    break
        else:
            tr = stickslip.simulate(obj)
    except (ValueError, TypeError) as e:
        assert _names_it(e, leaf), f"{what}: accepted, then {type(e).__name__} at run time not naming {leaf!r}: {e}"
        return
    except Exception as e:  # noqa: BLE001
        raise AssertionError(f"{what}: accepted, then the run raised {type(e).__name__}: {e}") from e
    if kind == "env":
        for obs, r, info in outs:
            # MSE is +inf where the bit did not advance, the severity index where the bit's mean
            # speed over the episode is not positive (both documented); everything else finite
            not_turning = info.get("episode_bit_speed_mean_rad_s", 1.0) <= 0.0
            bad = [k for k, v in info.items() if np.ndim(v) == 0 and not isinstance(v, str) and not (
                np.isfinite(v) or k.endswith("mse_pa") and v == np.inf
                or not_turning and k.startswith("episode_severity_index") and v == np.inf)]
            assert np.all(np.isfinite(obs)) and np.isfinite(r) and not bad, (
                f"{what}: accepted, and the env returned non-finite numbers: info {[(k, info[k]) for k in bad]}, "
                f"reward {r}, obs {obs}")
    else:
        arrays = {k: getattr(tr, k) for k in ("t_s", "bit_displacement_rad", "bit_relative_velocity_rad_s",
                                             "bit_torque_nm", "surface_torque_nm")}
        bad = [k for k, v in arrays.items() if not np.all(np.isfinite(v))]
        assert not bad, f"{what}: accepted, and simulate() returned non-finite {bad}"


SPECIAL_VALUES: list[Any] = [
    5e-324, 1e-300, 1e-9, 0.0, -0.0, -1.0, -1e300, 0.5, 2.0, 100.0, 1e9, 1e30, 1e300,
    math.nan, math.inf, -math.inf, 10**30, -(10**30), 0, 1, 3,
    "1.0", "abc", "", True, False, None, [1.0], {"a": 1}, 1 + 2j, (0.1, 0.2), (math.nan, 1.0),
    "full", "surface", "paper", "karnopp", "stiff_pi", "z_torque",
]


def _values():
    from hypothesis import strategies as st

    return st.one_of(
        st.floats(allow_nan=True, allow_infinity=True),
        st.floats(min_value=-1e3, max_value=1e3),
        st.floats(min_value=0.0, max_value=5.0),
        st.integers(min_value=-(10**6), max_value=10**6),
        st.tuples(st.floats(allow_nan=True), st.floats(allow_nan=True)),
        st.text(max_size=5),
    )


def _checker(kind: str, target: str):
    def check(value: Any) -> None:
        print(f"EXAMPLE {kind} {target} = {value!r}", file=sys.stderr, flush=True)
        _check_field(kind, target, value)

    return check


def _run_property(kind: str, max_examples: int) -> None:
    """The hypothesis tests (called in the child process): for every field, the special values
    as explicit examples and ``max_examples`` drawn ones; prints each example to stderr before
    running it and raises listing every field that has a failing example."""
    from hypothesis import HealthCheck, example, given, settings

    failures = []
    for target in _field_targets(kind):
        prop = given(_values())(_checker(kind, target))
        for v in SPECIAL_VALUES:
            prop = example(v)(prop)
        prop = settings(max_examples=max_examples, deadline=None, database=None, derandomize=True,
                        suppress_health_check=list(HealthCheck), report_multiple_bugs=False)(prop)
        try:
            prop()
        except Exception as e:  # noqa: BLE001 (collected, reported together)
            failures.append(str(e).splitlines()[0] if str(e) else repr(e))
    if failures:
        raise AssertionError(f"{len(failures)} fields with a failing example:\n" + "\n".join(failures))


def _run_child(kind: str, max_examples: int) -> None:
    code = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        import test_hardening_properties as t
        t._run_property({kind!r}, {max_examples})
    """)
    env = dict(os.environ, RAYON_NUM_THREADS="1", PYTHONHASHSEED="0")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=900, cwd=ROOT, env=env)
    last = [ln for ln in r.stderr.splitlines() if ln.startswith("EXAMPLE ")]
    if r.returncode < 0 or r.returncode in (134, 139):
        raise AssertionError(f"lead-side: the process died (return code {r.returncode}) on "
                             f"{last[-1] if last else '?'}\n{r.stderr[-3000:]}")
    tail = "\n".join(ln for ln in r.stderr.splitlines() if not ln.startswith("EXAMPLE "))[-8000:]
    assert r.returncode == 0, f"property {kind} failed (lead-side unless the message says otherwise):\n{tail}"


def test_every_env_config_field_is_refused_by_name_or_runs_finite():
    pytest.importorskip("hypothesis")
    _run_child("env", 30)


def test_every_params_field_is_refused_by_name_or_runs_finite():
    pytest.importorskip("hypothesis")
    _run_child("params", 30)


def test_wrong_shaped_actions_are_refused_and_leave_the_env_untouched():
    pytest.importorskip("hypothesis")
    from hypothesis import given, settings
    from hypothesis import strategies as st
    from hypothesis.extra import numpy as hnp

    n = 3
    venv = DrillStringVectorEnv(n, **TINY)
    sb3 = DrillStringVecEnv(n, **TINY)

    @settings(max_examples=60, deadline=None, database=None, derandomize=True)
    @given(hnp.array_shapes(min_dims=0, max_dims=4, min_side=0, max_side=7),
           st.sampled_from([np.float32, np.float64, np.int64]))
    def prop(shape, dtype):
        if shape == (n, 2):
            return
        bad = np.ones(shape, dtype)
        venv.reset(seed=1)
        with pytest.raises(ValueError, match=r"shape"):
            venv.step(bad)
        sb3.seed(1)
        sb3.reset()
        with pytest.raises(ValueError, match=r"shape"):
            sb3.step(bad)
        # untouched: the next good step is that of a fresh reset with the same seed
        a = np.full((n, 2), 0.25, np.float32)
        o1 = venv.step(a)[0]
        o2 = sb3.step(a)[0]
        fresh = DrillStringVectorEnv(n, **TINY)
        fresh.reset(seed=1)
        assert np.array_equal(o1, fresh.step(a)[0]) and np.array_equal(o1, o2)

    prop()


def test_sizes_that_would_exhaust_memory_are_refused_by_name_not_aborted():
    # in a child with a 4 GB address-space limit: an attempted allocation would abort it
    code = textwrap.dedent("""
        import resource
        resource.setrlimit(resource.RLIMIT_AS, (4 << 30, 4 << 30))
        import stickslip as ss
        from stickslip.vector import DrillStringVectorEnv
        fine = ss.DrillString(sections=(ss.Section(length_m=1000.0, outer_diameter_m=0.127,
                                                   inner_diameter_m=0.095, n_elements=100000),))
        cases = {
            "num_envs": lambda: DrillStringVectorEnv(1000000, string=fine, dt_s=1e-6),
            "record_every": lambda: ss.monte_carlo(ss.Params(string=fine, dt_s=1e-6, duration_s=1000.0),
                                                    n_samples=10**8, seed=0, record_every=1),
            "n_samples": lambda: ss.monte_carlo(ss.Params(duration_s=1.0), n_samples=10**12, seed=0),
            "duration_s": lambda: ss.simulate(ss.Params(duration_s=1e300)),
        }
        for name, f in cases.items():
            try:
                f()
                print(name, "ACCEPTED")
            except (ValueError, TypeError, MemoryError) as e:
                print(name, type(e).__name__, str(e).replace("\\n", " "))
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=ROOT,
                       env=dict(os.environ, RAYON_NUM_THREADS="1"))
    assert r.returncode == 0, f"lead-side: the process died (return code {r.returncode}):\n{r.stdout}\n{r.stderr[-3000:]}"
    lines = dict(ln.split(" ", 1) for ln in r.stdout.splitlines())
    for name, msg in lines.items():
        assert "ACCEPTED" not in msg and name in msg, (name, msg)
    assert len(lines) == 4


@pytest.mark.parametrize("kw", [{"num_envs": v} for v in (0, -1, 2.5, "2", True, None, 10**7)]
                         + [{"max_episode_steps": v} for v in (0, -1, 2.5, "3", True)])
def test_vector_constructors_name_the_bad_argument(kw):
    name = next(iter(kw))
    for cls in (DrillStringVectorEnv, DrillStringVecEnv):
        if cls is DrillStringVecEnv and name == "max_episode_steps":
            continue
        args = dict(num_envs=2, **TINY)
        args.update(kw)
        with pytest.raises((ValueError, TypeError), match=name):
            cls(**args)
