"""The benchmark suite on Ray tasks: the same numbers as the serial run, resumable, outputs written by the driver."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

ray = pytest.importorskip("ray")

from stickslip.training import benchmark  # noqa: E402
from stickslip.training.evaluate import load_agent  # noqa: E402

# the smallest real suite: one scenario, PPO with 2 seeds (4096 steps each, the least one PPO
# update takes) and the generalist's 2 runs on Randomised, 2 validation and 4 held-out episodes
SMALL = ["--suite", "Paper", "--algos", "ppo", "--seeds", "2", "--ppo-steps", "2048", "--episodes", "4",
         "--validation", "2", "--workers", "2",
         "--config-overrides", '{"episode_s": 60.0, "metrics_start_s": 20.0}']  # Paper's env windows, not its ranking ones
RUNS = [f"{n}/ppo_s{s}" for n in ("Paper", "Randomised") for s in range(2)]
#: run.json entries that say when and how the run was launched, not what it computed
LAUNCH = ("started", "finished", "train_seconds", "command")


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False)
    yield
    ray.shutdown()


@pytest.fixture(scope="module")
def outs(tmp_path_factory, local_ray):
    root = tmp_path_factory.mktemp("bench")
    assert benchmark.main([*SMALL, "--serial", "--out", str(root / "serial")]) == 0
    assert benchmark.main([*SMALL, "--out", str(root / "ray")]) == 0
    return root / "serial", root / "ray"


def _doc(path: Path) -> dict:
    doc = json.loads(path.read_text())
    doc.pop("seconds", None)
    return doc


def test_the_ray_run_ran_on_ray_and_trained_every_run(outs):
    serial, on_ray = outs
    assert "6 tasks to run serially in this process" in (serial / "benchmark.log").read_text()
    assert "6 tasks to run on the Ray already running in this process" in (on_ray / "benchmark.log").read_text()
    for out in outs:
        for run in RUNS:
            assert "finished" in json.loads((out / "runs" / run / "run.json").read_text())
            assert (out / "runs" / run / "model.zip").stat().st_size > 1000


def test_ray_gives_the_serial_numbers_bit_for_bit(outs):
    serial, on_ray = outs
    assert _doc(serial / "Paper" / "tuning.json") == _doc(on_ray / "Paper" / "tuning.json")
    a, b = _doc(serial / "Paper" / "results.json"), _doc(on_ray / "Paper" / "results.json")
    names = [c["name"] for c in a["controllers"]]
    assert {"PPO", "generalist PPO"} <= set(names) and any("at PPO's set-point" in n for n in names)
    assert [(c["name"], c["run"]) for c in a["controllers"]] == [(c["name"], c["run"]) for c in b["controllers"]]
    for ca, cb in zip(a["controllers"], b["controllers"]):
        assert ca["seeds"] == cb["seeds"]
        assert ca["metrics"] == cb["metrics"], ca["name"]  # every per-episode metric, exactly
        assert ca["trace"] == cb["trace"] and ca["hardest"] == cb["hardest"]
    la, lb = (json.loads((o / "leaderboard.json").read_text()) for o in outs)
    # the same numbers; the provenance says how each was launched (the commit, then the command line)
    pa, pb = la.pop("provenance"), lb.pop("provenance")
    assert pa["measured_at"] == pb["measured_at"] and "--serial" in pa["command"] and "--serial" not in pb["command"]
    assert la == lb


def test_ray_trains_the_same_models(outs):
    serial, on_ray = outs
    obs = np.random.default_rng(0).uniform(-1, 1, (64, 7)).astype(np.float32)
    for run in RUNS:
        ra, rb = (json.loads((o / "runs" / run / "run.json").read_text()) for o in outs)
        assert {k: v for k, v in ra.items() if k not in LAUNCH} == {k: v for k, v in rb.items() if k not in LAUNCH}
        # no absolute machine path: the job as a module, the out folder by name, the config by its repository path
        assert ra["command"] == ["python", "-m", "stickslip.training.benchmark", *SMALL, "--serial", "--out", serial.name]
        assert ra["config_file"] == "envs/stickslip/training/configs/ppo.yaml"
        files = [{p.relative_to(o / "runs" / run).as_posix() for p in (o / "runs" / run).rglob("*")
                  if p.is_file() and "tb" not in p.parts} for o in outs]
        assert files[0] == files[1]
        (_, pa), (_, pb) = (load_agent(o / "runs" / run / "model.zip") for o in outs)
        n_obs = pa.observation_space.shape[0]
        x = np.resize(obs, (64, n_obs))
        assert np.array_equal(pa.predict(x, deterministic=True)[0], pb.predict(x, deterministic=True)[0])
        sa, sb = pa.state_dict(), pb.state_dict()
        assert sa.keys() == sb.keys() and all(np.array_equal(sa[k].numpy(), sb[k].numpy()) for k in sa)


def test_a_second_call_resumes_without_a_task(outs, monkeypatch, capsys):
    _, on_ray = outs
    before = {p: p.stat().st_mtime_ns for p in on_ray.rglob("*.json") if not p.name.startswith("leaderboard")}

    def no_ray(*args, **kwargs):
        raise AssertionError("a task was submitted to Ray although everything is cached")

    monkeypatch.setattr(benchmark, "run_ray", no_ray)
    assert benchmark.main([*SMALL, "--out", str(on_ray)]) == 0
    assert "0 of 4 training runs to do; 0 tasks to run" in capsys.readouterr().out
    assert before == {p: p.stat().st_mtime_ns for p in before}


def test_without_ray_it_runs_serially_or_says_what_to_install(outs, monkeypatch, capsys):
    serial, _ = outs
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    with pytest.raises(SystemExit):
        benchmark.main([*SMALL, "--address", "auto", "--out", str(serial)])
    assert "pip install 'stickslip[ray]'" in capsys.readouterr().err
    assert benchmark.main([*SMALL, "--out", str(serial)]) == 0  # cached: nothing to run
    io = capsys.readouterr()
    assert "Ray is not installed" in io.err and "tasks to run serially in this process" in io.out


def test_bad_flags_are_refused():
    with pytest.raises(SystemExit):
        benchmark.main([*SMALL, "--serial", "--address", "auto"])
    with pytest.raises(SystemExit):
        benchmark.main(["--workers", "0"])


def test_a_failed_task_and_its_dependents_are_reported_and_the_others_finish(local_ray):
    from tqdm import tqdm

    written, logs = {}, []
    tasks = [
        benchmark.Task("tune Moon", benchmark.tune_task, ("Moon", 1), 1, lambda out: written.update(moon=out)),
        benchmark.Task("evaluate Moon", benchmark.evaluate_task, ("Moon", benchmark.Output("tune Moon", 0), 1, []), 1,
                       lambda out: written.update(moon_eval=out)),
        benchmark.Task("tune Paper", benchmark.tune_task, ("Paper", 1), 1, lambda out: written.update(paper=out)),
    ]
    with tqdm(total=3, disable=True) as bar, pytest.raises(RuntimeError, match=r"2 of 3 tasks failed \(.*Moon"):
        benchmark.run_ray(tasks, bar, logs.append, max_cpus=1)
    assert set(written) == {"paper"} and written["paper"][0]["scenario"] == "Paper"
    assert any("tune Moon failed" in m and "unknown scenario" in m for m in logs)
