"""The drive-mode and observation tables exported by the Rust core agree with the rest of `_native`
and with what the env does (names, gains and their ranges, entries per observation kind)."""

import dataclasses

import numpy as np
import pytest

import stickslip
from stickslip import _native
from stickslip.env import DrillStringEnv, EnvConfig, TopDrive


def test_the_drive_mode_table_names_the_modes_and_their_topdrive_fields():
    table = _native.DRIVE_MODE_TABLE
    assert [d["name"] for d in table] == _native.DRIVE_MODES
    fields = {f.name for f in dataclasses.fields(TopDrive)}
    seen = []
    for d in table:
        assert d["doc"] and isinstance(d["inner_stiff_pi"], bool)
        for p in d["gains"] + d["tuning"]:
            assert p["field"] in fields and p["field"] in _native.DEFAULTS["TopDrive"]
            assert p["min"] <= _native.DEFAULTS["TopDrive"][p["field"]] <= p["max"], p
            assert p["unit"] and p["doc"]
            seen.append(p["field"])
    assert len(seen) == len(set(seen)), "a gain belongs to one mode"


@pytest.mark.parametrize("mode", _native.DRIVE_MODES)
def test_each_gain_is_checked_against_the_range_of_the_table(mode):
    spec = next(d for d in _native.DRIVE_MODE_TABLE if d["name"] == mode)
    for p in spec["gains"] + spec["tuning"]:
        EnvConfig(drive=TopDrive(mode=mode, **{p["field"]: p["max"]}))  # the bounds are allowed
        for bad in (p["min"] - 1.0, p["max"] * 2.0 + 1.0, float("nan")):
            with pytest.raises(stickslip.InvalidParameterError) as e:
                EnvConfig(drive=TopDrive(mode=mode, **{p["field"]: bad}))
            assert e.value.field == f"drive.{p['field']}"


def test_the_observation_table_gives_every_kind_its_named_entries():
    table = _native.OBSERVATION_TABLE
    assert [o["name"] for o in table] == _native.OBSERVATIONS
    for o in table:
        names = [e["name"] for e in o["entries"]]
        assert _native.OBSERVATION_ENTRIES[o["name"]] == names
        assert len(names) == _native.OBS_DIMS[o["name"]] == len(set(names))
        assert names[: _native.OBS_BASE_DIM] == _native.OBSERVATION_ENTRIES["surface"]
        assert all(e["doc"] and e["normalised_by"] for e in o["entries"])


@pytest.mark.parametrize("kind", _native.OBSERVATIONS)
def test_the_env_observes_as_many_entries_as_the_table_lists(kind):
    env = DrillStringEnv(config=EnvConfig(observation=kind, warmup_s=1.0, episode_s=2.0, metrics_start_s=0.0))
    obs, _ = env.reset(seed=3)
    assert obs.shape == (len(_native.OBSERVATION_ENTRIES[kind]),)
    obs, *_ = env.step(np.zeros(2, np.float32))
    assert np.isfinite(obs).all()
