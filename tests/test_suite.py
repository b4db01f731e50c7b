"""The benchmark suite (issue 7): scenarios, baselines tuned by the driller's rule, the suite end to end."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import stickslip
from stickslip import evaluation as E
from stickslip import metrics, scenarios
from stickslip.training.report import _hours as report_hours
from stickslip.vector import DrillStringVectorEnv, stick_slip_map

from _helpers import ROOT

SHORT = dict(episode_s=6.0, warmup_s=3.0, metrics_start_s=0.0)
IDS = [s.id for s in scenarios.SCENARIOS.values()]


@pytest.mark.parametrize("env_id", IDS)
def test_every_scenario_is_registered_passes_both_checkers_and_is_deterministic(env_id):
    assert env_id in gym.registry
    env = gym.make(env_id, **SHORT)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(env.unwrapped)
    acts = np.random.default_rng(0).uniform(-1, 1, (40, 2)).astype(np.float32)

    def run(seed):
        o, i = env.reset(seed=seed)
        out = [o]
        for a in acts:
            o, r, te, tr, i = env.step(a)
            out.append(np.r_[o, r])
            if tr:
                break
        return np.concatenate(out)

    assert np.array_equal(run(3), run(3))
    assert not np.array_equal(run(3), run(4))
    # the vector env gives the same episodes
    v = gym.make_vec(env_id, num_envs=2, **SHORT)
    o, _ = v.reset(seed=3)
    assert np.array_equal(o[0], env.reset(seed=3)[0])


def test_paper_is_the_original_env_and_the_others_differ_as_documented():
    assert scenarios.config("Paper") == stickslip.EnvConfig()
    rs = scenarios.config("RealisticSensing")
    assert rs.observation == "surface" and rs.sensors.torque_noise_nm > 0 and rs.start_rest_probability > 0
    assert not rs.sensors.ideal and scenarios.config("stickslip/RealisticSensing-v0").surface_torque_noise_nm > 0
    tel = scenarios.config("Telemetry")
    assert tel.observation == "telemetry" and tel.downhole_delay_s >= 5.0 and tel.downhole_period_s >= 2.0
    assert gym.make("stickslip/Telemetry-v0").observation_space.shape == (12,)
    assert scenarios.config("FormationChange").formation_change_rate_per_s > 0
    rnd = scenarios.config("Randomised")
    assert rnd.varies_per_episode and rnd.randomize_friction
    with pytest.raises(ValueError, match="unknown scenario"):
        scenarios.scenario("Moon")


def test_deep_well_first_mode_near_01_hz_and_stick_slip_everywhere_under_the_stiff_drive():
    cfg = scenarios.config("DeepWell")
    f1 = stickslip.natural_frequencies(cfg.string).frequency_hz[0]
    assert 0.09 < f1 < 0.11
    m = stick_slip_map(cfg, 5, 5)
    assert m.drive_mode == "stiff_pi"
    assert m.stick_slip_share == 1.0, m.stick_fraction
    assert np.all(m.severity_index > 0.5)


def test_formation_changes_really_change_the_friction_in_the_kernel():
    cfg = scenarios.config("FormationChange", formation_change_rate_per_s=0.5, episode_s=30.0, metrics_start_s=0.0)
    env = stickslip.DrillStringEnv(cfg)
    env.reset(seed=5)
    seen = [env.formation()]
    for _ in range(300):
        env.step(np.array([1.0, 1.0], np.float32))
        f = env.formation()
        if f != seen[-1]:
            seen.append(f)
    assert len(seen) >= 3, seen  # ~15 expected changes in 30 s
    lo, hi = cfg.formation_mu_static_range
    for f in seen[1:]:
        assert lo <= f["mu_static"] <= hi and f["mu_sb"] == f["mu_static"]
        a, b = cfg.formation_cutting_scale_range
        assert a <= f["cutting_scale"] <= b
        r = f["mu_cb"] / f["mu_sb"]
        assert cfg.formation_mu_kinetic_ratio_range[0] <= r <= cfg.formation_mu_kinetic_ratio_range[1]
    # the same seed, the same changes; the vector env reads back the same
    env.reset(seed=5)
    v = DrillStringVectorEnv(1, config=cfg)
    v.reset(seed=5)
    for _ in range(300):
        env.step(np.array([1.0, 1.0], np.float32))
        v.step(np.array([[1.0, 1.0]], np.float32))
    assert env.formation() == v._b.formation(0) == seen[-1]


def test_start_kinds_are_drawn_and_can_be_fixed():
    cfg = scenarios.config("RealisticSensing", **SHORT)
    env = stickslip.DrillStringEnv(cfg)
    kinds = [env.reset(seed=s)[1]["start"] for s in range(40)]
    assert set(kinds) == {"stick_slip", "smooth", "rest"}
    o, i = env.reset(seed=0, options={"start": "rest"})
    assert i["start"] == "rest" and i["bit_speed_rad_s"] == 0.0 and np.all(o[:3] * cfg.speed_max_rad_s < 0.5)
    o, i = env.reset(seed=0, options={"start": "smooth"})
    assert i["start"] == "smooth" and i["stuck_fraction"] == 0.0
    with pytest.raises(ValueError, match="start"):
        env.reset(seed=0, options={"start": "flying"})


def test_sensor_noise_is_on_the_observation_not_on_the_physics():
    quiet = scenarios.config("RealisticSensing", surface_speed_noise_rad_s=0.0, surface_torque_noise_nm=0.0,
                             wob_noise_n=0.0, **SHORT)
    noisy = scenarios.config("RealisticSensing", **SHORT)
    e1, e2 = stickslip.DrillStringEnv(quiet), stickslip.DrillStringEnv(noisy)
    o1, i1 = e1.reset(seed=1)
    o2, i2 = e2.reset(seed=1)
    d_obs, same_info = [], True
    for _ in range(30):
        a = np.array([0.5, 0.5], np.float32)
        o1, _, _, _, i1 = e1.step(a)
        o2, _, _, _, i2 = e2.step(a)
        same_info &= i1["bit_speed_rad_s"] == i2["bit_speed_rad_s"]
        d_obs.append((o2[3] - o1[3]) * noisy.drive.torque_limit_nm)
    assert same_info  # the friction noise stream is not touched by the sensors
    assert np.std(d_obs) == pytest.approx(noisy.surface_torque_noise_nm, rel=0.4)


def test_randomised_draws_a_string_per_episode_and_the_vector_env_steps_them_in_one_engine():
    from stickslip import _native
    from stickslip.vector import DrillStringVectorEnv

    cfg = scenarios.config("Randomised", **SHORT)
    assert _native.episode_pipe_lengths(cfg) == [1000.0 + 500.0 * j for j in range(9)]
    env = stickslip.DrillStringEnv(cfg)
    drawn = set()
    for s in range(8):
        env.reset(seed=s)
        drawn.add(env._batch.string_index(0))
    assert len(drawn) >= 4 and env._engine_config is cfg  # one engine for every episode
    # sub-env i of one native batch is the single env seeded 10 + i, bit for bit, on its own string
    n = 6
    v = DrillStringVectorEnv(n, config=cfg)
    assert v._b.engine is not None and not v._b.per_env
    obs, _ = v.reset(seed=10)
    acts = np.random.default_rng(1).uniform(-1, 1, (20, n, 2))
    singles = [stickslip.DrillStringEnv(cfg) for _ in range(n)]
    want = [e.reset(seed=10 + i)[0] for i, e in enumerate(singles)]
    assert np.array_equal(obs, np.array(want))
    assert [v._b.engine.string_index(i) for i in range(n)] == [e._batch.string_index(0) for e in singles]
    assert len({e._batch.string_index(0) for e in singles}) > 1
    for a in acts:
        obs, rew, _, _, _ = v.step(a)
        for i, e in enumerate(singles):
            o, r, *_ = e.step(a[i])
            assert np.array_equal(o, obs[i]) and r == rew[i]
    # the earlier version (a length from the whole range, an engine per episode) is still registered
    old = gym.make("stickslip/Randomised-v0", **SHORT)
    old.reset(seed=0)
    assert old.unwrapped.config.pipe_length_buckets == 0 and old.unwrapped._engine_config.pipe_length_range_m == (0.0, 0.0)


def test_whole_episode_metrics_by_hand():
    # rainflow: the ASTM E1049 example
    counts: dict[float, float] = {}
    for r, c in metrics.rainflow([-2, 1, -3, 5, -1, 3, -4, 4, -2]):
        counts[r] = counts.get(r, 0) + c
    assert counts == {3.0: 0.5, 4.0: 1.5, 6.0: 0.5, 8.0: 1.0, 9.0: 0.5}
    # 50 intervals of stick-slip then calm: suppressed when the first calm 20-interval window starts
    lo = np.r_[np.zeros(50), np.full(100, 9.5)]
    hi = np.r_[np.full(50, 20.0), np.full(100, 10.5)]
    w = metrics.windowed_severity(lo, hi, np.full(150, 10.0), 20)
    assert metrics.time_to_suppress(w, 0.1) == pytest.approx(5.0)
    assert metrics.time_to_suppress(w[:40], 0.1) == np.inf


def test_baseline_tuning_is_deterministic_and_follows_the_drillers_rule():
    cfg = scenarios.config("RealisticSensing", episode_s=30.0, metrics_start_s=15.0)
    seeds = E.validation_seeds(3)
    a = E.tune("torque_feedback", cfg, seeds, 0.25)
    b = E.tune("torque_feedback", cfg, seeds, 0.25)
    assert a == b
    assert len(a["candidates"]) == 9 * len(E.DRIVE_GAIN_GRIDS["torque_feedback"]["feedback_gain"])
    ok = [c for c in a["candidates"] if c["severity_index"] <= 0.1 and c["stick_fraction"] == 0.0]
    if a["met_rule"]:
        assert a["label"] == max(ok, key=lambda c: c["mean_rop_m_s"])["label"] or any(
            c["mean_rop_m_s"] == max(x["mean_rop_m_s"] for x in ok) and c["label"] == a["label"] for c in ok)
    else:
        assert not ok
    # the chosen controller runs on held-out episodes
    r = E.evaluate([E.tuned_controller(a, cfg)], cfg, 2)[0]
    assert r.drive_mode == "torque_feedback" and np.all(np.isfinite(r.metrics["severity_index"]))


def test_a_tiny_suite_runs_end_to_end(tmp_path):
    out = tmp_path / "suite"
    cmd = [sys.executable, "-m", "stickslip.training.benchmark", "--suite", "RealisticSensing,DeepWell", "--seeds", "1",
           "--ppo-steps", "2048", "--sac-steps", "300", "--episodes", "4", "--validation", "2", "--out", str(out),
           "--config-overrides", '{"episode_s": 120.0, "metrics_start_s": 60.0}',  # shorter than the ranking windows
           "--models", str(tmp_path / "models")]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=900, cwd=ROOT)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    doc = json.loads((out / "leaderboard.json").read_text())
    assert set(doc["scenarios"]) == {"RealisticSensing", "DeepWell"}
    for name, sc in doc["scenarios"].items():
        names = {row["controller"] for row in sc["rows"]}
        assert {"PPO", "SAC", "generalist PPO"} <= names
        assert sum(n.startswith(f) for n in names for f in E.FAMILIES) >= len(E.FAMILIES)
        assert sc["sentence"].startswith(f"**{name}**")
        for f in ("pareto", "hardest", "map"):
            assert (out / f"{name}_{f}.png").stat().st_size > 10_000
    run = json.loads((tmp_path / "models" / "DeepWell" / "ppo_s0" / "run.json").read_text())
    # one commit, the suite's, and the sources' fingerprint (issue 14); the leaderboard lists the runs' commits
    assert run["versions"]["git_commit"] == doc["provenance"]["commit"] and run["fingerprint"] == doc["provenance"]["fingerprint"]
    assert doc["provenance"]["run_commits"] == [doc["provenance"]["commit"]]
    fb = doc["provenance"]["final_against_best"]  # these runs are too short for a validation evaluation
    assert fb["recorded"] + fb["not_recorded"] == 5 and "validation" in run
    md = (out / "leaderboard.md").read_text()
    assert "In one sentence per scenario" in md and "stickslip/DeepWell-v1" in md
    # the leaderboard states what every controller sensed
    assert doc["scenarios"]["DeepWell"]["sensing"] == scenarios.sensing(scenarios.config("DeepWell"))
    assert "Sensing (every controller): shared sensors (drives, Z-Torque's estimate and agent)" in md
    # what it cost, measured: the call's wall time and every task's own time, each run's steps/s
    wall, ts = doc["provenance"]["wall"], doc["provenance"]["task_seconds"]
    [call] = wall["calls"]
    assert call["finished"] and call["tasks_done"] == call["tasks"] == 2 + 5 + 2 and wall["seconds"] == call["wall_s"] > 0
    assert set(ts["tune"]) == set(ts["evaluate"]) == {"RealisticSensing", "DeepWell"} and all(ts["tune"].values())
    assert len(ts["train"]) == 5 and all(t["steps_per_s"] == t["num_timesteps"] / t["train_seconds"] > 0 for t in ts["train"])
    assert sum(ts["tune"].values()) + sum(t["train_seconds"] for t in ts["train"]) < call["wall_s"] * 2  # 2 workers
    assert f"wall time {report_hours(wall['seconds'])}" in md and "5 training runs" in md
    # a second call resumes: nothing is trained or evaluated again, and its wall time adds to the first's
    r2 = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert r2.returncode == 0 and "0 of 5 training runs to do" in r2.stdout + r2.stderr
    wall2 = json.loads((out / "leaderboard.json").read_text())["provenance"]["wall"]
    assert len(wall2["calls"]) == 2 and wall2["calls"][0] == call and wall2["calls"][1]["tasks"] == 0
    assert wall2["seconds"] == call["wall_s"] + wall2["calls"][1]["wall_s"]
