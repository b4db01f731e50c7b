"""Issue 14: a ranking that measures drilling (the ROP tolerance, the grids, MSE n/a, settle times),
the reward's steady-severity term, and a leaderboard the code reproduces (provenance, --verify)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import stickslip
from stickslip import evaluation as E
from stickslip import scenarios
from stickslip.env import INFO_KEYS, DrillStringEnv, EnvConfig, RewardWeights
from stickslip.training import benchmark, reproduce
from stickslip.training.report import fmt_cell, return_rank_correlation, rows_of, table

from _helpers import ROOT

MH = 1 / 3600.0  # 1 m/h in m/s


# -- the driller's rule: ROPs within what a set-point sustains count as equal --


def test_rop_tiers_group_rops_within_the_tolerance():
    assert E.rop_tolerance_m_s(1 * MH) == E.ROP_TOLERANCE_M_S  # 0.1 m/h at low ROP
    assert E.rop_tolerance_m_s(30 * MH) == pytest.approx(0.3 * MH)  # 1 % at 30 m/h
    # 22.95 leads; 22.92 is within 1 % of it (0.23 m/h); 22.5 is not; 11.4 is far below
    assert E.rop_tiers([22.5 * MH, 22.95 * MH, 11.4 * MH, 22.92 * MH]) == [1, 0, 2, 0]
    assert E.rop_tiers([5.0 * MH, 5.05 * MH]) == [0, 0] and E.rop_tiers([5.0 * MH, 5.2 * MH]) == [1, 0]


def _result(rop_mh: float, sev: float, stick: float = 0.0) -> E.EpisodeResults:
    n = 4
    return E.EpisodeResults("x", "stiff_pi", list(range(n)), {
        "severity_index": np.full(n, sev), "stick_fraction": np.full(n, stick), "mean_rop_m_s": np.full(n, rop_mh * MH)})


def test_the_drillers_rule_takes_the_lower_severity_among_equal_rops():
    c = [E.Candidate("torque_feedback", 15.0, 5e5, {"feedback_gain": k}) for k in (1.0, 0.5, 0.25, 2.0)]
    # k = 1 leads by a transient 0.03 m/h at a severity of 0.09; k = 0.5 is as productive and smoother;
    # k = 2 has a higher ROP but sticks
    res = [_result(22.95, 0.09), _result(22.92, 0.014), _result(22.5, 0.01), _result(30.0, 0.05, stick=0.1)]
    assert E.drillers_choice(c, res) == (1, True)
    # a real ROP lead (beyond the tolerance) still wins
    res[0] = _result(23.5, 0.09)
    assert E.drillers_choice(c, res) == (0, True)


def test_the_leaderboard_ranks_equal_rops_by_severity_and_shows_a_non_driller_mse_as_na():
    def ctrl(name, rop_mh, sev, mse):
        m = {k: [1.0] * 4 for k in ("stick_fraction", "time_to_suppress_s", "stick_time_s", "torque_cycles_per_min",
                                    "peak_bit_speed_rad_s")}
        m.update(stick_fraction=[0.0] * 4, severity_index=[sev] * 4, mean_rop_m_s=[rop_mh * MH] * 4, mse_pa=[mse] * 4)
        return {"name": name, "run": "", "metrics": m}

    doc = {"controllers": [ctrl("torque_feedback: k 1", 22.95, 0.09, 1.9e9), ctrl("z_torque: κ 0.1", 22.92, 0.03, 1.9e9),
                           ctrl("fixed: (15.0 rad/s, 100 kN)", 0.0, 0.01, 4.3e22)]}
    rows = rows_of(doc)
    assert [r["controller"] for r in rows] == ["z_torque: κ 0.1", "torque_feedback: k 1", "fixed: (15.0 rad/s, 100 kN)"]
    na = rows[2]
    assert na["mse_pa"] == [None, None, None] and "does not drill" in na["mse_na"]
    assert rows[0]["mse_pa"][0] == pytest.approx(1.9e9) and "mse_na" not in rows[0]
    assert fmt_cell(na["mse_pa"], 1e-6) == "n/a" and "| n/a |" in table(rows)
    assert "4300000000000000" not in table(rows)
    from stickslip.training.report import _safe

    assert json.loads(json.dumps(_safe(rows)))[2]["mse_pa"] == [None, None, None]


def test_the_evaluation_report_shows_a_non_driller_mse_as_na():
    n = 3
    r = E.EpisodeResults("fixed at 100 kN", "stiff_pi", list(range(n)), {k: np.ones(n) for k, *_ in E.METRICS})
    r.metrics["mean_rop_m_s"] = np.zeros(n)
    r.metrics["mse_pa"] = np.full(n, 4.3e22)
    d = E.EpisodeResults("drills", "stiff_pi", list(range(n)), {k: np.ones(n) for k, *_ in E.METRICS})
    d.metrics["mean_rop_m_s"] = np.full(n, 20 * MH)
    rows = E.summarise([r, d])
    assert math.isnan(rows[0]["mse_pa"]) and "does not drill" in rows[0]["mse_na"] and rows[1]["mse_na"] == ""
    md = E.markdown_table(rows)
    assert "| n/a |" in md and "43000000000000000" not in md


def test_grid_edges_name_a_gain_at_the_end_of_its_grid():
    g = E.DRIVE_GAIN_GRIDS["torque_feedback"]["feedback_gain"]
    assert E.grid_edges({"family": "torque_feedback", "params": {"feedback_gain": max(g)}}) == {"feedback_gain": max(g)}
    assert E.grid_edges({"family": "torque_feedback", "params": {"feedback_gain": 0.5}}) == {}
    assert E.grid_edges({"family": "startup", "params": {"wob_ramp_s": 10.0}}) == {}
    # Z-Torque's low-pass off (0 s) is the end of its range, not an edge to reach past; 0.3 s is an edge
    z = {"ztorque_kappa": 0.1, "ztorque_lowpass_s": 0.0}
    assert E.grid_edges({"family": "z_torque", "params": z}) == {}
    assert E.grid_edges({"family": "z_torque", "params": z | {"ztorque_lowpass_s": 0.3}}) == {"ztorque_lowpass_s": 0.3}
    # the gains that won held-out (issue 14: k = 0.25, 0.5) and the old grids' chosen edges lie inside
    assert min(g) < 0.25 and 1.0 < max(g)
    kappa = E.DRIVE_GAIN_GRIDS["z_torque"]["ztorque_kappa"]
    kp = E.DRIVE_GAIN_GRIDS["soft_speed"]["soft_kp_impedances"]
    assert min(kappa) < 0.1 and max(kp) > 2.0


def test_ranking_windows_are_scenario_fields_and_the_tuning_records_its_configuration():
    for sc in scenarios.SCENARIOS.values():
        cfg = sc.ranking_config()
        assert cfg.episode_s - cfg.metrics_start_s >= 60.0, sc.name  # a minute of steady drilling at least
        # the steady part starts after the drives have settled (benchmarks/windows.py settle: docs/benchmark/windows.md)
        assert cfg.metrics_start_s >= sc.config.metrics_start_s
        assert scenarios.ranking_config(sc.name, episode_s=cfg.episode_s + 1).episode_s == cfg.episode_s + 1
    doc, _ = benchmark.tune_task("Paper", 1, {"episode_s": 4.0, "metrics_start_s": 1.0, "warmup_s": 2.0}, ["fixed"])
    assert doc["config"]["episode_s"] == 4.0 and list(doc["families"]) == ["fixed"]


def test_settle_time_of_a_drive_leaving_developed_stick_slip():
    cfg = scenarios.config("Paper", episode_s=90.0, metrics_start_s=0.0)
    ch = {"family": "torque_feedback", "speed_rad_s": 15.0, "wob_n": 5e5, "params": {"feedback_gain": 0.5}}
    (t_fb,) = E.settle_times([E.tuned_controller(ch, cfg)], cfg, E.validation_seeds(2))
    # each episode starts in developed stick-slip: the first window (20 s) covers it, so torque feedback
    # settles at the earliest after one window, and before the final third of the episode
    assert np.all(t_fb >= E.SUPPRESS_WINDOW_S) and np.all(t_fb <= 60.0 + E.SUPPRESS_WINDOW_S), t_fb


# -- the reward's steady-severity term --


def _window_ssi(hist: list[tuple[float, float, float]], n: int) -> float:
    last = hist[-n:]
    lo, hi = min(x[0] for x in last), max(x[1] for x in last)
    mean = sum(x[2] for x in last) / len(last)
    return min((hi - lo) / (2 * mean), 2.0) if mean > 0 else 2.0


def test_the_severity_term_is_the_windowed_severity_of_the_bit_speed():
    assert "reward_severity" in INFO_KEYS
    w = RewardWeights(severity=1.7, severity_window_s=2.0)
    cfg = EnvConfig(episode_s=12.0, warmup_s=10.0, metrics_start_s=0.0, reward=w)
    env = DrillStringEnv(cfg)
    env.reset(seed=3, options={"warm_action": [-0.6, 0.5]})
    n = round(w.severity_window_s / cfg.control_interval_s)
    hist: list[tuple[float, float, float]] = []
    seen = []
    for t in range(cfg.max_episode_steps):
        a = np.array([-0.6, 0.5] if t < 60 else [-0.5, 0.4], dtype=np.float32)
        _, reward, _, _, info = env.step(a)
        hist.append((info["bit_speed_min_rad_s"], info["bit_speed_max_rad_s"], info["bit_speed_rad_s"]))
        parts = sum(info[k] for k in INFO_KEYS if k.startswith("reward_"))
        assert reward == pytest.approx(parts, rel=1e-12, abs=1e-12)
        if t >= n - 1:  # the window lies inside the episode: recomputed from the info
            assert info["reward_severity"] == pytest.approx(-w.severity * _window_ssi(hist, n), rel=1e-9, abs=1e-12), t
        seen.append(-info["reward_severity"] / w.severity)
    # in developed stick-slip (the bit stops: a windowed severity near 1 or more) ...
    assert min(seen) > 0.5, min(seen)
    # ... and far less in smooth drilling at a high speed and the lowest WOB (the smooth corner of the map)
    env.reset(seed=3, options={"warm_action": [1.0, -1.0]})
    for _ in range(cfg.max_episode_steps):
        _, _, _, _, info = env.step(np.array([1.0, -1.0], dtype=np.float32))
    assert -info["reward_severity"] / w.severity < 0.25  # the friction noise alone (S = 15) gives about 0.11


def test_severity_weight_zero_keeps_the_reward_bits_and_lanes_agree():
    from stickslip.vector import DrillStringVectorEnv

    kw = dict(episode_s=3.0, warmup_s=5.0, metrics_start_s=0.0)
    base = EnvConfig(**kw)
    off = EnvConfig(**kw, reward=RewardWeights(severity=0.0, severity_window_s=7.0))
    on = EnvConfig(**kw, reward=RewardWeights(severity=2.0, severity_window_s=1.5))
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (30, 3, 2)).astype(np.float32)
    out = {}
    for key, cfg in (("base", base), ("off", off), ("on", on)):
        v = DrillStringVectorEnv(3, config=cfg)
        v.reset(seed=[5, 6, 7])
        rs, sev = [], []
        for a in acts:
            _, r, _, _, info = v.step(a)
            rs.append(r.copy())
            sev.append(np.asarray(info["reward_severity"]).copy())
        out[key] = (np.array(rs), np.array(sev))
        v.close()
    assert np.array_equal(out["base"][0], out["off"][0]) and not np.any(out["off"][1])
    assert np.all(out["on"][1] < 0)
    # one lane of the single env gives the same bits as lane 1 of the vector env
    env = DrillStringEnv(on)
    env.reset(seed=6)
    for t, a in enumerate(acts):
        _, r, _, _, info = env.step(a[1])
        assert r == out["on"][0][t, 1] and info["reward_severity"] == out["on"][1][t, 1], t


def test_the_severity_window_is_checked():
    with pytest.raises(ValueError, match=r"reward.severity_window_s = 0 is invalid: must be in \(0, 120\]"):
        EnvConfig(reward=RewardWeights(severity_window_s=0.0))
    with pytest.raises(ValueError, match="reward.severity = inf is invalid"):
        EnvConfig(reward=RewardWeights(severity=math.inf))


def test_the_return_rank_correlation_is_scipys():
    from stickslip.training.report import COLUMNS

    def ctrl(name, sev, ret):
        m = {k: [0.0] * 3 for k, *_ in COLUMNS}
        m.update(severity_index=[sev] * 3, mean_rop_m_s=[20 * MH] * 3, episode_return=[ret] * 3)
        return {"name": name, "run": "", "metrics": m}

    doc = {"controllers": [ctrl("a", 0.01, 9.0), ctrl("b", 0.02, 8.0), ctrl("c", 0.05, 7.0), ctrl("d", 0.2, 1.0)]}
    rc = return_rank_correlation(doc)
    assert rc["spearman_rho"] == pytest.approx(1.0) and rc["kendall_tau"] == pytest.approx(1.0)
    doc["controllers"][0]["metrics"]["episode_return"] = [0.0] * 3  # the best controller gets the lowest return
    rc = return_rank_correlation(doc)
    assert rc["spearman_rho"] == pytest.approx(-0.2) and rc["kendall_tau"] == pytest.approx(0.0)


# -- a leaderboard the code reproduces --


TINY = ["--suite", "Paper", "--algos", "", "--episodes", "3", "--validation", "1", "--serial",
        "--families", "fixed", "--config-overrides",
        json.dumps({"episode_s": 3.0, "metrics_start_s": 1.0, "warmup_s": 2.0})]


@pytest.fixture(scope="module")
def tiny_suite(tmp_path_factory):
    out = tmp_path_factory.mktemp("suite") / "out"
    assert benchmark.main([*TINY, "--out", str(out)]) == 0
    return out


def test_the_leaderboard_records_its_provenance(tiny_suite):
    p = json.loads((tiny_suite / "leaderboard.json").read_text())["provenance"]
    assert len(p["commit"]) == 40 and p["measured_at"] == p["commit"][:7]
    assert p["command"].startswith("python -m stickslip.training.benchmark --suite Paper")
    assert p["versions"]["stickslip"] == stickslip.__version__ and p["versions"]["numpy"] == np.__version__
    assert {"gymnasium", "stable-baselines3", "torch", "scipy"} <= set(p["versions"])
    fp = p["fingerprint"]
    assert fp == reproduce.fingerprint() and all(len(fp[k]) == 64 for k in ("package", "core", "native"))
    assert p["machine"]["simd"] in p["machine"]["simd_available"] and p["machine"]["cpu"]
    assert p["config_overrides"]["episode_s"] == 3.0
    assert str(tiny_suite) not in json.dumps(p)  # no machine path: the out folder by name only


def test_verify_reproduces_a_tiny_suite_and_names_a_changed_value(tiny_suite, tmp_path, capsys):
    assert benchmark.main(["--verify", str(tiny_suite), "--verify-episodes", "2"]) == 0
    assert "every value reproduced bit for bit" in capsys.readouterr().out
    # a mutant: one stored per-episode value one ulp off
    import shutil

    bad = tmp_path / "bad"
    shutil.copytree(tiny_suite, bad)
    doc = json.loads((bad / "Paper" / "results.json").read_text())
    victim = next(c for c in doc["controllers"] if c["name"] == rows_of(doc)[0]["controller"])
    victim["metrics"]["severity_index"][1] = float(np.nextafter(victim["metrics"]["severity_index"][1], 1.0))
    (bad / "Paper" / "results.json").write_text(json.dumps(doc))
    assert benchmark.main(["--verify", str(bad), "--verify-episodes", "2"]) == 1
    out = capsys.readouterr().out
    assert "verify: FAILED: 1 values of 1 rows differ" in out and f"Paper / {victim['name']}" in out
    assert "severity_index" in out and f"seed {victim['seeds'][1]}" in out


def test_a_finished_suite_is_published_as_it_is_and_the_readme_block_quotes_it(tiny_suite, tmp_path):
    from stickslip.training import report

    docs = tmp_path / "benchmark"
    report.publish(tiny_suite, docs)
    assert (docs / "leaderboard.json").read_bytes() == (tiny_suite / "leaderboard.json").read_bytes()
    assert (docs / "leaderboard.md").read_bytes() == (tiny_suite / "leaderboard.md").read_bytes()
    assert (docs / "Paper_pareto.png").read_bytes() == (tiny_suite / "Paper_pareto.png").read_bytes()
    ep = json.loads((docs / "suite" / "Paper_episodes.json").read_text())
    saved = json.loads((tiny_suite / "Paper" / "results.json").read_text())
    assert [c["metrics"] for c in ep["controllers"]] == [c["metrics"] for c in saved["controllers"]]
    assert all("trace" not in c and "hardest" not in c for c in ep["controllers"])
    # the published copy is what --verify and the README read
    assert benchmark.main(["--verify", str(docs / "suite"), "--verify-episodes", "1"]) == 0
    lb = json.loads((docs / "leaderboard.json").read_text())
    block = report.readme_results(lb)
    p = lb["provenance"]
    assert block.startswith(f"These figures were measured at commit `{p['measured_at']}` by `{p['command']}`")
    assert f"wall time {report._hours(p['wall']['seconds'])}" in block and "It records no versions" not in block
    best, agent = report.best_of(lb["scenarios"]["Paper"]["rows"])
    assert agent is None and f"| Paper | {best['controller']} | {fmt_cell(best['severity_index'], 1)} |" in block
    assert best["controller"] == rows_of(saved)[0]["controller"]  # the leaderboard's first classical row
    with pytest.raises(FileNotFoundError, match="no leaderboard.json"):
        report.publish(tmp_path / "nothing", tmp_path / "d")


def test_a_second_call_resumes_and_other_sources_redo_the_work(tiny_suite, tmp_path, monkeypatch, capsys):
    import shutil

    out = tmp_path / "out"
    shutil.copytree(tiny_suite, out)
    assert benchmark.main([*TINY, "--out", str(out)]) == 0
    assert "0 tasks to run" in capsys.readouterr().out
    fp = dict(reproduce.fingerprint(), package="0" * 64)  # as if the sources had changed
    monkeypatch.setattr(reproduce, "fingerprint", lambda: fp)
    assert benchmark.main([*TINY, "--out", str(out)]) == 0
    log = capsys.readouterr().out
    assert "tune Paper: cached by other sources" in log and "2 tasks to run" in log
    assert json.loads((out / "Paper" / "tuning.json").read_text())["fingerprint"] == fp


def test_committed_agent_records_carry_one_commit_and_no_machine_path():
    runs = sorted((ROOT / "models").glob("*/*/run.json"))
    assert runs
    for p in runs:
        doc = json.loads(p.read_text())
        commit = doc["versions"]["git_commit"]
        assert isinstance(commit, str) and len(commit) == 40 and int(commit, 16) >= 0, p
        text = p.read_text()
        assert '"/' not in text and "/home/" not in text and "/work/" not in text and "/tmp/" not in text, p
