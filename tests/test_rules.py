"""Tests pinned to independent facts that catch mutants today's suite let through (issue 18):
the leaderboard ranks by the driller's rule, and the baseline tuning sees only the validation
episodes. (The Karnopp boundary is crates/stickslip-core/tests/stick_boundary.rs.)"""

from __future__ import annotations

from typing import Any

import numpy as np

from stickslip import evaluation as E
from stickslip import scenarios
from stickslip.training import benchmark
from stickslip.training.report import COLUMNS, rows_of

MH = 1.0 / 3600.0  # 1 m/h in m/s


def controller(name: str, severity: float, stick: float, rop_m_h: float, n: int = 8) -> dict[str, Any]:
    metrics = {key: [1.0] * n for key, *_ in COLUMNS}
    metrics.update(severity_index=[severity] * n, stick_fraction=[stick] * n, mean_rop_m_s=[rop_m_h * MH] * n,
                   stick_time_s=[stick * 100.0] * n, time_to_suppress_s=[5.0] * n)
    return {"name": name, "metrics": metrics}


def test_the_leaderboard_ranks_by_the_drillers_rule():
    # the driller's rule: among the controllers with a steady severity <= 0.1 and no sticking, the
    # highest ROP wins; the ones that break it follow, by severity; one that does not drill is last
    doc = {"controllers": [
        controller("calm but slow", 0.02, 0.0, 10.0),        # meets the rule
        controller("fast within the rule", 0.08, 0.0, 20.0),  # meets the rule, faster: first
        controller("sticks", 0.05, 0.1, 30.0),                # breaks it (sticks), though fastest and calmer
        controller("rough", 0.5, 0.0, 25.0),                  # breaks it (severity)
        controller("not drilling", 0.0, 0.0, 0.5),            # below 1 m/h
    ]}
    rows = rows_of(doc)
    assert [r["controller"] for r in rows] == ["fast within the rule", "calm but slow", "sticks", "rough",
                                                "not drilling"]
    assert [r["meets_rule"] for r in rows] == [True, True, False, False, True]
    assert [r["rank"] for r in rows] == [1, 2, 3, 4, 5]


class Recording:
    """DrillStringVectorEnv whose resets record their seeds."""

    seeds: list[int] = []

    def __init__(self, cls: type) -> None:
        self.cls = cls

    def __call__(self, *a: Any, **k: Any) -> Any:
        env = self.cls(*a, **k)
        reset = env.reset

        def recording_reset(*, seed: Any = None, options: Any = None) -> Any:
            Recording.seeds.extend(int(s) for s in np.atleast_1d(seed))
            return reset(seed=seed, options=options)

        env.reset = recording_reset
        return env


def test_the_baseline_tuning_runs_exactly_the_validation_episodes(monkeypatch):
    n_val = 2
    short = scenarios.config("RealisticSensing", episode_s=24.0, metrics_start_s=12.0, warmup_s=10.0)
    monkeypatch.setattr(scenarios, "config", lambda name, **kw: short)
    monkeypatch.setattr(E, "FAMILIES", ("torque_feedback",))
    monkeypatch.setattr(E, "stick_slip_frequency_hz", lambda cfg: 0.25)
    monkeypatch.setattr(E, "DrillStringVectorEnv", Recording(E.DrillStringVectorEnv))
    Recording.seeds = []
    doc, _ = benchmark.tune_task("RealisticSensing", n_val)
    # the validation seeds are their own set, disjoint from the held-out evaluation's
    val = E.validation_seeds(n_val)
    assert not set(val) & set(E.eval_seeds(1000))
    assert Recording.seeds and set(Recording.seeds) == set(val), sorted(set(Recording.seeds))
    assert doc["families"]["torque_feedback"]["validation_seeds"] == val
