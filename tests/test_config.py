"""One way from plain data to an EnvConfig: ``make_config`` behind ``gymnasium.make``, the
vector envs, ``--env-kwargs``/YAML (``scenarios.env_config``) and ``run.json``; EnvSpec JSON
round-trips for every registered id; reward functions by name; baselines with their own gains
named on the command line, reproducing a leaderboard row."""

from __future__ import annotations

import dataclasses
import json
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.registration import EnvSpec

import stickslip as ss
from stickslip import scenarios
from stickslip.env import REWARD_FNS, make_config, register_reward_fn
from stickslip.sb3 import DrillStringVecEnv

from _helpers import ROOT

IDS = [i for i in gym.registry if i.startswith("stickslip/")]
SHORT = {"episode_s": 4.0, "metrics_start_s": 0.0, "warmup_s": 1.0}


def test_every_id_is_registered_with_plain_data():
    assert ss.ENV_ID in IDS and len(IDS) == 1 + sum(1 + len(s.previous) for s in ss.SCENARIOS.values())
    for i in IDS:
        kw = gym.spec(i).kwargs
        assert json.loads(json.dumps(kw)) == kw  # JSON-serialisable, unchanged by a round trip


@pytest.mark.parametrize("env_id", IDS)
def test_env_spec_json_round_trips(env_id):
    env = gym.make(env_id, **SHORT)
    back = gym.make(EnvSpec.from_json(env.spec.to_json()))  # as Minari's recover_environment rebuilds it
    want = ss.EnvConfig() if env_id == ss.ENV_ID else scenarios.config(env_id)
    assert env.unwrapped.config == back.unwrapped.config == make_config(want, **SHORT)
    o1, _ = env.reset(seed=3)
    o2, _ = back.reset(seed=3)
    assert np.array_equal(o1, o2)
    a = np.array([0.3, -0.2], np.float32)
    assert np.array_equal(env.step(a)[0], back.step(a)[0])


def test_config_from_plain_data():
    for s in ss.SCENARIOS.values():
        d = s.config.to_dict()
        assert json.loads(json.dumps(d)) == d
        assert make_config(d) == s.config == ss.EnvConfig.from_dict(d)
        assert make_config(dataclasses.asdict(s.config)) == s.config
    # a part as a mapping replaces only those fields of the base's part
    base = scenarios.config("DeepWell")
    cfg = make_config(base, drive={"mode": "z_torque", "ztorque_kappa": 0.5}, warmup_speed_action=[0.0, 0.5])
    assert cfg.drive == dataclasses.replace(base.drive, mode="z_torque", ztorque_kappa=0.5)
    assert cfg.string == base.string and cfg.warmup_speed_action == (0.0, 0.5)
    # the string: sections as mappings of Section fields
    secs = [dataclasses.asdict(x) for x in base.string.sections]
    assert make_config(string={"sections": secs}).string == dataclasses.replace(ss.EnvConfig().string,
                                                                                sections=base.string.sections)
    # the dataclass takes mappings for its parts too (over the part's defaults)
    assert ss.EnvConfig(drive={"mode": "soft_speed"}).drive == ss.TopDrive(mode="soft_speed")
    with pytest.raises(TypeError, match=r"unknown EnvConfig field\(s\) \['episode_len'\]"):
        make_config(episode_len=3.0)
    with pytest.raises(TypeError, match=r"unknown TopDrive field\(s\) \['gain'\] in drive"):
        make_config(drive={"gain": 1.0})
    with pytest.raises(ss.InvalidParameterError, match="ztorque_kappa"):
        make_config(drive={"ztorque_kappa": -1.0})
    with pytest.raises(TypeError, match="config must be"):
        make_config(3)  # type: ignore[arg-type]


def test_gym_make_env_kwargs_and_the_vector_envs_share_one_path():
    kw = {"drive": {"mode": "z_torque"}, "episode_s": 90.0, "smooth_wob_action": [-0.5, 0.0]}
    want = scenarios.env_config("stickslip/RealisticSensing-v0", kw)  # --env-kwargs, YAML, run.json
    assert want.drive.mode == "z_torque" and want.observation == "surface" and want.episode_s == 90.0
    assert gym.make("stickslip/RealisticSensing-v0", **kw).unwrapped.config == want
    assert gym.make_vec("stickslip/RealisticSensing-v0", 2, **kw).unwrapped.config == want
    assert DrillStringVecEnv("stickslip/RealisticSensing-v0", num_envs=3, **kw).config == want
    v = DrillStringVecEnv("stickslip/RealisticSensing-v0", num_envs=8)
    assert v.num_envs == 8 and v.config == scenarios.config("stickslip/RealisticSensing-v0")
    # the existing call forms
    assert DrillStringVecEnv(2, scenarios.config("Telemetry")).config == scenarios.config("Telemetry")
    assert DrillStringVecEnv(num_envs=2, episode_s=60.0).config == ss.EnvConfig(episode_s=60.0)
    assert DrillStringVecEnv().num_envs == 16
    with pytest.raises(TypeError, match="num_envs is given twice"):
        DrillStringVecEnv(2, num_envs=3)
    with pytest.raises(ValueError, match="not a registered env"):
        scenarios.env_config("stickslip/Nope-v0")


def test_reward_functions_by_name():
    assert REWARD_FNS["default"] is None
    env = gym.make(ss.ENV_ID, reward_fn="default", **SHORT)
    assert env.unwrapped.reward_name == "default" and env.unwrapped.reward_fn is None

    def rop_only(info):
        return 1.0 + 2.0 * info["reward_rop"]

    if "test_rop_only" not in REWARD_FNS:
        register_reward_fn("test_rop_only", rop_only)
    with pytest.raises(ValueError, match="already registered"):
        register_reward_fn("test_rop_only", lambda i: 0.0)
    env = gym.make(ss.ENV_ID, reward_fn="test_rop_only", **SHORT)
    assert json.loads(env.spec.to_json())["kwargs"]["reward_fn"] == "test_rop_only"  # recorded as plain data
    env.reset(seed=1)
    _, r, _, _, info = env.step(np.array([0.5, 0.5], np.float32))
    assert r == 1.0 + 2.0 * info["reward_rop"]
    venv = DrillStringVecEnv(ss.ENV_ID, num_envs=2, reward_fn="test_rop_only", **SHORT)
    assert venv.reward_name == "test_rop_only"
    venv.seed(1)
    venv.reset()
    _, rv, _, infos = venv.step(np.full((2, 2), 0.5, np.float32))
    assert np.array_equal(rv, np.float32([1.0 + 2.0 * i["reward_rop"] for i in infos]))
    with pytest.raises(ValueError, match="reward_fn = 'nope' is invalid"):
        gym.make(ss.ENV_ID, reward_fn="nope")
    # a pickled env keeps its reward by name (a lambda would not pickle)
    back = pickle.loads(pickle.dumps(env.unwrapped))
    assert back.reward_name == "test_rop_only" and back.reward_fn is rop_only
    assert ss.make_config is make_config


def test_evaluate_names_every_leaderboard_baseline_with_its_gains():
    from stickslip.training import evaluate as EV

    assert set(ss.evaluation.FAMILIES) <= set(EV.BASELINE_NAMES)
    s = EV.parse_baseline("torque_feedback:k=0.25,speed=12,wob=3.5e5")
    assert (s.family, s.params, s.speed_rad_s, s.wob_n) == ("torque_feedback", {"feedback_gain": 0.25}, 12.0, 3.5e5)
    assert EV.parse_baseline("startup:ramp=10").params == {"wob_ramp_s": 10.0}
    assert EV.parse_baseline("driller:threshold=0.2,hold_s=5").params == {"threshold": 0.2, "hold_s": 5.0}
    assert EV.parse_baseline("soft_speed:kp=2,f_t=0.25").params == {"soft_kp_impedances": 2.0, "soft_tuning_hz": 0.25}
    with pytest.raises(ValueError, match="z_torque has no gain 'k'"):
        EV.parse_baseline("z_torque:k=1")
    with pytest.raises(ValueError, match="unknown baseline 'pid'"):
        EV.parse_baseline("pid:k=1")
    with pytest.raises(ValueError, match="is not a number"):
        EV.parse_baseline("driller:threshold=high")
    cfg = scenarios.config("Paper")
    c = EV.parse_baseline("driller:threshold=0.2,speed=12.6,wob=3e5").controller(cfg)
    assert isinstance(c.policy, ss.controllers.DrillerRule) and c.policy.threshold == 0.2 and c.drive_mode == "stiff_pi"
    c = EV.parse_baseline("stiff_pi:kp=20").controller(cfg)
    assert c.drive_mode == "stiff_pi" and c.config(cfg).drive.stiff_kp_impedances == 20.0


@pytest.fixture(scope="module")
def paper_board():
    """The leaderboard's held-out evaluation of Paper-v0's tuned baselines (the committed tuning),
    by the benchmark's own task, on its first 2 episodes."""
    from stickslip.training import benchmark

    tuning = json.loads((ROOT / "docs" / "benchmark" / "suite" / "Paper_tuning.json").read_text())
    doc, _ = benchmark.evaluate_task("Paper", tuning, 2, [])
    return tuning, doc["controllers"]


@pytest.mark.parametrize("family", ["torque_feedback", "startup", "driller"])
def test_a_leaderboard_row_is_reproduced_from_the_command_line(tmp_path, paper_board, family):
    """A tuned baseline of the leaderboard, named with its gains and set-point on evaluate's
    command line, gives the leaderboard's numbers on the same held-out episodes."""
    from stickslip.training import evaluate as EV

    tuning, board = paper_board
    choice = tuning["families"][family]
    gains = ",".join(f"{k}={v!r}" for k, v in choice["params"].items())
    spec = f"{family}:{gains},speed={choice['speed_rad_s']!r},wob={choice['wob_n']!r}"
    assert EV.main(["--env", "stickslip/Paper-v0", spec, "--episodes", "2", "--no-map", "--out", str(tmp_path)]) == 0
    got = json.loads((tmp_path / "results.json").read_text())["episodes"][spec]
    row = next(c for c in board if c["name"].startswith(f"{family}: "))
    assert got["seeds"] == row["seeds"] and got["drive_mode"] == row["drive_mode"]
    for k in ("severity_index", "stick_fraction", "mean_rop_m_s", "surface_torque_max_nm", "time_to_suppress_s"):
        assert got[k] == row["metrics"][k], k
