"""Names Rust owns are defined once: the Python ``Literal`` types and name lists agree with
``_native``; the engine's reset rows are named records; the Monte Carlo limits come from Rust."""

from __future__ import annotations

import dataclasses
import typing

import numpy as np
import pytest

import stickslip as ss
from stickslip import _native, evaluation, scenarios
from stickslip.env import (
    DRIVE_MODES,
    OBSERVATIONS,
    DriveMode,
    FormationChange,
    Friction,
    ObservationKind,
    Reset,
    draw_reset,
)
from stickslip.model import MC_LIMITS, BitModel, HookKind, StickLaw


def test_literals_are_the_native_names():
    assert typing.get_args(DriveMode) == tuple(_native.DRIVE_MODES) == DRIVE_MODES
    assert typing.get_args(ObservationKind) == tuple(_native.OBSERVATIONS) == OBSERVATIONS
    assert typing.get_args(StickLaw) == tuple(_native.STICK_LAWS)
    assert typing.get_args(BitModel) == tuple(_native.BIT_MODELS)
    assert typing.get_args(HookKind) == tuple(_native.HOOK_KINDS)


def test_baseline_families_follow_the_drive_modes():
    assert set(evaluation.FAMILIES) == {"fixed", "startup", "driller"} | (set(DRIVE_MODES) - {"stiff_pi"})
    cfg = scenarios.config("Paper")
    for fam in evaluation.FAMILIES:  # every family has its search grid
        assert evaluation.candidates(fam, cfg, 0.2)
    from stickslip.training import evaluate as EV

    assert set(EV.GAIN_NAMES) == set(EV.BASELINE_NAMES) == set(evaluation.FAMILIES) | set(DRIVE_MODES)
    for fam, aliases in EV.GAIN_NAMES.items():
        assert set(aliases.values()) <= EV._gain_fields(fam), fam


def test_reset_rows_are_named_records():
    cfg = scenarios.config("FormationChange", formation_change_rate_per_s=0.5, episode_s=30.0, metrics_start_s=0.0)
    r = draw_reset(np.random.default_rng(0), cfg, {"start": "smooth"})
    assert isinstance(r.friction, Friction) and r.friction.mu_sb == cfg.bit.mu_sb
    assert r.warmup_drive == "torque_feedback" and r.warmup_intervals is None and r.cutting_scale == 1.0
    assert r.formations and all(isinstance(f, FormationChange) and isinstance(f.friction, Friction) for f in r.formations)
    assert [f.interval for f in r.formations] == sorted(f.interval for f in r.formations)
    rest = draw_reset(np.random.default_rng(0), cfg, {"start": "rest"})
    assert rest.warmup_intervals == 0 and rest.warmup_drive == "stiff_pi"
    # the engine reads them by attribute and names what is wrong
    b = _native.EnvBatch(cfg, 2)
    obs, info = np.zeros((2, cfg.obs_dim), np.float32), np.zeros((2, len(_native.INFO_KEYS)))
    b.reset(np.arange(2), [r, rest], obs, info)
    assert np.all(np.isfinite(obs)) and np.any(obs != 0)
    with pytest.raises(ss.InvalidParameterError, match=r"resets\[1\]\.warmup_drive"):
        b.reset(np.arange(2), [r, rest._replace(warmup_drive="pid")], obs, info)
    with pytest.raises(TypeError, match=r"resets\[0\]\.friction.*'mu_static'"):
        b.reset(np.arange(2), [r._replace(friction=(0.3, 0.3, 0.2, 0.9)), rest], obs, info)
    with pytest.raises(TypeError, match=r"resets\[0\]\.formations\[0\]\.cutting_scale"):
        bad = (r.formations[0]._replace(cutting_scale="big"),)
        b.reset(np.arange(2), [r._replace(formations=bad), rest], obs, info)
    with pytest.raises(ss.InvalidParameterError, match=r"resets\[0\]\.friction\.mu_cb|mu_cb"):
        b.reset(np.arange(2), [r._replace(friction=Friction(0.3, 0.3, 0.9, 0.9)), rest], obs, info)
    with pytest.raises(ValueError, match="2 indices but 1 resets"):
        b.reset(np.arange(2), [r], obs, info)
    assert isinstance(r, Reset)


def test_monte_carlo_limits_come_from_rust():
    assert MC_LIMITS == _native.MC_LIMITS and MC_LIMITS["n_samples"] >= 1e6 and MC_LIMITS["pdf_bins"] >= 1000
    n = int(MC_LIMITS["n_samples"]) + 1
    with pytest.raises(ss.InvalidParameterError, match=rf"n_samples = {n} is invalid.*{int(MC_LIMITS['n_samples'])}"):
        ss.monte_carlo(ss.Params(duration_s=0.1), n_samples=n)
    grid = ss.PdfGrid(-1.0, 1.0, int(MC_LIMITS["pdf_bins"]) + 1, -1.0, 1.0, 10)
    with pytest.raises(ss.InvalidParameterError, match="pdf_grid.n_q"):
        ss.monte_carlo(ss.Params(duration_s=0.1), n_samples=2, snapshot_times_s=[0.05], pdf_grid=grid)


def test_the_density_grid_is_checked_by_its_rows_and_its_errors_name_its_fields():
    # the bin counts are rows of FIELD_BOUNDS (the core checks them with those rows); every
    # error names a field of PdfGrid, also where only the core checks (an edge against the other)
    rows = _native.FIELD_BOUNDS["PdfGrid"]
    assert set(rows) == {"n_q", "n_u"} and rows["n_q"]["max"] == rows["n_u"]["max"] == MC_LIMITS["pdf_bins"]
    p = ss.Params(duration_s=0.1)
    fields = {f"pdf_grid.{f.name}" for f in dataclasses.fields(ss.PdfGrid)}
    for grid, field in [(ss.PdfGrid(1.0, 0.0, 5, 0.0, 1.0, 5), "pdf_grid.q_max_rad"),
                        (ss.PdfGrid(0.0, 1.0, 5, 1.0, 1.0, 5), "pdf_grid.u_max_rad_s"),
                        (ss.PdfGrid(0.0, 1.0, 5, 0.0, 1.0, int(rows["n_u"]["max"]) + 1), "pdf_grid.n_u")]:
        with pytest.raises(ss.InvalidParameterError) as e:
            ss.monte_carlo(p, n_samples=2, snapshot_times_s=[0.05], pdf_grid=grid)
        assert e.value.field == field and field in fields
    # the core's own check of a count, past the Python one: the same name and range
    args = (2, 0, 1, [0.05], (0.0, 1.0, 0, 0.0, 1.0, 5), None, 0.05, 1.5)
    with pytest.raises(ss.InvalidParameterError, match=rf"\[1, {int(rows['n_q']['max'])}\]") as e:
        _native.monte_carlo(p, args)
    assert (e.value.field, e.value.value) == ("pdf_grid.n_q", 0)


def test_the_paper_string_is_the_rust_default():
    assert ss.DrillString() == ss.DrillString(**{  # the default string, as Rust exports it
        "sections": tuple(ss.Section(**x) for x in _native.DEFAULTS["DrillString"]["sections"]),
        "tip_inertia_kg_m2": _native.DEFAULTS["DrillString"]["tip_inertia_kg_m2"]})
    assert scenarios.DEEP_STRING.sections[1] == ss.DrillString().sections[1]
    assert scenarios.DEEP_STRING.sections[0].length_m == 5000.0
    assert not hasattr(scenarios, "DRILLSTRING_ID")  # one constant for the env id: stickslip.ENV_ID
