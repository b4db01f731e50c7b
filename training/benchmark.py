"""The benchmark suite: tuned baselines and trained agents on every scenario, one leaderboard.

    python -m training.benchmark [--suite all|NAME[,NAME...]] [--seeds 5] [--algos ppo,sac]
        [--ppo-steps N] [--sac-steps N] [--episodes 100] [--validation 16] [--workers 2] [--out out/benchmark]

For each scenario of :mod:`stickslip.scenarios` (``--suite``):

1. **Baselines, tuned as an engineer would**: every family of
   :data:`stickslip.evaluation.FAMILIES` (the best fixed setting; SoftSpeed at the
   measured stick-slip frequency with its gain swept; Z-Torque's κ; torque feedback's
   gain; a start-up schedule; the driller's rule) is searched over its grid on the
   validation episodes and chosen by the driller's rule — the highest ROP with a
   steady-state severity index ≤ 0.1 and no sticking (:func:`~stickslip.evaluation.tune`).
2. **Agents**: PPO and SAC with ``--seeds`` training seeds each (hyperparameters per
   scenario in ``training/configs/<algo>.yaml``); each run is a separate process with
   one torch thread, ``--workers`` at a time. The PPO agents of ``Randomised`` are the
   generalist, evaluated on every scenario (on its surface observation).
3. **Held-out evaluation** of everything on the same ``--episodes`` test seeds, and the
   tuned drives also at the agents' own mean set-point.
4. **Leaderboard** (``leaderboard.md`` and ``.json``): every metric as the
   interquartile mean with a 95 % stratified bootstrap interval (training runs, then
   episodes), a Pareto plot (ROP against severity) and the hardest episodes' traces per
   scenario, the fixed-setting stick-slip map, and one sentence per scenario saying which
   controller wins and by how much.

Everything is cached in ``--out`` (tuning, runs, evaluations): a second call resumes
where the first stopped. ROP in this model depends only on the mean speed and WOB, so
controllers are ranked by severity, then stick time, then MSE; ROP is reported.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import shutil
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np

CONFIGS = Path(__file__).parent / "configs"
ALGOS = ("ppo", "sac")
#: The scenario whose PPO agents are the generalist, evaluated everywhere.
GENERALIST = "Randomised"


def _train_task(algo: str, scenario_id: str, seed: int, steps: int | None, out: str) -> str:
    """One training run in a fresh process (one torch thread; no progress bar)."""
    os.environ.setdefault("RAYON_NUM_THREADS", "1")
    from training.train import train

    train(algo, CONFIGS / f"{algo}.yaml", Path(out), seed=seed, timesteps=steps, progress_bar=False,
          env_id=scenario_id, torch_threads=1)
    return out


def _finished(run_dir: Path) -> bool:
    try:
        return "finished" in json.loads((run_dir / "run.json").read_text())
    except (OSError, ValueError):
        return False


def _json_safe(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, np.ndarray):
        return _json_safe(x.tolist())
    if isinstance(x, (float, np.floating)):
        return float(x) if np.isfinite(x) else None
    if isinstance(x, (np.integer,)):
        return int(x)
    return x


def _metrics_from_json(d: dict[str, list[float | None]]) -> dict[str, np.ndarray]:
    return {k: np.array([np.inf if v is None else v for v in vs], dtype=float) for k, vs in d.items()}


def tune_scenario(name: str, out: Path, n_val: int, log: Any) -> dict[str, Any]:
    """Tune every baseline family of scenario ``name`` (cached in ``out/<name>/tuning.json``)."""
    from stickslip import evaluation as E
    from stickslip import scenarios

    path = out / name / "tuning.json"
    if path.exists():
        return json.loads(path.read_text())
    cfg = scenarios.config(name)
    t0 = time.perf_counter()
    f_ss = E.stick_slip_frequency_hz(cfg)
    doc: dict[str, Any] = {"scenario": name, "stick_slip_frequency_hz": f_ss, "families": {}}
    for fam in E.FAMILIES:
        doc["families"][fam] = E.tune(fam, cfg, E.validation_seeds(n_val), f_ss)
        log(f"{name}: tuned {fam}: {doc['families'][fam]['label']} (met the rule: {doc['families'][fam]['met_rule']})")
    doc["seconds"] = time.perf_counter() - t0
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_json_safe(doc), indent=1))
    return doc


def agent_runs(out: Path, name: str, algo: str, seeds: int) -> list[Path]:
    return [out / "runs" / name / f"{algo}_s{s}" for s in range(seeds)]


def evaluate_scenario(name: str, out: Path, tuning: dict[str, Any], algos: list[str], seeds: int, n_ep: int,
                      log: Any) -> dict[str, Any]:
    """Held-out evaluation of scenario ``name`` (cached in ``out/<name>/results.json``)."""
    import dataclasses

    from stickslip import controllers as ctl
    from stickslip import evaluation as E
    from stickslip import scenarios
    from training.evaluate import load_agent

    path = out / name / "results.json"
    if path.exists():
        return json.loads(path.read_text())
    cfg = scenarios.config(name)
    results: list[E.EpisodeResults] = []
    t0 = time.perf_counter()
    tuned = {fam: E.tuned_controller(ch, cfg, f"{fam}: {ch['label'].split(' ', 1)[1]}")
             for fam, ch in tuning["families"].items()}
    results += E.evaluate(list(tuned.values()), cfg, n_ep)
    groups = [(algo.upper(), agent_runs(out, name, algo, seeds), cfg) for algo in algos]
    if name != GENERALIST and "ppo" in algos:
        gcfg = dataclasses.replace(cfg, observation=scenarios.config(GENERALIST).observation)
        groups.append(("generalist PPO", agent_runs(out, GENERALIST, "ppo", seeds), gcfg))
    for label, runs, acfg in groups:
        for run in runs:
            # the best on the validation episodes; the final model if no evaluation happened (tiny budgets)
            model = run / "best_model.zip" if (run / "best_model.zip").exists() else run / "model.zip"
            if not model.exists():
                log(f"{name}: {run} has no model; skipped")
                continue
            _, policy = load_agent(model)
            r = E.evaluate([ctl.Controller(label, policy, acfg.drive.mode)], acfg, n_ep)[0]
            r.run = run.name
            results.append(r)
    # the tuned drives at the agents' own mean set-point (PPO's pooled over its runs)
    ppo = [r for r in results if r.name == "PPO"]
    if ppo:
        s = float(np.clip(np.mean([r.metrics["surface_speed_rad_s"].mean() for r in ppo]), cfg.speed_min_rad_s,
                          cfg.speed_max_rad_s))
        w = float(np.clip(np.mean([r.metrics["wob_n"].mean() for r in ppo]), cfg.wob_min_n, cfg.wob_max_n))
        at = []
        for fam in ("fixed", "soft_speed", "z_torque", "torque_feedback"):
            ch = dict(tuning["families"][fam], speed_rad_s=s, wob_n=w)
            at.append(E.tuned_controller(ch, cfg, f"{fam} at PPO's set-point ({s:.1f} rad/s, {w / 1e3:.0f} kN)"))
        results += E.evaluate(at, cfg, n_ep)
    doc = {
        "scenario": name,
        "id": scenarios.scenario(name).id,
        "episodes": n_ep,
        "seconds": time.perf_counter() - t0,
        "controllers": [
            {"name": r.name, "run": r.run, "drive_mode": r.drive_mode, "seeds": r.seeds,
             "metrics": r.metrics, "trace": r.trace, "hardest": r.hardest}
            for r in results
        ],
    }
    path.write_text(json.dumps(_json_safe(doc)))
    log(f"{name}: evaluated {len(results)} controllers x {n_ep} episodes in {doc['seconds']:.0f} s")
    return doc


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m training.benchmark", description=__doc__.splitlines()[0])
    ap.add_argument("--suite", default="all", help="'all' or scenario names, comma-separated (e.g. DeepWell,Telemetry)")
    ap.add_argument("--seeds", type=int, default=5, help="training seeds per algorithm (default 5)")
    ap.add_argument("--algos", default="ppo,sac")
    ap.add_argument("--ppo-steps", type=int, default=None, help="override the YAML's n_timesteps for PPO")
    ap.add_argument("--sac-steps", type=int, default=None, help="override the YAML's n_timesteps for SAC")
    ap.add_argument("--episodes", type=int, default=100, help="held-out episodes per controller (default 100)")
    ap.add_argument("--validation", type=int, default=16, help="validation episodes for the baseline tuning")
    ap.add_argument("--workers", type=int, default=2, help="training processes at a time (one torch thread each)")
    ap.add_argument("--out", type=Path, default=Path("out/benchmark"))
    ap.add_argument("--models", type=Path, default=None, help="also copy each run's best_model.zip and run.json here")
    a = ap.parse_args(argv)
    from stickslip import scenarios
    from training.report import write_leaderboard

    names = list(scenarios.SCENARIOS) if a.suite == "all" else [scenarios.scenario(x).name for x in a.suite.split(",") if x]
    algos = [x for x in a.algos.split(",") if x]
    for x in algos:
        if x not in ALGOS:
            ap.error(f"--algos: {x!r} is not one of {ALGOS}")
    if a.seeds < 1 or a.episodes < 1 or a.validation < 1 or a.workers < 1:
        ap.error("--seeds, --episodes, --validation and --workers must be at least 1")
    a.out.mkdir(parents=True, exist_ok=True)
    logf = open(a.out / "benchmark.log", "a")

    from tqdm.auto import tqdm

    train_names = list(dict.fromkeys(names + ([GENERALIST] if "ppo" in algos and GENERALIST not in names else [])))
    jobs = [(algo, n, s) for n in train_names for algo in algos for s in range(a.seeds)
            if not (n == GENERALIST and n not in names and algo != "ppo")]
    todo = [(algo, n, s) for algo, n, s in jobs if not _finished(a.out / "runs" / n / f"{algo}_s{s}")]
    bar = tqdm(total=len(names) * 2 + len(todo), unit="task", desc="benchmark", file=sys.stdout)

    def log(msg: str) -> None:
        logf.write(time.strftime("%H:%M:%S ") + msg + "\n")
        logf.flush()
        bar.write(msg)

    log(f"suite {names}; {len(todo)} of {len(jobs)} training runs to do; {a.workers} workers")
    tunings = {}
    for n in names:
        tunings[n] = tune_scenario(n, a.out, a.validation, log)
        bar.update(1)
    steps = {"ppo": a.ppo_steps, "sac": a.sac_steps}
    # spawn, not fork: this process has a rayon thread pool by now, and a fork would inherit its locks
    with ProcessPoolExecutor(max_workers=a.workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        futs = {pool.submit(_train_task, algo, scenarios.scenario(n).id, s, steps[algo],
                            str(a.out / "runs" / n / f"{algo}_s{s}")): (algo, n, s) for algo, n, s in todo}
        for f in as_completed(futs):
            algo, n, s = futs[f]
            f.result()
            log(f"trained {algo} seed {s} on {n}")
            bar.update(1)
    evals = {}
    for n in names:
        evals[n] = evaluate_scenario(n, a.out, tunings[n], algos, a.seeds, a.episodes, log)
        bar.update(1)
    bar.close()
    if a.models is not None:
        for algo, n, s in jobs:
            run = a.out / "runs" / n / f"{algo}_s{s}"
            dst = a.models / n / f"{algo}_s{s}"
            dst.mkdir(parents=True, exist_ok=True)
            for f in ("best_model.zip", "model.zip", "run.json"):
                if f == "model.zip" and (run / "best_model.zip").exists():
                    continue
                if (run / f).exists():
                    shutil.copy2(run / f, dst / f)
    paths = write_leaderboard(evals, tunings, a.out)
    log(f"leaderboard: {paths['markdown']}")
    print(paths["markdown"].read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
