"""The benchmark suite: tuned baselines and trained agents on every scenario, one leaderboard.

    python -m stickslip.training.benchmark [--suite all|NAME[,NAME...]] [--seeds 5] [--algos ppo,sac[,ppo_lstm]]
        [--ppo-steps N] [--sac-steps N] [--ppo-lstm-steps N] [--algo-config ALGO=FILE ...] [--episodes 100]
        [--validation 16] [--workers 2]
        [--address ADDR | --serial] [--out out/benchmark] [--models DIR] [--families F,...]
        [--config-overrides JSON] [--keep-stale-cache]
    python -m stickslip.training.benchmark --verify DIR [--verify-episodes 10] [--models models] [--suite NAMES]

For each scenario of :mod:`stickslip.scenarios` (``--suite``):

1. **Baselines, tuned as an engineer would**: every family of
   :data:`stickslip.evaluation.FAMILIES` (the best fixed setting; SoftSpeed at the
   measured stick-slip frequency with its gain swept; Z-Torque's κ; torque feedback's
   gain; a start-up schedule; the driller's rule) is searched over its grid on the
   validation episodes and chosen by the driller's rule — the highest ROP with a
   steady-state severity index ≤ 0.1 and no sticking (:func:`~stickslip.evaluation.tune`).
2. **Agents**: PPO and SAC (and, with ``--algos ...,ppo_lstm``, RecurrentPPO) with ``--seeds`` training seeds each (hyperparameters per
   scenario in ``envs/stickslip/training/configs/<algo>.yaml``, or the file ``--algo-config ALGO=FILE`` names: its
   ``env_kwargs`` may give the agents another action interface, an observation history or other reward weights),
   each run with one torch thread; each agent is evaluated in its own configuration (its ``run.json``: what it
   observes and how it acts), on the scenario's string, sensors and episodes. The PPO
   agents of ``Randomised`` are the generalist, evaluated on every scenario (on its
   surface observation).
3. **Held-out evaluation** of everything on the same ``--episodes`` test seeds, and the
   tuned drives also at the agents' own mean set-point.
4. **Leaderboard** (``leaderboard.md`` and ``.json``): every metric as the
   interquartile mean with a 95 % two-level bootstrap interval (training runs, then
   episodes), a Pareto plot (ROP against severity) and the hardest episodes' traces per
   scenario, the fixed-setting stick-slip map, and one sentence per scenario saying which
   controller wins and by how much.

**Where the work runs.** The work units are the tuning of a scenario, each training run
and the evaluation of a scenario; each is a `Ray <https://docs.ray.io>`_ task (``pip
install 'stickslip[ray]'``) declaring its CPUs: :data:`TRAIN_CPUS` for a training run,
:data:`EVAL_CPUS` for a tuning or an evaluation (their episodes run in parallel in the
native vector env; fewer if no node has that many); inside a task torch has one thread and ``RAYON_NUM_THREADS`` is its
CPU count. By default Ray starts inside this process with ``--workers`` CPUs (no server
needed); ``--address ADDR`` (e.g. ``auto`` or ``ray://head:10001``) runs the tasks on a
running Ray cluster instead, whose every node needs the same stickslip installed
(``--workers`` is then ignored). ``--serial`` (or ``--workers 1``) runs the tasks one
after the other in this process, without Ray; so does a missing Ray, with a message. The
same seeds give the same numbers in every mode: the tasks get the same arguments, and the
results are written per task and aggregated in a fixed order, never in completion order.

Tasks share no file system with this process: a task returns its outputs (a run's
files as bytes, a tuning or evaluation as a dict), a training run's model reaches the
evaluations as bytes, and only this process reads and writes ``--out``. Everything is
cached there (tuning, runs, evaluations): this process checks the cache before
submitting anything, so a second call resumes where the first stopped. One progress
bar counts the tasks and names the last one finished.

**Reproducible.** Each cached document and run records the fingerprint of the sources that made it
(:func:`stickslip.training.reproduce.fingerprint`); work cached by other sources is redone
(``--keep-stale-cache`` keeps it), so that one leaderboard comes from one code. ``leaderboard.json``
records the commit, the versions, the fingerprints, the command and the machine
(:func:`~stickslip.training.reproduce.provenance`), and what the suite cost as measured (:func:`timing`:
the wall time of its calls, summed over a resumed suite, and each task's time, each run's steps/s). ``--verify DIR`` reruns a sample of a saved
suite (the best tuned baseline per scenario, and one run per agent if ``--models`` holds them) on
``--verify-episodes`` episodes and checks every per-episode value bit for bit; it exits with 1
naming the rows that differ.

**Windows.** Tuning and evaluation run on each scenario's ranking configuration
(:func:`stickslip.scenarios.ranking_config`: its episode length and the start of its steady
metrics, long enough for every drive to settle), ``--config-overrides`` over it.

ROP in this model depends only on the mean speed and WOB, so controllers are ranked by
severity, then stick time, then MSE; ROP is reported.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from stickslip._files import OutputError, append_text, atomic_write_bytes, atomic_write_text, out_dir, sub_dir
from stickslip.training.paths import portable, portable_command

if TYPE_CHECKING:
    from stickslip.env import EnvConfig

CONFIGS = Path(__file__).parent / "configs"
ALGOS = ("ppo", "sac", "ppo_lstm")
#: The scenario whose PPO agents are the generalist, evaluated everywhere.
GENERALIST = "Randomised"
#: CPUs of a training task (one torch thread, one rayon thread: PPO's and SAC's small
#: networks and 16-env batches gain nothing from more).
TRAIN_CPUS = 1
#: CPUs of a tuning or evaluation task (at most the CPUs of Ray's largest node, ``--workers``
#: locally): its episodes run in parallel blocks in the native vector env.
EVAL_CPUS = 2
#: Names of the files of a run folder that hold the model an evaluation uses, best first.
MODEL_FILES = ("best_model.zip", "model.zip")


def _finished(run_dir: Path, fingerprint: dict[str, Any] | None = None,
              hyperparams: dict[str, Any] | None = None) -> bool:
    """Whether the run in ``run_dir`` finished (and, given ``fingerprint``, was trained by those sources;
    given ``hyperparams``, with those hyperparameters, env_kwargs included)."""
    try:
        doc = json.loads((run_dir / "run.json").read_text())
    except (OSError, ValueError):
        return False
    if hyperparams is not None and doc.get("hyperparams") != json.loads(json.dumps(hyperparams, default=str)):
        return False
    return "finished" in doc and (fingerprint is None or doc.get("fingerprint") == fingerprint)


def algo_configs(items: list[str] | None) -> dict[str, Path]:
    """Each algorithm's hyperparameter file: ``configs/<algo>.yaml``, or the file ``--algo-config ALGO=FILE``
    names (an rl_zoo3-format YAML whose entries' ``env_kwargs`` may choose the agents' action interface,
    observation history or reward weights); ValueError naming a bad item."""
    out = {algo: CONFIGS / f"{algo}.yaml" for algo in ALGOS}
    for it in items or []:
        algo, eq, file = it.partition("=")
        if not eq or algo not in ALGOS:
            raise ValueError(f"--algo-config {it!r}: must be ALGO=FILE with ALGO one of {ALGOS}")
        if not Path(file).is_file():
            raise ValueError(f"--algo-config {it!r}: {file} is not a file")
        out[algo] = Path(file)
    return out


def _cached(path: Path) -> Any:
    """The JSON document cached at ``path``, or None if there is none or it cannot be read (a
    half-written or damaged file: a warning, and the work is done again)."""
    if not path.exists():
        return None
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        print(f"stickslip.training.benchmark: warning: ignoring the unreadable cache file {path} ({e}); "
              "redoing its work", file=sys.stderr)
        return None
    if not isinstance(doc, dict):
        print(f"stickslip.training.benchmark: warning: ignoring the cache file {path} (not a JSON object); "
              "redoing its work", file=sys.stderr)
        return None
    return doc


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


def _one_torch_thread() -> None:
    from stickslip.training.train import set_torch_threads

    set_torch_threads(1)


# -- the work units: functions of their arguments only (no file of --out); each returns a pair --


def tune_task(name: str, n_val: int, overrides: dict[str, Any] | None = None,
              families: list[str] | None = None) -> tuple[dict[str, Any], list[str]]:
    """Tune every baseline family (or ``families``) of scenario ``name`` on ``n_val`` validation
    episodes, on the scenario's ranking configuration (:func:`stickslip.scenarios.ranking_config`,
    with ``overrides``): (the tuning document, JSON-safe, with that configuration; its log lines)."""
    from stickslip import evaluation as E
    from stickslip import scenarios

    _one_torch_thread()
    cfg = scenarios.ranking_config(name, **(overrides or {}))
    t0 = time.perf_counter()
    f_ss = E.stick_slip_frequency_hz(cfg)
    doc: dict[str, Any] = {"scenario": name, "stick_slip_frequency_hz": f_ss, "config": cfg.to_dict(), "families": {}}
    logs = []
    for fam in families or E.FAMILIES:
        doc["families"][fam] = E.tune(fam, cfg, E.validation_seeds(n_val), f_ss)
        logs.append(f"{name}: tuned {fam}: {doc['families'][fam]['label']} (met the rule: {doc['families'][fam]['met_rule']})")
    doc["seconds"] = time.perf_counter() - t0
    return _json_safe(doc), logs


def train_task(algo: str, name: str, seed: int, steps: int | None, config_yaml: str, config_file: str,
               command: list[str], commit: str = "") -> tuple[dict[str, bytes], dict[str, bytes]]:
    """One training run of ``algo`` with ``seed`` on scenario ``name`` with the hyperparameters
    ``config_yaml`` (the text of ``config_file``, whose ``env_kwargs`` may choose the agent's action
    interface, observation history or reward weights), in a temporary folder: (every file of the run
    folder by relative path, as bytes; the agent to evaluate, :func:`agent_files`). Its ``run.json``
    names ``config_file``, the benchmark's ``command`` and its ``commit`` (the one commit the suite's
    records carry; the worker's own source fingerprint beside it)."""
    from stickslip import scenarios
    from stickslip.training.train import train

    with tempfile.TemporaryDirectory(prefix="stickslip-run-") as tmp:
        cfg, run = Path(tmp) / f"{algo}.yaml", Path(tmp) / "run"
        cfg.write_text(config_yaml)
        train(algo, cfg, run, seed=seed, timesteps=steps, progress_bar=False, env_id=scenarios.scenario(name).id,
              torch_threads=1)
        doc = json.loads((run / "run.json").read_text())
        from stickslip.training.reproduce import fingerprint

        doc.update(config_file=config_file, command=command, fingerprint=fingerprint())
        if commit:  # the suite's commit (a worker may run an installed package, outside any checkout)
            doc["versions"]["git_commit"] = commit
        (run / "run.json").write_text(json.dumps(doc, indent=1, default=str))
        files = {p.relative_to(run).as_posix(): p.read_bytes() for p in sorted(run.rglob("*")) if p.is_file()}
    return files, agent_files(files)


def agent_files(files: dict[str, bytes]) -> dict[str, bytes]:
    """What the evaluation of a run needs from its folder's ``files`` (relative path: bytes):
    ``{"model": the model to evaluate (:data:`MODEL_FILES`, best first), "run.json": its record}``
    (the record's env configuration is the one the agent observes and acts in)."""
    out = {"model": next(files[f] for f in MODEL_FILES if f in files)}
    if "run.json" in files:
        out["run.json"] = files["run.json"]
    return out


def agent_eval_config(cfg: EnvConfig, label: str, run: dict[str, Any] | None) -> EnvConfig:
    """The configuration an agent of the suite is evaluated on: the scenario's ranking configuration
    ``cfg`` as the agent's own run (its ``run.json`` document ``run``) sees it
    (:func:`stickslip.training.evaluate.agent_config`: its observation, observation history, action
    interface and, under ``gains`` or ``residual``, its drive; the string, sensing, starts and windows
    stay ``cfg``'s). Without a record, the generalist on its own observation and any other agent on ``cfg``."""
    import dataclasses

    from stickslip import scenarios
    from stickslip.training.evaluate import agent_config, config_of_run

    own = config_of_run(run) if run else None
    if own is None:
        if label == "generalist PPO":
            return dataclasses.replace(cfg, observation=scenarios.config(GENERALIST).observation)
        return cfg
    return agent_config(cfg, own)


def agent_runs(out: Path, name: str, algo: str, seeds: int) -> list[Path]:
    return [out / "runs" / name / f"{algo}_s{s}" for s in range(seeds)]


def eval_runs(name: str, algos: list[str], seeds: int) -> list[tuple[str, str, str]]:
    """The agents the evaluation of scenario ``name`` uses, in its fixed order:
    (label, scenario trained on, run name)."""
    from stickslip.training.train import ALGO_CLASSES

    runs = [(ALGO_CLASSES[algo], name, f"{algo}_s{s}") for algo in algos for s in range(seeds)]
    if name != GENERALIST and "ppo" in algos:
        runs += [("generalist PPO", GENERALIST, f"ppo_s{s}") for s in range(seeds)]
    return runs


def evaluate_task(name: str, tuning: dict[str, Any], n_ep: int, runs: list[tuple[str, str, str]],
                  *models: dict[str, bytes] | bytes | None) -> tuple[dict[str, Any], list[str]]:
    """Held-out evaluation of scenario ``name`` on ``n_ep`` episodes: the tuned drives of
    ``tuning``, the agents ``runs`` (:func:`eval_runs`) whose files are ``models`` (each
    :func:`agent_files`, or a model file's bytes alone; None: no model, skipped), each on
    :func:`agent_eval_config` (its own observation, history and action interface from its
    ``run.json``), and the tuned drives at PPO's mean set-point. Returns (the results document,
    JSON-safe; its log lines)."""
    from stickslip import controllers as ctl
    from stickslip import evaluation as E
    from stickslip import scenarios
    from stickslip.env import make_config
    from stickslip.training.evaluate import load_agent

    if len(models) != len(runs):
        raise ValueError(f"{len(models)} model files for {len(runs)} runs: give one per run (None if it has none)")
    _one_torch_thread()
    # the configuration the tuning ran on (a tuning from before it was recorded: the scenario's env configuration,
    # which the suite then tuned and ranked on)
    cfg = make_config(tuning["config"]) if "config" in tuning else scenarios.config(name)
    results: list[E.EpisodeResults] = []
    logs = []
    t0 = time.perf_counter()
    tuned = {fam: E.tuned_controller(ch, cfg, f"{fam}: {ch['label'].split(' ', 1)[1]}")
             for fam, ch in tuning["families"].items()}
    results += E.evaluate(list(tuned.values()), cfg, n_ep)
    with tempfile.TemporaryDirectory(prefix="stickslip-eval-") as tmp:
        for (label, trained_on, run), model in zip(runs, models):
            if model is None:
                logs.append(f"{name}: {trained_on}/{run} has no model; skipped")
                continue
            files = model if isinstance(model, dict) else {"model": model}
            path = Path(tmp) / f"{trained_on}_{run}.zip"
            path.write_bytes(files["model"])
            _, policy = load_agent(path)
            record = json.loads(files["run.json"]) if "run.json" in files else None
            acfg = agent_eval_config(cfg, label, record)
            r = E.evaluate([ctl.Controller(label, policy, acfg.drive.mode)], acfg, n_ep)[0]
            r.run = run
            results.append(r)
    # the tuned drives at the agents' own mean set-point (PPO's pooled over its runs)
    ppo = [r for r in results if r.name == "PPO"]
    if ppo:
        s = float(np.clip(np.mean([r.metrics["surface_speed_rad_s"].mean() for r in ppo]), cfg.speed_min_rad_s,
                          cfg.speed_max_rad_s))
        w = float(np.clip(np.mean([r.metrics["wob_n"].mean() for r in ppo]), cfg.wob_min_n, cfg.wob_max_n))
        at = []
        for fam in (f for f in E.SETPOINT_FAMILIES if f in tuning["families"]):
            ch = dict(tuning["families"][fam], speed_rad_s=s, wob_n=w)
            at.append(E.tuned_controller(ch, cfg, f"{fam} at PPO's set-point ({s:.1f} rad/s, {w / 1e3:.0f} kN)"))
        results += E.evaluate(at, cfg, n_ep)
    doc = {
        "scenario": name,
        "id": scenarios.scenario(name).id,
        "episodes": n_ep,
        "config": cfg.to_dict(),
        "seconds": time.perf_counter() - t0,
        "controllers": [
            {"name": r.name, "run": r.run, "drive_mode": r.drive_mode, "seeds": r.seeds,
             "metrics": r.metrics, "trace": r.trace, "hardest": r.hardest}
            for r in results
        ],
    }
    logs.append(f"{name}: evaluated {len(results)} controllers x {n_ep} episodes in {doc['seconds']:.0f} s")
    return _json_safe(doc), logs


# -- the driver: plans the tasks not in the cache, runs them (Ray or serially), writes their outputs --


@dataclass(frozen=True)
class Output:
    """An argument of a task that is output ``index`` of the earlier task ``key``."""

    key: str
    index: int


@dataclass
class Task:
    key: str  # e.g. "tune Paper", "train Paper ppo_s0", "evaluate Paper"
    fn: Callable[..., tuple[Any, Any]]
    args: tuple[Any, ...]
    cpus: int
    done: Callable[[tuple[Any, Any]], None]  # writes the outputs under --out


def run_serial(tasks: list[Task], bar: Any) -> None:
    """Run ``tasks`` in their order in this process."""
    outputs: dict[str, tuple[Any, Any]] = {}
    for t in tasks:
        bar.set_postfix_str(t.key)
        args = [outputs[a.key][a.index] if isinstance(a, Output) else a for a in t.args]
        outputs[t.key] = t.fn(*args)
        t.done(outputs[t.key])
        bar.update(1)


def run_ray(tasks: list[Task], bar: Any, log: Callable[[str], None], max_cpus: int | None = None) -> None:
    """Submit ``tasks`` to the running Ray (a dependency passes as an ObjectRef, resolved by
    Ray), then write each task's outputs as it finishes. ``max_cpus`` caps a task's CPUs.
    A failed task (and those that need it) is reported and the others finish; then
    RuntimeError."""
    import ray

    remote: dict[Callable[..., Any], Any] = {}
    refs: dict[str, list[Any]] = {}
    pending: dict[Any, Task] = {}
    for t in tasks:
        f = remote.setdefault(t.fn, ray.remote(t.fn))
        cpus = t.cpus if max_cpus is None else min(t.cpus, max_cpus)
        args = [refs[a.key][a.index] if isinstance(a, Output) else a for a in t.args]
        refs[t.key] = f.options(num_cpus=cpus, num_returns=2, name=t.key,
                                runtime_env={"env_vars": {"RAYON_NUM_THREADS": str(cpus)}}).remote(*args)
        pending[refs[t.key][0]] = t
    failed = []
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        for ref in ready:
            t = pending.pop(ref)
            try:
                # every task is submitted: its dependents hold their own references to its outputs
                out = ray.get(refs.pop(t.key))
            except ray.exceptions.RayError as e:
                failed.append(t.key)
                log(f"{t.key} failed: {e}")
            else:
                t.done(tuple(out))
            bar.set_postfix_str(t.key)
            bar.update(1)
    if failed:
        raise RuntimeError(f"{len(failed)} of {len(tasks)} tasks failed ({', '.join(failed)}); the others are "
                           "cached in --out and a second call resumes")


def timing(out: Path, fp: dict[str, Any], runs: list[tuple[str, str, int]], tunings: dict[str, dict[str, Any]],
           evals: dict[str, dict[str, Any]], keep_stale: bool = False) -> dict[str, Any]:
    """What the suite in ``out`` cost, as measured (the provenance's ``wall`` and ``task_seconds``):

    * ``wall``: the wall time of every call of the benchmark on ``out`` with the sources ``fp`` (all
      calls with ``keep_stale``), each from its start to its last finished task (``--out/calls/``), summed;
      a resumed suite is the sum of its calls;
    * ``task_seconds``: each tuning's and evaluation's own time (``seconds`` of its document) and each
      training run's (``train_seconds`` of its ``run.json``), with its steps (``num_timesteps``) and steps/s.
    """
    calls = []
    for f in sorted((out / "calls").glob("*.json")) if (out / "calls").is_dir() else []:
        try:
            c = json.loads(f.read_text())
        except (OSError, ValueError):
            continue
        if isinstance(c, dict) and (keep_stale or c.get("fingerprint") == fp):
            calls.append({k: c.get(k) for k in ("started_utc", "wall_s", "tasks", "tasks_done", "finished")})
    train = []
    for n, algo, s in runs:
        f = out / "runs" / n / f"{algo}_s{s}" / "run.json"
        if not f.is_file():
            continue
        r = json.loads(f.read_text())
        sec, steps = r.get("train_seconds"), r.get("num_timesteps")
        train.append({"scenario": n, "run": f"{algo}_s{s}", "num_timesteps": steps, "train_seconds": sec,
                      "steps_per_s": steps / sec if sec and steps else None})
    return {
        "wall": {"seconds": sum(float(c["wall_s"] or 0.0) for c in calls), "calls": calls},
        "task_seconds": {"tune": {n: d.get("seconds") for n, d in tunings.items()},
                         "evaluate": {n: d.get("seconds") for n, d in evals.items()}, "train": train},
    }


def main(argv: list[str] | None = None) -> int:
    try:
        return _main(argv)
    except OSError as e:  # an unusable --out or --models, a file that cannot be written
        print(f"error: {e}", file=sys.stderr)
        return 2


def _main(argv: list[str] | None) -> int:
    t_call = time.perf_counter()  # this call's start (its wall time is recorded in --out/calls/)
    call_stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime()) + f"_{os.getpid()}"
    ap = argparse.ArgumentParser(prog="python -m stickslip.training.benchmark", description=__doc__.splitlines()[0])
    ap.add_argument("--suite", default="all", help="'all' or scenario names, comma-separated (e.g. DeepWell,Telemetry)")
    ap.add_argument("--seeds", type=int, default=5, help="training seeds per algorithm (default 5)")
    ap.add_argument("--algos", default="ppo,sac")
    ap.add_argument("--ppo-steps", type=int, default=None, help="override the YAML's n_timesteps for PPO")
    ap.add_argument("--sac-steps", type=int, default=None, help="override the YAML's n_timesteps for SAC")
    ap.add_argument("--ppo-lstm-steps", type=int, default=None, help="override the YAML's n_timesteps for RecurrentPPO")
    ap.add_argument("--episodes", type=int, default=100, help="held-out episodes per controller (default 100)")
    ap.add_argument("--validation", type=int, default=16, help="validation episodes for the baseline tuning")
    ap.add_argument("--workers", type=int, default=2,
                    help="CPUs of the Ray started in this process (default 2; 1 runs serially); ignored with --address")
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--address", default=None,
                      help="run the tasks on this running Ray cluster (ray.init(address=...), e.g. 'auto')")
    mode.add_argument("--serial", action="store_true", help="run the tasks one after the other in this process, no Ray")
    ap.add_argument("--out", type=Path, default=Path("out/benchmark"))
    ap.add_argument("--models", type=Path, default=None, help="also copy each run's best_model.zip and run.json here "
                    "(with --verify: where the agents' models are)")
    ap.add_argument("--algo-config", action="append", default=None, metavar="ALGO=FILE",
                    help="train ALGO with the hyperparameters of FILE (rl_zoo3 format, an entry per scenario id) "
                         "instead of configs/ALGO.yaml; its env_kwargs choose e.g. the action interface, the "
                         "observation history or the reward weights (the agents are evaluated in their own "
                         "configuration); repeatable")
    ap.add_argument("--families", default=None,
                    help="tune only these baseline families, comma-separated (default: every family; for small runs)")
    ap.add_argument("--config-overrides", default=None,
                    help="JSON object of EnvConfig fields applied over every scenario's ranking configuration "
                         "(e.g. '{\"episode_s\": 6}' for a tiny suite); recorded in the results")
    ap.add_argument("--keep-stale-cache", action="store_true",
                    help="reuse cached work of other sources (another fingerprint); by default it is redone")
    ap.add_argument("--verify", type=Path, default=None, metavar="DIR",
                    help="rerun a sample of the saved suite in DIR (--out, or docs/benchmark/suite) and check it bit "
                         "for bit against the saved per-episode values; exit 1 naming the rows that differ")
    ap.add_argument("--verify-episodes", type=int, default=10, help="episodes per row with --verify (default 10)")
    a = ap.parse_args(argv)
    from stickslip.training import reproduce

    if a.verify is not None:
        if a.verify_episodes < 1:
            ap.error("--verify-episodes must be at least 1")
        try:
            from stickslip import scenarios as _sc

            only = None if a.suite == "all" else [_sc.scenario(x).name for x in a.suite.split(",") if x]
            return reproduce.verify_main(a.verify, a.verify_episodes, a.models, only)
        except (FileNotFoundError, ValueError) as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
    try:
        overrides = json.loads(a.config_overrides) if a.config_overrides else {}
    except json.JSONDecodeError as e:
        ap.error(f"--config-overrides: {e}")
    if not isinstance(overrides, dict):
        ap.error("--config-overrides must be a JSON object of EnvConfig fields")
    # for each run.json: the job and its arguments, paths relative to the repository
    command = portable_command(["", *(list(argv) if argv is not None else sys.argv[1:])], "stickslip.training.benchmark")
    from stickslip import scenarios
    from stickslip.training.report import write_leaderboard

    names = list(scenarios.SCENARIOS) if a.suite == "all" else [scenarios.scenario(x).name for x in a.suite.split(",") if x]
    algos = [x for x in a.algos.split(",") if x]
    for x in algos:
        if x not in ALGOS:
            ap.error(f"--algos: {x!r} is not one of {ALGOS}")
    from stickslip.evaluation import FAMILIES

    families = None if a.families is None else [x for x in a.families.split(",") if x]
    for x in families or []:
        if x not in FAMILIES:
            ap.error(f"--families: {x!r} is not one of {FAMILIES}")
    try:
        for n in names:
            scenarios.ranking_config(n, **overrides)
    except (TypeError, ValueError) as e:
        ap.error(f"--config-overrides: {e}")
    fp = reproduce.fingerprint()
    suite_commit = reproduce.commit()["commit"]
    if a.seeds < 1 or a.episodes < 1 or a.validation < 1 or a.workers < 1:
        ap.error("--seeds, --episodes, --validation and --workers must be at least 1")
    serial = a.serial or (a.workers == 1 and a.address is None)
    ray: Any = None
    if not serial:
        try:
            import ray
        except ImportError:
            if a.address is not None:
                ap.error("--address needs Ray, which is not installed: pip install 'stickslip[ray]'")
            print("stickslip.training.benchmark: Ray is not installed (pip install 'stickslip[ray]' for parallel runs): "
                  "running every task serially in this process", file=sys.stderr)
            serial = True
    out_dir(a.out)
    if a.models is not None:
        out_dir(a.models)
    logf = append_text(a.out / "benchmark.log")

    from tqdm.auto import tqdm

    # the tasks' functions from the importable module (not __main__ under python -m), so that
    # Ray's workers import them instead of unpickling copies
    me = importlib.import_module("stickslip.training.benchmark")
    train_names = list(dict.fromkeys(names + ([GENERALIST] if "ppo" in algos and GENERALIST not in names else [])))
    jobs = [(algo, n, s) for n in train_names for algo in algos for s in range(a.seeds)
            if not (n == GENERALIST and n not in names and algo != "ppo")]
    try:
        cfg_files = algo_configs(a.algo_config)
        from stickslip.training.train import load_hyperparams

        hps = {(algo, n): load_hyperparams(cfg_files[algo], scenarios.scenario(n).id) for algo, n, _ in jobs}
    except (ValueError, FileNotFoundError) as e:
        ap.error(str(e))
    todo = [(algo, n, s) for algo, n, s in jobs
            if not _finished(a.out / "runs" / n / f"{algo}_s{s}", None if a.keep_stale_cache else fp,
                             None if a.keep_stale_cache else hps[algo, n])]
    tunings: dict[str, dict[str, Any]] = {}
    evals: dict[str, dict[str, Any]] = {}
    tasks: list[Task] = []
    bar: Any = None

    def log(msg: str) -> None:
        logf.write(time.strftime("%H:%M:%S ") + msg + "\n")
        logf.flush()
        if bar is not None:
            bar.write(msg)
        else:
            print(msg)

    def tuned(n: str) -> Callable[[tuple[Any, Any]], None]:
        def done(out: tuple[Any, Any]) -> None:
            doc, logs = out
            for m in logs:
                log(m)
            doc["fingerprint"] = fp
            atomic_write_text(sub_dir(a.out / n) / "tuning.json", json.dumps(doc, indent=1))
            tunings[n] = doc
        return done

    def trained(algo: str, n: str, s: int) -> Callable[[tuple[Any, Any]], None]:
        def done(out: tuple[Any, Any]) -> None:
            files, _ = out
            run = a.out / "runs" / n / f"{algo}_s{s}"
            if run.is_symlink():
                raise OutputError(f"{run} is a symbolic link: refusing to write through it")
            shutil.rmtree(run, ignore_errors=True)  # an unfinished earlier attempt
            # run.json last: it marks the run as finished
            for rel in sorted(files, key=lambda f: f == "run.json"):
                atomic_write_bytes(sub_dir((run / rel).parent, root=a.out) / Path(rel).name, files[rel])
            log(f"trained {algo} seed {s} on {n}")
        return done

    def evaluated(n: str) -> Callable[[tuple[Any, Any]], None]:
        def done(out: tuple[Any, Any]) -> None:
            doc, logs = out
            for m in logs:
                log(m)
            doc["fingerprint"] = fp
            atomic_write_text(sub_dir(a.out / n) / "results.json", json.dumps(doc))
            evals[n] = doc
        return done

    def fresh(doc: Any, what: str) -> Any:
        """A cached document, or None when it was made by other sources (then its work is redone)."""
        if doc is None or a.keep_stale_cache or doc.get("fingerprint") == fp:
            return doc
        log(f"{what}: cached by other sources (fingerprint differs): redoing it (--keep-stale-cache keeps it)")
        return None

    for n in names:
        doc = fresh(_cached(a.out / n / "tuning.json"), f"tune {n}")
        if doc is not None:
            tunings[n] = doc
        else:
            tasks.append(Task(f"tune {n}", me.tune_task, (n, a.validation, overrides, families), EVAL_CPUS, tuned(n)))
    steps = {"ppo": a.ppo_steps, "sac": a.sac_steps, "ppo_lstm": a.ppo_lstm_steps}
    for algo, n, s in todo:
        cfg_file = cfg_files[algo]
        tasks.append(Task(f"train {n} {algo}_s{s}", me.train_task,
                          (algo, n, s, steps[algo], cfg_file.read_text(), portable(cfg_file), command, suite_commit),
                          TRAIN_CPUS, trained(algo, n, s)))
    for n in names:
        doc = fresh(_cached(a.out / n / "results.json"), f"evaluate {n}")
        if doc is not None and n not in tunings:
            doc = None  # its tuning is redone: so is its evaluation
        if doc is not None:
            evals[n] = doc
            continue
        runs = eval_runs(n, algos, a.seeds)
        models: list[Any] = []
        for _, trained_on, run in runs:
            key = f"train {trained_on} {run}"
            if any(t.key == key for t in tasks):
                models.append(Output(key, 1))
            else:
                folder = a.out / "runs" / trained_on / run
                files = {f: (folder / f).read_bytes() for f in (*MODEL_FILES, "run.json") if (folder / f).is_file()}
                models.append(agent_files(files) if any(f in files for f in MODEL_FILES) else None)
        tuning = tunings[n] if n in tunings else Output(f"tune {n}", 0)
        tasks.append(Task(f"evaluate {n}", me.evaluate_task, (n, tuning, a.episodes, runs, *models), EVAL_CPUS,
                          evaluated(n)))

    # this call's wall time, measured and rewritten after every finished task (so that a call that is
    # killed keeps the time up to its last finished task): --out/calls/<start>.json, summed in the provenance
    call_doc: dict[str, Any] = {"started_utc": call_stamp, "fingerprint": fp, "command": " ".join(command), "tasks": len(tasks),
                "tasks_done": 0, "wall_s": 0.0, "finished": False}

    def mark_call(finished: bool = False) -> None:
        call_doc.update(wall_s=time.perf_counter() - t_call, finished=finished)
        atomic_write_text(sub_dir(a.out / "calls") / f"{call_stamp}.json", json.dumps(call_doc, indent=1))

    def marked(done: Callable[[tuple[Any, Any]], None]) -> Callable[[tuple[Any, Any]], None]:
        def f(out: tuple[Any, Any]) -> None:
            done(out)
            call_doc["tasks_done"] = int(call_doc["tasks_done"]) + 1
            mark_call()
        return f

    for t in tasks:
        t.done = marked(t.done)
    mark_call()
    where = ("serially in this process" if serial else
             f"on the Ray cluster at {a.address}" if a.address is not None else
             "on the Ray already running in this process" if ray.is_initialized() else
             f"on a local Ray with {a.workers} CPUs")
    log(f"suite {names}; {len(todo)} of {len(jobs)} training runs to do; {len(tasks)} tasks to run {where}")
    bar = tqdm(total=len(tasks), unit="task", desc="benchmark", file=sys.stdout)
    try:
        if serial:
            run_serial(tasks, bar)
        elif tasks:
            started = False
            if not ray.is_initialized():
                if a.address is not None:
                    ray.init(address=a.address)
                else:
                    ray.init(num_cpus=a.workers, include_dashboard=False)
                started = True
            try:
                # a task never asks for more CPUs than the largest node has (it would never start)
                node_cpus = max((int(nd["Resources"].get("CPU", 0)) for nd in ray.nodes() if nd.get("Alive")), default=1)
                run_ray(tasks, bar, log, max(node_cpus, 1))
            finally:
                if started:
                    ray.shutdown()
    finally:
        bar.close()
        bar = None
    if a.models is not None:
        for algo, n, s in jobs:
            run = a.out / "runs" / n / f"{algo}_s{s}"
            dst = sub_dir(sub_dir(a.models / n) / f"{algo}_s{s}")
            for f in ("best_model.zip", "model.zip", "run.json"):
                if f == "model.zip" and (run / "best_model.zip").exists():
                    continue
                if (run / f).exists():
                    atomic_write_bytes(dst / f, (run / f).read_bytes())
    prov = reproduce.provenance(command)
    prov["config_overrides"] = overrides
    from stickslip.training.train import collapse_summary

    # how often a run's final model ends worse than its best validation checkpoint (which is what is evaluated)
    col = collapse_summary([p for algo, n, s in jobs if (p := a.out / "runs" / n / f"{algo}_s{s}" / "run.json").is_file()])
    prov["final_against_best"] = {k: (len(v) if k == "not_recorded" else v) for k, v in col.items() if k != "runs"}
    # the commits the agents' runs record (one, when the suite ran at one commit)
    prov["run_commits"] = sorted({json.loads((a.out / "runs" / n / f"{algo}_s{s}" / "run.json").read_text())
                                  .get("versions", {}).get("git_commit", "") for algo, n, s in jobs
                                  if (a.out / "runs" / n / f"{algo}_s{s}" / "run.json").is_file()})
    mark_call(finished=True)
    prov.update(timing(a.out, fp, [(n, algo, s) for algo, n, s in jobs], tunings, evals, a.keep_stale_cache))
    paths = write_leaderboard({n: evals[n] for n in names}, {n: tunings[n] for n in names}, a.out, provenance=prov)
    log(f"leaderboard: {paths['markdown']}")
    print(paths["markdown"].read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
