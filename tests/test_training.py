"""Training, evaluation against random friction and the benchmark report (issue 4)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

import stickslip
import stickslip as ss
from stickslip import controllers as C
from stickslip import evaluation as E
from stickslip.training import evaluate as ev
from stickslip.training import train as tr

from _helpers import ROOT

FAST = ss.EnvConfig(episode_s=10.0, warmup_s=5.0, metrics_start_s=2.0)
torch.set_num_threads(1)


def tiny_config(tmp_path: Path, algo: str, env_id: str = "stickslip/DrillString-v0") -> Path:
    hp = {
        "ppo": "n_envs: 4\nn_timesteps: 1024\npolicy: MlpPolicy\nn_steps: 128\nbatch_size: 128\nn_epochs: 2\n"
        "policy_kwargs: \"dict(net_arch=[16, 16])\"\n",
        "sac": "n_envs: 2\nn_timesteps: 400\npolicy: MlpPolicy\nlearning_starts: 100\nbatch_size: 32\n"
        "train_freq: 2\ngradient_steps: 1\npolicy_kwargs: \"dict(net_arch=[16, 16])\"\n",
    }[algo]
    p = tmp_path / f"{algo}.yaml"
    p.write_text(f"{env_id}:\n" + "".join("  " + line + "\n" for line in hp.splitlines()))
    return p


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_short_training_saves_reloads_and_evaluates(tmp_path, algo):
    out = tmp_path / "run"
    final = tr.train(algo, tiny_config(tmp_path, algo), out, seed=1, env_config_override=FAST, eval_freq=200,
                     n_eval_episodes=2, progress_bar=False)
    assert final.is_file() and (out / "best_model.zip").is_file()
    run = json.loads((out / "run.json").read_text())
    assert run["algo"] == algo and run["num_timesteps"] >= run["timesteps"] > 0
    assert {"torch", "stable_baselines3", "gymnasium", "stickslip"} <= set(run["versions"])
    assert (out / "config.yaml").is_file() and any((out / "tb").iterdir())
    # the final model against the best validation checkpoint, on the same validation episodes (issue 14)
    v = run["validation"]
    log = np.load(out / "eval" / "evaluations.npz")
    assert v["evaluations"] == len(log["timesteps"]) >= 1
    assert v["best_mean_reward"] == pytest.approx(float(log["results"].mean(axis=1).max()), rel=1e-6)  # npz: float32
    assert v["best_at_timestep"] in log["timesteps"].tolist()
    assert v["final_worse_than_best"] == (v["final_mean_reward"] < v["best_mean_reward"])
    summary = tr.collapse_summary([out / "run.json"])
    assert summary["recorded"] == 1 and summary["final_worse_than_best"] == int(v["final_worse_than_best"])
    name, model = ev.load_agent(final)
    assert name == algo
    res = E.evaluate([C.Controller(algo, model)], FAST, n_episodes=4)[0]
    assert res.seeds == E.eval_seeds(4)
    for k in ("severity_index", "stick_fraction", "mean_rop_m_s"):
        assert res.metrics[k].shape == (4,) and np.all(np.isfinite(res.metrics[k]))
    # deterministic actions: evaluating again gives the same numbers
    res2 = E.evaluate([C.Controller(algo, model)], FAST, n_episodes=4)[0]
    assert np.array_equal(res.metrics["severity_index"], res2.metrics["severity_index"])


def test_seed_sets_are_disjoint_and_reproducible():
    train = {s * 1000 + i for s in range(E.TRAIN_SEED_MAX // 1000) for i in range(0, 1000, 97)}
    ev_s, val_s = set(E.eval_seeds(500)), set(E.validation_seeds(500))
    assert max(train) < E.TRAIN_SEED_MAX <= min(ev_s)
    assert not (ev_s & val_s) and not (train & ev_s) and not (train & val_s)
    assert E.eval_seeds(3) == E.eval_seeds(3) == [E.EVAL_SEED_BASE + i for i in range(3)]
    with pytest.raises(ValueError, match="seed"):
        tr.train("ppo", ROOT / "envs/stickslip/training/configs/ppo.yaml", Path("/tmp/never"), seed=E.TRAIN_SEED_MAX)
    a = E.evaluate([C.baseline("fixed", FAST)], FAST, n_episodes=3)[0]
    b = E.evaluate([C.baseline("fixed", FAST)], FAST, n_episodes=3)[0]
    assert all(np.array_equal(a.metrics[k], b.metrics[k]) for k in a.metrics)


def test_bootstrap_interval_of_a_known_sample():
    rng = np.random.default_rng(0)
    x = rng.normal(5.0, 2.0, 400)
    m, lo, hi = E.bootstrap_ci(x, n_boot=4000)
    half = 1.96 * x.std(ddof=1) / np.sqrt(x.size)
    assert m == pytest.approx(x.mean())
    assert lo == pytest.approx(m - half, abs=0.03) and hi == pytest.approx(m + half, abs=0.03)
    # coverage: the 95 % interval holds the true mean about 95 % of the time
    hits = sum(lo <= 5.0 <= hi for lo, hi in (E.bootstrap_ci(rng.normal(5.0, 2.0, 60), n_boot=500, seed=s)[1:]
                                             for s in range(200)))
    assert 0.88 <= hits / 200 <= 0.99
    assert E.iqm([np.arange(1, 101)])[0] == pytest.approx(50.5)
    p, lo2, hi2 = E.iqm([rng.normal(1, 1, 50), rng.normal(1, 1, 50), rng.normal(1, 1, 50)])
    assert lo2 < p < hi2 and lo2 < 1.0 < hi2
    assert np.isnan(E.bootstrap_ci([np.nan])[0])


def test_report_is_written_with_table_and_plots(tmp_path):
    cfg = FAST
    res = E.evaluate([C.baseline(n, cfg, speed_rad_s=8.0, wob_n=3.5e5) for n in ("fixed", "z_torque")], cfg, 6)
    from stickslip.vector import stick_slip_map

    paths = E.write_report(res, tmp_path, cfg, stick_slip_map(cfg, 3, 3))
    text = paths["report"].read_text()
    assert "| controller |" in text and "| fixed |" in text and "| z_torque |" in text
    for key in ("bars", "traces", "map"):
        assert paths[key].stat().st_size > 10_000, key
        assert f"({paths[key].name})" in text
    rows = paths["csv"].read_text().splitlines()
    assert len(rows) == 3 and rows[0].startswith("controller,")
    doc = json.loads(paths["json"].read_text())
    assert {r["controller"] for r in doc["summary"]} == {"fixed", "z_torque"}
    assert len(doc["episodes"]["fixed"]["severity_index"]) == 6


def test_fixed_setting_and_baselines():
    cfg = ss.EnvConfig()
    f = C.FixedSetting.at(cfg, 9.0, 3.0e5)
    assert cfg.setpoints(f.action) == pytest.approx((9.0, 3.0e5))
    a, _ = f.predict(np.zeros((3, cfg.obs_dim), np.float32))
    assert a.shape == (3, 2) and np.all(a == f.action)
    assert [c.drive_mode for c in (C.baseline(n, cfg) for n in C.BASELINES)] == ["stiff_pi", *ss.env.DRIVE_MODES]
    assert len(C.fixed_sweep(cfg, 3, 2)) == 6
    with pytest.raises(ValueError, match="unknown baseline"):
        C.baseline("pid", cfg)
    with pytest.raises(ValueError, match="speed_rad_s"):
        cfg.action_for(50.0, 3e5)
    with pytest.raises(ValueError, match="n_episodes"):
        E.evaluate([C.baseline("fixed", cfg)], cfg, 0)


def run_module(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout)


def test_evaluate_cli_bad_arguments(tmp_path):
    r = run_module("stickslip.training.evaluate", "bogus", "--out", str(tmp_path))
    assert r.returncode == 2 and "neither a model file nor a baseline" in r.stderr
    r = run_module("stickslip.training.evaluate", str(tmp_path / "missing.zip"), "--out", str(tmp_path))
    assert r.returncode == 2 and "does not exist" in r.stderr
    r = run_module("stickslip.training.evaluate", "fixed", "--episodes", "0", "--out", str(tmp_path))
    assert r.returncode == 2 and "--episodes = 0" in r.stderr
    r = run_module("stickslip.training.train", "--algo", "ppo", "--config", str(tmp_path / "none.yaml"))
    assert r.returncode == 2 and "does not exist" in r.stderr


def test_evaluate_cli_writes_a_report(tmp_path):
    r = run_module("stickslip.training.evaluate", "fixed", "torque_feedback", "--episodes", "4", "--out", str(tmp_path), "--no-map")
    assert r.returncode == 0, r.stderr[-2000:]
    assert "| torque_feedback |" in r.stdout and (tmp_path / "report.md").is_file()


def test_ctrl_c_saves_the_model(tmp_path):
    out = tmp_path / "run"
    p = subprocess.Popen(
        [sys.executable, "-m", "stickslip.training.train", "--algo", "ppo", "--timesteps", "100000000", "--out", str(out),
         "--no-progress"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        # SIGINT at its default in the child, so that Python installs its Ctrl-C handler even when
        # the tests run with SIGINT ignored (started as a background job)
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        deadline = time.time() + 120
        while not (out / "run.json").exists() and time.time() < deadline and p.poll() is None:
            time.sleep(0.2)
        time.sleep(2.0)
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:  # never leave a 1e8-step training behind
            p.kill()
            p.wait()
    assert p.returncode == 130, err[-2000:]
    assert (out / "model.zip").is_file() and "interrupted" in err


def test_rl_zoo3_trains_on_the_env(tmp_path):
    pytest.importorskip("rl_zoo3")
    r = run_module(
        "rl_zoo3.train", "--algo", "ppo", "--env", ss.ENV_ID, "--gym-packages", "stickslip",
        "--conf-file", "envs/stickslip/training/configs/ppo.yaml", "-n", "4096", "--log-folder", str(tmp_path), "--eval-freq", "-1",
    )
    assert r.returncode == 0, r.stderr[-3000:]
    assert list(tmp_path.rglob("stickslip-DrillString-v0.zip"))


def test_training_envs_use_their_own_seeds_and_validation_is_fixed():
    from stable_baselines3 import PPO

    from stickslip.sb3 import DrillStringVecEnv

    env = DrillStringVecEnv(3, config=FAST)
    PPO("MlpPolicy", env, seed=7, n_steps=64, batch_size=64)  # SB3 seeds the env with 7 here ...
    env.seed(7000)  # ... so stickslip.training.train reseeds it afterwards
    ref = DrillStringVecEnv(3, config=FAST)
    ref.seed(7000)
    assert np.array_equal(env.reset(), ref.reset())
    val = DrillStringVecEnv(3, config=FAST, reset_seed=E.VALIDATION_SEED_BASE)
    first = val.reset()
    val.step(np.zeros((3, 2), np.float32))
    assert np.array_equal(val.reset(), first)  # the same validation episodes at every evaluation
    src = (ROOT / "envs/stickslip/training/train.py").read_text()
    assert src.index("make_model(algo") < src.index("env.seed(seed * 1000)")


def test_train_records_the_env_and_evaluate_rebuilds_it(tmp_path):
    # a surface-observation scenario with an option from the command line
    out = tmp_path / "run"
    r = subprocess.run(
        [sys.executable, "-m", "stickslip.training.train", "--algo", "ppo", "--env", "stickslip/RealisticSensing-v0",
         "--env-kwargs", '{"episode_s": 6.0, "metrics_start_s": 0.0, "warmup_s": 2.0, "drive": {"feedback_lowpass_s": 4.0}, '
         '"reward_fn": "default"}', "--timesteps", "512",
         "--config", str(tiny_config(tmp_path, "ppo", "stickslip/RealisticSensing-v0")), "--no-progress",
         "--torch-threads", "1", "--out", str(out)],
        capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert r.returncode == 0, r.stderr[-3000:]
    run = json.loads((out / "run.json").read_text())
    assert run["env_id"] == "stickslip/RealisticSensing-v0" and run["env_kwargs"]["episode_s"] == 6.0
    assert run["torch_threads"] == 1 and run["env_config"]["observation"] == "surface"
    assert run["reward_fn"] == "default" and run["env_kwargs"]["drive"] == {"feedback_lowpass_s": 4.0}
    from stickslip.training.evaluate import run_config

    cfg = run_config(out / "model.zip")
    assert cfg is not None and cfg.observation == "surface" and cfg.episode_s == 6.0 and cfg.surface_torque_noise_nm > 0
    assert cfg.drive == stickslip.TopDrive(feedback_lowpass_s=4.0)  # the part's other fields kept
    assert stickslip.EnvConfig.from_dict(run["env_config"]) == cfg
    # evaluate with no env option: it uses the run's own env (9 observations), and a baseline beside it
    rep = tmp_path / "report"
    r = subprocess.run([sys.executable, "-m", "stickslip.training.evaluate", str(out / "model.zip"), "torque_feedback",
                        "--episodes", "2", "--no-map", "--out", str(rep)], capture_output=True, text=True, timeout=300,
                       cwd=ROOT)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "PPO" in (rep / "report.md").read_text() and "observation 'surface'" in (rep / "report.md").read_text()
