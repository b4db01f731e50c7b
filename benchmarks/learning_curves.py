"""Budgets from learning curves (issue 14.7): PPO and SAC over seeds on one scenario, validated as the suite validates.

    python benchmarks/learning_curves.py [--env stickslip/RealisticSensing-v1] [--seeds 5] [--algos ppo,sac]
        [--ppo-steps 2000000] [--sac-steps 150000] [--ppo-eval-freq 50000] [--sac-eval-freq 10000]
        [--validation 16] [--workers 2] [--held-out 20] [--work out/curves] [--out docs/benchmark/curves]
        [--page docs/benchmark/curves.md] [--report-only]
    python benchmarks/learning_curves.py --quick --work /tmp/lc --out /tmp/lc/out   # seconds (the pytest)

Each run is :func:`stickslip.training.train.train` with the project's hyperparameters of
``envs/stickslip/training/configs/<algo>.yaml`` (the suite's entry for ``--env``; only the number of
steps is ``--ppo-steps`` / ``--sac-steps`` instead of the suite's ``n_timesteps``), on the native
vector env, one torch thread, validated every ``--*-eval-freq`` env steps on the same
``--validation`` validation episodes as the suite's training runs (the scenario's env configuration,
seeds :func:`stickslip.evaluation.validation_seeds`, the deterministic policy's mean return: the
figure that picks the suite's best checkpoint). The runs are `Ray <https://docs.ray.io>`_ tasks of
one CPU each, submitted through :func:`stickslip.training.benchmark.run_ray` to a Ray started in this
process with ``--workers`` CPUs (``--workers 1``: one after the other in this process, without Ray,
:func:`~stickslip.training.benchmark.run_serial`), seed-major (every algorithm's seed 0 first, SAC's before PPO's). Unlike the suite's tasks, a run
writes its folder ``--work/runs/<algo>_s<seed>`` itself as it goes (the validation log after every
evaluation), so the local Ray (or a cluster on a shared file system) is required, and a run cut
short still leaves its curve so far. A finished run with the same steps and evaluation frequency is
not trained again (a second call resumes).

Written to ``--out`` (small files only, no model): ``<algo>.png`` and ``<algo>.json`` per algorithm
(:mod:`stickslip.training.curves`: the mean validation return over the seeds, shaded from the lowest
to the highest run, where the mean flattens), and ``runs.json``: per run its commit, torch threads,
steps, wall time, steps/s (validation included), whether it finished, its best validation return
and step and its final model's return on the same episodes (and whether the final one collapsed,
:func:`stickslip.training.train.final_against_best`); per algorithm the mean curve at the suite's
budget (``n_timesteps`` of the config) against its end and its best. With ``--held-out N`` (default 20), each
finished run's best checkpoint and final model are also evaluated on the first N held-out episodes of the
scenario's ranking configuration, as the suite ranks (the steady severity index: whether the final model
collapses where the leaderboard looks; :func:`held_out`, cached in the run folder). ``--page`` writes the
tables (:func:`tables`) between the page's ``<!-- curves:begin -->`` and ``<!-- curves:end -->`` markers.
Prints progress, asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "envs" / "stickslip" / "training" / "configs"
ALGOS = ("ppo", "sac")
#: ``--quick``: tiny episodes (the bookkeeping in seconds, not a measurement).
QUICK_ENV: dict[str, Any] = {"episode_s": 2.0, "metrics_start_s": 1.0, "warmup_s": 1.0}
#: ``--quick``: tiny rollouts and replay.
QUICK_HP: dict[str, dict[str, Any]] = {
    "ppo": {"n_envs": 2, "n_steps": 16, "batch_size": 32, "n_epochs": 1},
    "sac": {"n_envs": 2, "learning_starts": 16, "batch_size": 16, "buffer_size": 1000},
}


def curve_task(algo: str, env_id: str, seed: int, steps: int, eval_freq: int, n_val: int, config_yaml: str,
               config_file: str, run_dir: str, env_kwargs: dict[str, Any], command: list[str],
               commit: str) -> tuple[dict[str, Any], list[str]]:
    """One training run, written to ``run_dir`` as it goes (a Ray task of one CPU, or called in this
    process): returns (its record, :func:`run_record`; its log lines)."""
    import tempfile

    from stickslip.training.train import train

    with tempfile.TemporaryDirectory(prefix="stickslip-curve-") as tmp:
        cfg = Path(tmp) / f"{algo}.yaml"
        cfg.write_text(config_yaml)
        t0 = time.perf_counter()
        train(algo, cfg, Path(run_dir), seed=seed, timesteps=steps, eval_freq=eval_freq, n_eval_episodes=n_val,
              progress_bar=False, checkpoint_freq=10 * steps + 1, env_id=env_id, env_kwargs=env_kwargs,
              torch_threads=1, command=command)
        wall = time.perf_counter() - t0
    path = Path(run_dir) / "run.json"
    doc = json.loads(path.read_text())
    doc["config_file"] = config_file
    if commit:
        doc["versions"]["git_commit"] = commit
    doc["wall_seconds"] = wall  # train() called to return: model building and the final evaluation included
    path.write_text(json.dumps(doc, indent=1, default=str))
    rec = run_record(Path(run_dir))
    return rec, [f"{algo} s{seed}: {rec['num_timesteps']} steps in {rec['train_seconds']:.0f} s "
                 f"({rec['steps_per_s']:.0f} steps/s), best {rec['best_mean_reward']:.4g} at "
                 f"{rec['best_at_timestep']}, final {rec['final_mean_reward']:.4g}"]


def run_record(run_dir: Path) -> dict[str, Any]:
    """What ``runs.json`` says of one run folder, finished or not (an unfinished run: its steps and
    wall time so far from its validation log)."""
    doc = json.loads((run_dir / "run.json").read_text())
    val = doc.get("validation") or {}
    rec: dict[str, Any] = {
        "run": run_dir.name, "algo": doc["algo"], "seed": doc["seed"], "env_id": doc["env_id"],
        "commit": doc.get("versions", {}).get("git_commit", ""), "torch_threads": doc.get("torch_threads"),
        "timesteps": doc.get("timesteps"), "finished": "finished" in doc, "started": doc.get("started"),
    }
    ev = run_dir / "eval" / "evaluations.npz"
    if ev.is_file():
        with np.load(ev) as z:
            steps = np.asarray(z["timesteps"], dtype=float)
            means = np.asarray(z["results"], dtype=float).reshape(len(steps), -1).mean(axis=1)
    else:
        steps = means = np.zeros(0)
    if rec["finished"]:
        rec["num_timesteps"] = int(doc["num_timesteps"])
        rec["train_seconds"] = float(doc["train_seconds"])
        rec["wall_seconds"] = float(doc.get("wall_seconds", doc["train_seconds"]))
    else:  # so far: the last evaluation's step, the time from the start to that evaluation's log
        rec["num_timesteps"] = int(steps[-1]) if len(steps) else 0
        t0 = time.mktime(time.strptime(doc["started"], "%Y-%m-%d %H:%M:%S"))
        rec["train_seconds"] = float(ev.stat().st_mtime - t0) if ev.is_file() else 0.0
        rec["wall_seconds"] = rec["train_seconds"]
    rec["steps_per_s"] = rec["num_timesteps"] / max(rec["train_seconds"], 1e-9)
    rec["evaluations"] = len(steps)
    if len(steps):
        b = int(np.argmax(means))
        rec.update(best_mean_reward=float(means[b]), best_at_timestep=int(steps[b]), last_eval_mean_reward=float(means[-1]))
    else:
        rec.update(best_mean_reward=float("nan"), best_at_timestep=0, last_eval_mean_reward=float("nan"))
    rec["final_mean_reward"] = float(val.get("final_mean_reward", float("nan")))
    rec["final_worse_than_best"] = val.get("final_worse_than_best")
    rec["final_collapsed"] = val.get("final_collapsed")
    return rec


def held_out(run_dir: Path, n_ep: int, quick: bool = False) -> dict[str, Any]:
    """The run's best validation checkpoint (``best_model.zip``, what the suite evaluates) and its final model
    (``model.zip``) on the first ``n_ep`` held-out episodes (:func:`stickslip.evaluation.eval_seeds`) of the
    scenario's ranking configuration (:func:`stickslip.scenarios.ranking_config`, as the suite ranks; as the
    agent sees it, :func:`stickslip.training.evaluate.agent_config`): per model the IQM of the steady severity
    index, the mean stick fraction and ROP, and the per-episode severities. Cached in the run folder
    (``held_out.json``, for the same ``n_ep``)."""
    from stickslip import evaluation as E
    from stickslip import scenarios
    from stickslip._files import atomic_write_text
    from stickslip.controllers import Controller
    from stickslip.training.evaluate import agent_config, load_agent, run_config

    cache = run_dir / "held_out.json"
    if cache.is_file():
        doc = json.loads(cache.read_text())
        if doc.get("episodes") == n_ep:
            return doc
    run = json.loads((run_dir / "run.json").read_text())
    cfg = scenarios.ranking_config(run["env_id"], **(QUICK_ENV if quick else {}))
    doc: dict[str, Any] = {"episodes": n_ep, "seeds": E.eval_seeds(n_ep)}
    t0 = time.perf_counter()
    for key, f in (("best", "best_model.zip"), ("final", "model.zip")):
        _, policy = load_agent(run_dir / f)
        acfg = agent_config(cfg, run_config(run_dir / f))
        r = E.evaluate([Controller(f"{run_dir.name} {key}", policy, acfg.drive.mode)], acfg, seeds=doc["seeds"])[0]
        sev = [float(v) for v in r.metrics["severity_index"]]
        doc[key] = {"severity_index_iqm": E.iqm_of(r.metrics["severity_index"]),
                    "stick_fraction_mean": float(np.mean(r.metrics["stick_fraction"])),
                    "rop_m_h_mean": float(np.mean(r.metrics["mean_rop_m_s"])) * 3600.0, "severity_index": sev}
    doc["seconds"] = time.perf_counter() - t0
    atomic_write_text(cache, json.dumps(_json(doc), indent=1))
    return doc


def best_so_far(group: dict[str, Any], runs: list[dict[str, Any]]) -> dict[str, Any]:
    """The best validation return so far (what the best checkpoint a run keeps scores on the validation
    episodes), per run on the group's steps (:func:`stickslip.training.curves.group_curves`; ``runs`` its
    :func:`~stickslip.training.curves.load_curve` curves): the mean over the runs, the lowest and highest
    run, and where the mean flattens (:func:`~stickslip.training.curves.flattens_at`: a running best
    never falls, so the rule reads it as it is meant to)."""
    from stickslip.training.curves import flattens_at

    x = np.asarray(group["steps"], dtype=float)
    ys = np.stack([np.interp(x, c["steps"], np.maximum.accumulate(c["mean"])) for c in runs])
    m = ys.mean(axis=0)
    return {"steps": x.tolist(), "mean": m.tolist(), "low": ys.min(axis=0).tolist(), "high": ys.max(axis=0).tolist(),
            "flattens_at_step": flattens_at(x, m)}


def plot_best_so_far(groups: dict[str, dict[str, Any]], path: Path) -> None:
    """Each group's mean validation curve (solid, spread shaded) and its mean best-so-far (dashed, spread
    shaded lighter), to the PNG ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from stickslip._files import save_figure

    fig, ax = plt.subplots(figsize=(7, 4))
    for name, g in groups.items():
        x, b = np.asarray(g["steps"]), g["best_so_far"]
        (line,) = ax.plot(x, g["mean"], label=f"{name}: validation return ({len(g['runs'])} seeds)")
        ax.fill_between(x, g["low"], g["high"], color=line.get_color(), alpha=0.15)
        ax.plot(x, b["mean"], ls="--", color=line.get_color(), label=f"{name}: best so far (the kept checkpoint)")
        ax.fill_between(x, b["low"], b["high"], color=line.get_color(), alpha=0.08, hatch="//")
    ax.set_xlabel("env steps")
    ax.set_ylabel("mean validation return")
    ax.set_title("Mean over seeds, shaded lowest to highest run; dashed: the best validation return so far", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def budget_summary(group: dict[str, Any], suite_steps: int) -> dict[str, Any]:
    """Where a group's mean curve (:func:`stickslip.training.curves.group_curves`) is at the suite's
    budget ``suite_steps`` against its end and its best: the values, and the share of the curve's rise
    (its last value minus its lowest) still ahead at the suite's budget; and the same of its mean best
    so far (``best_so_far``, :func:`best_so_far`, if the group has it)."""
    x, y = np.asarray(group["steps"], dtype=float), np.asarray(group["mean"], dtype=float)
    at = float(np.interp(suite_steps, x, y)) if len(x) and x[-1] >= suite_steps else None
    rise = float(y[-1] - y.min()) if len(y) else 0.0
    extra: dict[str, Any] = {}
    if "best_so_far" in group and len(x):
        b = np.asarray(group["best_so_far"]["mean"], dtype=float)
        extra = {"best_so_far_at_suite_steps": float(np.interp(suite_steps, x, b)) if x[-1] >= suite_steps else None,
                 "best_so_far_at_end": float(b[-1]), "best_so_far_flattens_at_step": group["best_so_far"]["flattens_at_step"]}
    return {**extra,
        "suite_steps": suite_steps, "mean_at_suite_steps": at, "mean_at_end": float(y[-1]) if len(y) else None,
        "end_steps": float(x[-1]) if len(x) else None, "best_mean": float(y.max()) if len(y) else None,
        "best_mean_at_step": float(x[int(np.argmax(y))]) if len(y) else None,
        "flattens_at_step": group.get("flattens_at_step"),
        "share_of_rise_after_suite_steps": (None if at is None or rise <= 0 else float((y[-1] - at) / rise)),
    }


def _iqm(runs: list[list[float]]) -> list[float]:
    """IQM over the runs' episodes with its two-level 95 % bootstrap interval (:func:`stickslip.evaluation.iqm`)."""
    from stickslip import evaluation as E

    return list(E.iqm([np.asarray(r, dtype=float) for r in runs]))


def _json(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _json(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(x) if np.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


def report(work: Path, out: Path, env_id: str, algos: list[str], seeds: int, cfg_files: dict[str, Path],
           settings: dict[str, Any], n_held_out: int = 0) -> dict[str, Any]:
    """The curves and ``runs.json`` from whatever runs ``work`` holds (finished or not); with ``n_held_out``,
    every finished run's best and final models on that many held-out episodes (:func:`held_out`)."""
    from stickslip._files import atomic_write_text, out_dir
    from stickslip.training import curves
    from stickslip.training.train import load_hyperparams

    out_dir(out)
    doc: dict[str, Any] = {"env_id": env_id, "settings": settings, "runs": [], "curves": {}}
    for algo in algos:
        dirs = [d for s in range(seeds) if (d := work / "runs" / f"{algo}_s{s}" / "eval" / "evaluations.npz").is_file()]
        runs = [d.parent.parent for d in dirs]
        for r in runs:
            rec = run_record(r)
            if n_held_out and rec["finished"]:
                rec["held_out"] = held_out(r, n_held_out, settings.get("quick", False))
                print(f"{r.name}: held-out severity IQM best {rec['held_out']['best']['severity_index_iqm']:.4g}, "
                      f"final {rec['held_out']['final']['severity_index_iqm']:.4g}", flush=True)
            doc["runs"].append(rec)
        if not runs:
            continue
        loaded = [curves.load_curve(r) for r in runs]
        groups = curves.group_curves(loaded)
        for g in groups.values():  # the run folders by name only: --work is a scratch folder
            g["best_so_far"] = best_so_far(g, [c for c in loaded if c["run"] in g["runs"]])
            g["runs"] = [Path(r).name for r in g["runs"]]
        curves.plot(groups, out / f"{algo}.png")
        plot_best_so_far(groups, out / f"{algo}_best_so_far.png")
        atomic_write_text(out / f"{algo}.json", json.dumps(_json(groups), indent=1))
        suite = int(load_hyperparams(cfg_files[algo], env_id).get("n_timesteps", 0))
        for name, g in groups.items():
            doc["curves"][name] = budget_summary(g, suite)
    recs = [r for r in doc["runs"] if r["finished"]]
    doc["final_against_best"] = {
        "finished_runs": len(recs), "final_worse_than_best": sum(bool(r["final_worse_than_best"]) for r in recs),
        "final_collapsed": sum(bool(r["final_collapsed"]) for r in recs)}
    for algo in algos:  # the held-out severity of the best checkpoints and of the final models, per algorithm
        ho = [r["held_out"] for r in recs if r["algo"] == algo and "held_out" in r]
        if ho:
            doc["final_against_best"][algo] = {
                k: {"severity_index_iqm": _iqm([h[k]["severity_index"] for h in ho]),
                    "stick_fraction_mean": float(np.mean([h[k]["stick_fraction_mean"] for h in ho]))}
                for k in ("best", "final")}
    atomic_write_text(out / "runs.json", json.dumps(_json(doc), indent=1))
    return doc


def _f(x: Any, fmt: str = ".4g") -> str:
    return "–" if x is None or (isinstance(x, float) and not np.isfinite(x)) else format(x, fmt)


def tables(doc: dict[str, Any]) -> str:
    """The page's tables from ``runs.json``'s document: per algorithm where its mean curve is at the suite's
    budget, its end and its best; per run its speed, its best and final validation return and, if evaluated,
    the held-out severity of both models."""
    lines = ["| curve (mean over seeds) | suite's budget (steps) | validation return at the suite's budget | at the end "
             "(steps) | best (at step) | flattens at step | best so far at the suite's budget | best so far at the "
             "end | best so far flattens at step |", "|---|---|---|---|---|---|---|---|---|"]
    for name, c in doc["curves"].items():
        lines.append(f"| {name} | {c['suite_steps']:,} | {_f(c['mean_at_suite_steps'], '.0f')} | "
                     f"{_f(c['mean_at_end'], '.0f')} ({_f(c['end_steps'], ',.0f')}) | {_f(c['best_mean'], '.0f')} "
                     f"({_f(c['best_mean_at_step'], ',.0f')}) | {_f(c['flattens_at_step'], ',.0f')} | "
                     f"{_f(c.get('best_so_far_at_suite_steps'), '.0f')} | {_f(c.get('best_so_far_at_end'), '.0f')} | "
                     f"{_f(c.get('best_so_far_flattens_at_step'), ',.0f')} |")
    lines += ["", "| run | finished | steps | train wall (s) | steps/s | torch threads | best validation return (at step) "
              "| final model's validation return | final collapsed | held-out SSI, best checkpoint (IQM; mean; episodes > "
              "0.1) | held-out SSI, final model (IQM; mean; episodes > 0.1) | commit |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in doc["runs"]:
        ho = r.get("held_out") or {}
        from stickslip.evaluation import SUPPRESS_THRESHOLD as SUPPRESS  # above it, an episode stick-slips

        ssi = []
        for k in ("best", "final"):
            h = ho.get(k)
            ssi.append("–" if not h else f"{h['severity_index_iqm']:.3f}; {np.mean(h['severity_index']):.3f}; "
                       f"{sum(v > SUPPRESS for v in h['severity_index'])} of {len(h['severity_index'])}")
        col = {True: "yes", False: "no", None: "–"}[r["final_collapsed"]]
        lines.append(f"| {r['run']} | {'yes' if r['finished'] else 'no'} | {r['num_timesteps']:,} | "
                     f"{r['train_seconds']:.0f} | {r['steps_per_s']:.0f} | {r['torch_threads']} | "
                     f"{_f(r['best_mean_reward'], '.0f')} ({r['best_at_timestep']:,}) | "
                     f"{_f(r['final_mean_reward'], '.0f')} | {col} | {ssi[0]} | {ssi[1]} | {r['commit'][:7]} |")
    fab = doc["final_against_best"]
    lines += ["", f"Final model worse than its best validation checkpoint on the validation episodes: "
              f"{fab['final_worse_than_best']} of {fab['finished_runs']} finished runs; collapsed (worse by more "
              f"than the best's spread over the episodes): {fab['final_collapsed']}."]
    for algo in ALGOS:
        if algo in fab:
            b, f = fab[algo]["best"], fab[algo]["final"]
            lines.append(f"Held-out steady severity index of {algo.upper()}'s runs (IQM over runs and episodes, 95 % "
                         f"interval): best checkpoints {b['severity_index_iqm'][0]:.3f} [{b['severity_index_iqm'][1]:.3f}, "
                         f"{b['severity_index_iqm'][2]:.3f}], stick fraction {b['stick_fraction_mean']:.3f}; final "
                         f"models {f['severity_index_iqm'][0]:.3f} [{f['severity_index_iqm'][1]:.3f}, "
                         f"{f['severity_index_iqm'][2]:.3f}], stick fraction {f['stick_fraction_mean']:.3f}.")
    return "\n".join(lines) + "\n"


def update_page(page: Path, text: str) -> None:
    """Replace the part of ``page`` between ``<!-- curves:begin -->`` and ``<!-- curves:end -->``."""
    import re

    doc = page.read_text()
    pat = re.compile(r"(<!-- curves:begin -->\n).*?(<!-- curves:end -->)", re.S)
    if not pat.search(doc):
        raise ValueError(f"{page} has no <!-- curves:begin --> ... <!-- curves:end --> markers")
    page.write_text(pat.sub(lambda m: m.group(1) + text + m.group(2), doc))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="stickslip/RealisticSensing-v1", help="registered env id with a config entry")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--algos", default="ppo,sac")
    ap.add_argument("--ppo-steps", type=int, default=2_000_000)
    ap.add_argument("--sac-steps", type=int, default=150_000)
    ap.add_argument("--ppo-eval-freq", type=int, default=50_000, help="env steps between PPO's validations")
    ap.add_argument("--sac-eval-freq", type=int, default=10_000, help="env steps between SAC's validations")
    ap.add_argument("--validation", type=int, default=16, help="validation episodes (the suite's runs: 16)")
    ap.add_argument("--workers", type=int, default=2, help="CPUs of the local Ray (1: serially, no Ray)")
    ap.add_argument("--work", type=Path, default=Path("out/curves"), help="the run folders (models included)")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "benchmark" / "curves",
                    help="plots and JSON (small files; default docs/benchmark/curves)")
    ap.add_argument("--held-out", type=int, default=20,
                    help="held-out episodes for each finished run's best and final models (0: none; default 20)")
    ap.add_argument("--report-only", action="store_true", help="train nothing: the curves of the runs in --work")
    ap.add_argument("--page", type=Path, default=None,
                    help="write the tables between this page's <!-- curves:begin/end --> markers (docs/benchmark/curves.md)")
    ap.add_argument("--quick", action="store_true", help="tiny episodes and rollouts: the bookkeeping in seconds")
    a = ap.parse_args(argv)
    import yaml

    from stickslip._files import out_dir
    from stickslip.training import reproduce
    from stickslip.training.benchmark import Output, Task, run_ray, run_serial
    from stickslip.training.paths import portable
    from stickslip.training.train import load_hyperparams

    algos = [x for x in a.algos.split(",") if x]
    if any(x not in ALGOS for x in algos) or not algos:
        ap.error(f"--algos must be a comma-separated subset of {ALGOS}")
    if min(a.seeds, a.ppo_steps, a.sac_steps, a.ppo_eval_freq, a.sac_eval_freq, a.validation, a.workers) < 1:
        ap.error("--seeds, the steps, the evaluation frequencies, --validation and --workers must be at least 1")
    if a.held_out < 0:
        ap.error("--held-out must be at least 0")
    steps = {"ppo": a.ppo_steps, "sac": a.sac_steps}
    freq = {"ppo": a.ppo_eval_freq, "sac": a.sac_eval_freq}
    env_kwargs: dict[str, Any] = {}
    if a.quick:
        steps, freq, env_kwargs = {"ppo": 96, "sac": 64}, {"ppo": 32, "sac": 16}, dict(QUICK_ENV)
        a.seeds, a.validation, a.workers, a.held_out = min(a.seeds, 2), 2, 1, min(a.held_out, 2)
    work = out_dir(a.work)
    cfg_files = {algo: CONFIGS / f"{algo}.yaml" for algo in algos}
    hps = {algo: load_hyperparams(cfg_files[algo], a.env) for algo in algos}
    if a.quick:  # a copy of the entry with tiny rollouts
        for algo in algos:
            hps[algo] = {**hps[algo], **QUICK_HP[algo]}
            cfg_files[algo] = work / f"quick_{algo}.yaml"
            cfg_files[algo].write_text(yaml.safe_dump({a.env: hps[algo]}))
    commit = reproduce.commit()["commit"]
    command = ["python", "benchmarks/learning_curves.py", *(sys.argv[1:] if argv is None else argv)]
    settings = {"steps": steps, "eval_freq": freq, "validation_episodes": a.validation, "seeds": a.seeds,
                "workers": a.workers, "commit": commit, "command": command, "quick": a.quick,
                "config_files": {k: portable(v) for k, v in cfg_files.items()}}

    def log(msg: str) -> None:
        print(time.strftime("%H:%M:%S ") + msg, flush=True)

    def done(out: tuple[Any, Any]) -> None:
        for m in out[1]:
            log(m)

    tasks = []
    for algo in algos:
        for s in range(a.seeds):
            run = work / "runs" / f"{algo}_s{s}"
            try:
                rd = json.loads((run / "run.json").read_text())
                if "finished" in rd and rd["timesteps"] == steps[algo] and rd["hyperparams"] == json.loads(
                        json.dumps(hps[algo], default=str)):
                    continue
            except (OSError, ValueError, KeyError):
                pass
            tasks.append(Task(f"{algo}_s{s}", curve_task,
                              (algo, a.env, s, steps[algo], freq[algo], a.validation, cfg_files[algo].read_text(),
                               portable(cfg_files[algo]), str(run.resolve()), env_kwargs, command, commit), 1, done))
    # seed-major (every algorithm's seed 0 first: a grid cut short still has both curves), the longer
    # runs (SAC's, at these budgets) first within a seed
    tasks.sort(key=lambda t: (int(t.key.rsplit("_s", 1)[1]), t.key != f"sac_s{t.key.rsplit('_s', 1)[1]}"))
    assert not any(isinstance(x, Output) for t in tasks for x in t.args)
    if not a.report_only and tasks:
        from tqdm.auto import tqdm

        log(f"{len(tasks)} runs to train on {a.env}: {[t.key for t in tasks]}, "
            f"{'serially' if a.workers == 1 else f'on a local Ray with {a.workers} CPUs'}")
        bar = tqdm(total=len(tasks), unit="run", desc="curves", file=sys.stdout)
        try:
            if a.workers == 1:
                run_serial(tasks, bar)
            else:
                import ray

                ray.init(num_cpus=a.workers, include_dashboard=False)
                try:
                    run_ray(tasks, bar, log, 1)
                finally:
                    ray.shutdown()
        finally:
            bar.close()
    settings["held_out_episodes"] = a.held_out
    doc = report(work, a.out, a.env, algos, a.seeds, cfg_files, settings, a.held_out)
    for name, c in doc["curves"].items():
        log(f"{name}: end {c['end_steps']:.0f} steps, mean {c['mean_at_end']:.4g}; at the suite's "
            f"{c['suite_steps']} steps {c['mean_at_suite_steps']}; best {c['best_mean']:.4g} at "
            f"{c['best_mean_at_step']:.0f}; flattens at {c['flattens_at_step']}")
    if a.page is not None:
        update_page(a.page, tables(doc))
    log(f"written: {a.out}" + (f" and {a.page}" if a.page is not None else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
