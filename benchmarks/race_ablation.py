"""The race's ablation (issue 14, first target): which rule of the race decides whether an agent beats the drives.

    python benchmarks/race_ablation.py [--budget 200000] [--seeds 3] [--episodes 50] [--validation 8]
        [--cells all] [--work out/ablation] [--report-only] [--out docs/benchmark/ablation] [--page docs/benchmark/ablation.md]
    python benchmarks/race_ablation.py --quick --work /tmp/abl --out /tmp/abl/out   # seconds (the pytest)

One headline scenario, ``RealisticSensing`` (v1: the shared sensors every controller measures
through), ranked on its ranking configuration (:func:`stickslip.scenarios.ranking_config`). The
work, in order, each step cached in ``--work`` (a second call resumes):

1. **The tuned baselines under each sensing** (v1 shared; v0 ideal for the sensing cell): every
   family of :data:`stickslip.evaluation.FAMILIES` tuned by the driller's rule
   (:func:`stickslip.evaluation.tune`, ROP tolerance) on ``--validation`` validation episodes,
   then evaluated on the ``--episodes`` held-out episodes (:func:`stickslip.evaluation.eval_seeds`).
   The **bar** is the tuned drive the driller's rule prefers on the held-out episodes
   (:func:`stickslip.evaluation.drillers_choice` over the tuned families); the **start-up
   schedule** is the tuned ``startup`` family.
2. **The cells** (:data:`CELLS`): a base cell (PPO, the ``residual`` interface on the best tuned
   drive with a gain, chosen by the driller's rule on the validation episodes, at its tuned
   set-point; no memory; the default reward; budget B) and one-factor-at-a-time variations:
   sensing ideal (v0, with v0's own best drive); interface ``set_point`` and ``gains`` (the same
   drive); memory: observation history and RecurrentPPO; reward: the steady-severity term; budget
   4 B. Each cell trains ``--seeds`` runs (:func:`stickslip.training.train.train`, one torch thread,
   one run at a time, the project's hyperparameters of ``configs/ppo.yaml`` / ``ppo_lstm.yaml``),
   then evaluates each run's best validation checkpoint on the same held-out episodes as the
   baselines of its sensing.
3. **The summary** (written after the last run; a grid cut short is reported
   as far as it got by ``--report-only``, which reads whatever runs ``--work`` holds):
   IQM of the steady severity, ROP and stick fraction with 95 % intervals
   (:func:`stickslip.evaluation.iqm`: training runs, then episodes resampled), the paired
   per-episode difference to the bar and to the start-up schedule (same seeds), and whether the
   intervals are disjoint at an equal or better ROP (within the driller's tolerance,
   :func:`stickslip.evaluation.rop_tolerance_m_s`). Written to ``--out``: ``ablation.json`` (every
   figure, the per-episode values, each run's record: commit, torch threads, steps/s, wall time),
   ``severity.png`` (severity per cell with its interval, the baselines as bands) and, with
   ``--page``, the tables between the page's ``<!-- ablation:… -->`` markers.

Training runs are cell × seed in seed-major order (every cell's seed 0 first), so that a grid
cut short still has every axis. Prints progress, asserts nothing.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import re
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from stickslip import evaluation as E
from stickslip import scenarios
from stickslip.controllers import Controller

ROOT = Path(__file__).resolve().parents[1]
#: The headline scenario: the whole grid of :data:`CELLS` runs on it.
HEADLINE = "RealisticSensing"
#: The headline scenario on the shared sensors, and the same on ideal sensors.
SENSING_IDS = {"shared": "stickslip/RealisticSensing-v1", "ideal": "stickslip/RealisticSensing-v0"}
#: The cells the other scenarios (``--scenario``) run by default: the base cell (the residual on the
#: scenario's own best tuned drive) and the set-point interface of the same drive.
SCENARIO_CELLS = ("base", "set_point")


def env_ids(scn: str) -> dict[str, str]:
    """The env ids of scenario ``scn`` per sensing: its newest version (shared sensors) and, for the
    headline only, its ideal-sensing v0."""
    if scn == HEADLINE:
        return dict(SENSING_IDS)
    return {"shared": scenarios.scenario(scn).id}


def shared_scenarios() -> list[str]:
    """The suite's scenarios whose newest version measures through the shared sensors."""
    return [n for n, sc in scenarios.SCENARIOS.items() if not sc.config.sensors.ideal]


def scenario_dir(work: Path, scn: str) -> Path:
    """Where scenario ``scn``'s tunings and runs are cached: ``--work`` itself for the headline (as
    before), ``--work/<scenario>`` for the others."""
    return work if scn == HEADLINE else work / scn


_FINGERPRINT: dict[str, Any] = {}


def sources_fingerprint() -> dict[str, Any]:
    """The fingerprint of the sources that produce the figures (:func:`stickslip.training.reproduce.fingerprint`:
    the package, the core and the built extension), computed once. A cached tuning or run records it; one
    made under other sources is not reused silently (:func:`tune_and_evaluate`, :func:`train_and_evaluate`)."""
    if not _FINGERPRINT:
        from stickslip.training.reproduce import fingerprint

        _FINGERPRINT.update(fingerprint())
    return dict(_FINGERPRINT)


def _set_aside(path: Path, work: Path, why: str, log: Any) -> None:
    """Move a stale cache entry out of the way (into ``--work/stale/``), keeping it for inspection."""
    dest = work / "stale" / f"{path.parent.name}-{path.name}-{int(time.time())}"
    dest.parent.mkdir(parents=True, exist_ok=True)
    path.rename(dest)
    log(f"{path} is stale ({why}): moved to {dest}; measuring it again")


#: The observation history of the memory cell (0.8 s of 0.1 s intervals).
HISTORY = 8
#: The weight of the reward's steady-severity term in the reward cell (the largest of docs/benchmark/ranking.md).
SEVERITY = 5.0
#: The budget factor of the budget cell.
BUDGET_FACTOR = 4
CONFIGS = ROOT / "envs" / "stickslip" / "training" / "configs"


@dataclass(frozen=True)
class Cell:
    """One cell of the ablation: the base cell with one factor changed."""

    name: str
    axis: str
    """The factor it varies: base, sensing, interface, memory, reward or budget."""
    change: str
    """What differs from the base cell, in words."""
    sensing: str = "shared"
    interface: str = "residual"
    memory: str = "none"
    """none, history (``observation_history`` = :data:`HISTORY`) or recurrent (RecurrentPPO)."""
    severity: float = 0.0
    """The reward's steady-severity weight (:class:`stickslip.env.RewardWeights`)."""
    budget: int = 1
    """The training budget in units of B."""
    boxed: bool = False
    """``residual`` kept inside the action box the drives are tuned in: bounds of :data:`BOXED_BOUNDS`
    and the set-points moved in so that set-point ± bound stays inside (else a residual on a drive
    tuned at the box's top corner can command up to 3 rad/s and 100 kN more than any tuned drive)."""

    @property
    def algo(self) -> str:
        return "ppo_lstm" if self.memory == "recurrent" else "ppo"


CELLS: tuple[Cell, ...] = (
    Cell("base", "base", "— (PPO, residual on the best tuned drive, no memory, default reward, budget B)"),
    Cell("ideal", "sensing", "ideal sensors (RealisticSensing-v0; its own best drive)", sensing="ideal"),
    Cell("set_point", "interface", "set-points of the same drive", interface="set_point"),
    Cell("gains", "interface", "set-points and the drive's gain", interface="gains"),
    Cell("history", "memory", f"observation history k = {HISTORY}", memory="history"),
    Cell("recurrent", "memory", "RecurrentPPO (ppo_lstm)", memory="recurrent"),
    Cell("severity", "reward", f"steady-severity reward, weight {SEVERITY:g}", severity=SEVERITY),
    Cell("budget", "budget", f"budget {BUDGET_FACTOR} B", budget=BUDGET_FACTOR),
    Cell("boxed", "interface", "residual kept inside the drives' action box", boxed=True),
)
#: The residual's bounds in the ``boxed`` cell (speed rad/s, WOB N): half the defaults.
BOXED_BOUNDS = (1.5, 5.0e4)


@dataclass(frozen=True)
class Settings:
    budget: int
    seeds: int
    episodes: int
    validation: int
    eval_freq: int
    n_eval_episodes: int
    quick: bool = False

    def ranking(self, sensing: str, scn: str = HEADLINE, **kw: Any) -> Any:
        """The configuration scenario ``scn`` is ranked on under ``sensing`` (shortened in ``--quick``)."""
        if self.quick:
            kw = {**QUICK_ENV, **kw}
        return scenarios.ranking_config(env_ids(scn)[sensing], **kw)


#: ``--quick``: tiny episodes and warm-ups (the bookkeeping in seconds, not a measurement).
QUICK_ENV: dict[str, Any] = {"episode_s": 2.0, "metrics_start_s": 1.0, "warmup_s": 1.0}
#: ``--quick``: tiny rollouts.
QUICK_HP: dict[str, Any] = {"n_envs": 2, "n_steps": 16, "batch_size": 32, "n_epochs": 1}


def _json(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _json(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return float(x) if np.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.ndarray):
        return _json(x.tolist())
    return x


def _write(path: Path, doc: Any) -> None:
    from stickslip._files import atomic_write_text

    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps(_json(doc), indent=1))


def _metrics(r: E.EpisodeResults) -> dict[str, list[float]]:
    keep = ("severity_index", "mean_rop_m_s", "stick_fraction", "time_to_suppress_s", "surface_speed_rad_s", "wob_n")
    return {k: [float(v) for v in r.metrics[k]] for k in keep}


# -- 1. the baselines --------------------------------------------------------------------------


def _baseline_controllers(doc: dict[str, Any], cfg: Any) -> list[Controller]:
    return [E.tuned_controller(ch, cfg, fam) for fam, ch in doc["families"].items()]


def tune_and_evaluate(
    sensing: str, s: Settings, work: Path, log: Any, scn: str = HEADLINE, report_only: bool = False
) -> dict[str, Any]:
    """Every family tuned under ``sensing`` on scenario ``scn`` and its choice evaluated on the held-out
    episodes (cached in ``baselines_<sensing>.json``). A cached tuning made under other sources (another
    :func:`sources_fingerprint`, or none recorded) is kept only if today's code gives every family's
    held-out figures bit for bit (the choices evaluated again: the record's ``revalidated``); else it is
    set aside and tuned again. ``report_only``: the cache as it is."""
    wd = scenario_dir(work, scn)
    path = wd / f"baselines_{sensing}.json"
    cfg = s.ranking(sensing, scn)
    fp = sources_fingerprint()
    if path.is_file():
        doc = json.loads(path.read_text())
        if len(doc["eval_seeds"]) != s.episodes or len(doc["validation_seeds"]) != s.validation:
            raise SystemExit(
                f"{path}: tuned on {len(doc['validation_seeds'])} validation and {len(doc['eval_seeds'])} held-out "
                f"episodes, not --validation {s.validation} and --episodes {s.episodes}: use another --work"
            )
        if report_only or doc.get("fingerprint") == fp:
            return doc
        t1 = time.perf_counter()
        res = E.evaluate(_baseline_controllers(doc, cfg), cfg, seeds=doc["eval_seeds"])
        same = [_json(_metrics(r)) == ch["held_out"] for ch, r in zip(doc["families"].values(), res)]
        if all(same):
            doc.setdefault("revalidated", []).append(
                {"from_fingerprint": doc.get("fingerprint"), "fingerprint": fp, "seconds": time.perf_counter() - t1}
            )
            doc["fingerprint"] = fp
            _write(path, doc)
            log(
                f"[{scn} {sensing}] the cached tuning's held-out figures reproduce bit for bit under today's sources: kept"
            )
            return json.loads(path.read_text())
        differ = [f for f, ok in zip(doc["families"], same) if not ok]
        _set_aside(path, work, f"held-out figures of {differ} differ under today's sources", log)
    t0 = time.perf_counter()
    t0 = time.perf_counter()
    f_ss = E.stick_slip_frequency_hz(cfg)
    families: dict[str, Any] = {}
    for fam in E.FAMILIES:
        t1 = time.perf_counter()
        ch = E.tune(fam, cfg, E.validation_seeds(s.validation), f_ss)
        table = ch.pop("candidates")  # the grid's table: only the choice's own validation figures are kept
        ch["validation"] = next(r for r in table if r["label"] == ch["label"])
        ch["candidates_tried"] = len(table)
        families[fam] = ch
        log(
            f"[{scn} {sensing}] tuned {fam}: {ch['label']} (met the rule: {ch['met_rule']}; "
            f"{time.perf_counter() - t1:.0f} s)"
        )
    tune_s = time.perf_counter() - t0
    seeds = E.eval_seeds(s.episodes)
    ctrls = [E.tuned_controller(ch, cfg, fam) for fam, ch in families.items()]
    t1 = time.perf_counter()
    res = E.evaluate(ctrls, cfg, seeds=seeds)
    for fam, r in zip(families, res):
        families[fam]["held_out"] = _metrics(r)
    doc = {
        "scenario": scn,
        "sensing": sensing,
        "env_id": env_ids(scn)[sensing],
        "fingerprint": fp,
        "sensing_line": scenarios.sensing(cfg),
        "ranking_window_s": [cfg.metrics_start_s, cfg.episode_s],
        "stick_slip_frequency_hz": f_ss,
        "validation_seeds": E.validation_seeds(s.validation),
        "eval_seeds": seeds,
        "families": families,
        "tune_seconds": tune_s,
        "eval_seconds": time.perf_counter() - t1,
    }
    _write(path, doc)
    return json.loads(path.read_text())


def _results(name: str, m: dict[str, list[float]]) -> E.EpisodeResults:
    return E.EpisodeResults(name, "", [], {k: np.asarray(v, dtype=float) for k, v in m.items()})


def residual_drive(base: dict[str, Any]) -> dict[str, Any]:
    """The drive the agents work with: of the tuned drive families that have a gain
    (:data:`stickslip.evaluation.DRIVE_GAIN_GRIDS`, so that all three interfaces run the same drive),
    the one the driller's rule prefers on the validation episodes (their tuning figures)."""
    fams = [f for f in E.DRIVE_GAIN_GRIDS if f in base["families"]]
    val = []
    for f in fams:
        ch = base["families"][f]
        val.append(
            _results(
                f,
                {
                    "severity_index": [ch["validation"]["severity_index"]],
                    "stick_fraction": [ch["validation"]["stick_fraction"]],
                    "mean_rop_m_s": [ch["validation"]["mean_rop_m_s"]],
                },
            )
        )
    i, _ = E.drillers_choice([], val)
    return base["families"][fams[i]]


def bar(base: dict[str, Any]) -> str:
    """The family of the best tuned classical drive on the held-out episodes: the driller's rule
    (:func:`stickslip.evaluation.drillers_choice`) over every tuned family but the start-up schedule."""
    fams = [f for f in base["families"] if f != "startup"]
    i, _ = E.drillers_choice([], [_results(f, base["families"][f]["held_out"]) for f in fams])
    return fams[i]


# -- 2. the cells ------------------------------------------------------------------------------


def cell_env_kwargs(cell: Cell, drive: dict[str, Any], scn: str = HEADLINE) -> dict[str, Any]:
    """The env options of a cell (over its scenario's): the drive, the interface, the memory, the reward."""
    kw: dict[str, Any] = {"drive": {"mode": drive["family"], **drive["params"]}, "action_interface": cell.interface}
    if cell.interface == "residual" and cell.boxed:
        box = scenarios.config(env_ids(scn)[cell.sensing])
        (bs, bw), hi_s, hi_w = BOXED_BOUNDS, box.speed_max_rad_s, box.wob_max_n
        kw.update(
            residual_speed_set_rad_s=min(drive["speed_rad_s"], hi_s - bs),
            residual_speed_bound_rad_s=bs,
            residual_wob_set_n=min(drive["wob_n"], hi_w - bw),
            residual_wob_bound_n=bw,
        )
    elif cell.interface == "residual":
        kw.update(residual_speed_set_rad_s=drive["speed_rad_s"], residual_wob_set_n=drive["wob_n"])
    if cell.memory == "history":
        kw["observation_history"] = HISTORY
    if cell.severity:
        kw["reward"] = {"severity": cell.severity}
    return kw


def _hyperparams(algo: str, env_id: str, s: Settings, work: Path) -> Path:
    """The project's hyperparameter file, or in ``--quick`` a copy of its entry with tiny rollouts."""
    path = CONFIGS / f"{algo}.yaml"
    if not s.quick:
        return path
    import yaml

    from stickslip.training.train import load_hyperparams

    hp = {**load_hyperparams(path, env_id), **QUICK_HP}
    out = work / f"quick_{algo}_{env_id.split('/')[-1]}.yaml"
    out.write_text(yaml.safe_dump({env_id: hp}))
    return out


def train_and_evaluate(
    cell: Cell,
    seed: int,
    drive: dict[str, Any],
    base: dict[str, Any],
    s: Settings,
    work: Path,
    log: Any,
    scn: str = HEADLINE,
) -> dict[str, Any]:
    """One run of a cell on scenario ``scn``: trained, its best checkpoint evaluated on the held-out
    episodes (cached). A cached run made under other sources (another :func:`sources_fingerprint`, or
    none recorded: e.g. before the residual's clip to the action box) is set aside and run again."""
    from stickslip.training.evaluate import AGENT_FIELDS, load_agent, run_config
    from stickslip.training.train import train

    run_dir = scenario_dir(work, scn) / "runs" / f"{cell.name}_s{seed}"
    rec_path = run_dir / "ablation.json"
    fp = sources_fingerprint()
    if rec_path.is_file():
        old = json.loads(rec_path.read_text())
        if old.get("fingerprint") == fp:
            return old
        _set_aside(run_dir, work, "measured under other sources" if old.get("fingerprint") else "no fingerprint", log)
    env_id = env_ids(scn)[cell.sensing]
    kw = cell_env_kwargs(cell, drive, scn)
    if s.quick:
        kw = {**kw, **QUICK_ENV}
    steps = s.budget * cell.budget
    t0 = time.perf_counter()
    train(
        cell.algo,
        _hyperparams(cell.algo, env_id, s, work),
        run_dir,
        seed=seed,
        timesteps=steps,
        eval_freq=s.eval_freq,
        n_eval_episodes=s.n_eval_episodes,
        progress_bar=False,
        env_id=env_id,
        env_kwargs=kw,
        torch_threads=1,
        command=["python", "benchmarks/race_ablation.py", *sys.argv[1:]],
    )
    train_wall = time.perf_counter() - t0
    run = json.loads((run_dir / "run.json").read_text())
    model = run_dir / "best_model.zip"
    if not model.is_file():
        model = run_dir / "model.zip"
    algo, policy = load_agent(model)
    # the ranking configuration with the cell's own options (drive, interface, memory): the agent's env,
    # ranked on the long episodes; checked against the fields its policy depends on
    ecfg = s.ranking(cell.sensing, scn, **{k: v for k, v in kw.items() if k not in ("reward", *QUICK_ENV)})
    own = run_config(model)
    assert own is not None
    for f in (*AGENT_FIELDS, "drive", "sensors"):
        if getattr(own, f) != getattr(ecfg, f):
            raise RuntimeError(f"{cell.name}: the evaluation's {f} differs from the run's")
    t1 = time.perf_counter()
    r = E.evaluate([Controller(cell.name, policy, ecfg.drive.mode)], ecfg, seeds=base["eval_seeds"])[0]
    eval_s = time.perf_counter() - t1
    rec = {
        "cell": cell.name,
        "scenario": scn,
        "seed": seed,
        "algo": algo,
        "env_id": env_id,
        "env_kwargs": kw,
        "model": model.name,
        "timesteps": steps,
        "num_timesteps": run.get("num_timesteps"),
        "train_seconds": run.get("train_seconds"),
        "steps_per_s": (run.get("num_timesteps") or 0) / max(run.get("train_seconds") or 1e-9, 1e-9),
        "torch_threads": run.get("torch_threads"),
        "commit": run["versions"].get("git_commit"),
        "fingerprint": fp,
        "validation": run.get("validation"),
        "eval_seconds": eval_s,
        "wall_seconds": train_wall + eval_s,
        "held_out": _metrics(r),
    }
    _write(rec_path, rec)
    log(
        f"[{scn}] {cell.name} s{seed}: {steps} steps in {run.get('train_seconds', 0):.0f} s "
        f"({rec['steps_per_s']:.0f} steps/s), evaluated in {eval_s:.0f} s; "
        f"severity IQM {E.iqm_of(rec['held_out']['severity_index']):.4f}"
    )
    return json.loads(rec_path.read_text())


class _Zero:
    """The zero action: under ``residual``, the drive alone at the residual's set-points."""

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True):
        return np.zeros((len(observation), 2), np.float32), None


def own_setpoint(rec: dict[str, Any]) -> tuple[float, float]:
    """A run's own mean surface speed (rad/s) and WOB (N): the mean over its held-out episodes of each
    episode's mean."""
    h = rec["held_out"]
    return float(np.mean(h["surface_speed_rad_s"])), float(np.mean(h["wob_n"]))


def matched(cell: Cell, rec: dict[str, Any], s: Settings, work: Path, log: Any, scn: str = HEADLINE) -> dict[str, Any]:
    """The run's own drive alone (no agent) held at the run's own mean surface speed and WOB, on the same
    held-out episodes (cached): what the agent adds beyond choosing a set-point. Run through the
    ``residual`` interface with the zero action, so that a set-point outside the action box (a residual's
    reach) is run as it is."""
    wd = scenario_dir(work, scn)
    path = wd / "runs" / f"{cell.name}_s{rec['seed']}" / "matched.json"
    if path.is_file():
        return json.loads(path.read_text())
    speed, wob = own_setpoint(rec)
    cfg = s.ranking(
        cell.sensing,
        scn,
        drive=rec["env_kwargs"]["drive"],
        action_interface="residual",
        residual_speed_set_rad_s=speed,
        residual_wob_set_n=wob,
    )
    seeds = json.loads((wd / f"baselines_{cell.sensing}.json").read_text())["eval_seeds"]
    r = E.evaluate([Controller("matched", _Zero(), cfg.drive.mode)], cfg, seeds=seeds)[0]
    doc = {"speed_rad_s": speed, "wob_n": wob, "drive": rec["env_kwargs"]["drive"], "held_out": _metrics(r)}
    _write(path, doc)
    log(
        f"[{scn}] {cell.name} s{rec['seed']}: its drive alone at {speed:.2f} rad/s, {wob / 1e3:.0f} kN: severity IQM "
        f"{E.iqm_of(doc['held_out']['severity_index']):.4f}"
    )
    return json.loads(path.read_text())


def load_records(cells: Sequence[Cell], work: Path, scn: str = HEADLINE) -> dict[str, list[dict[str, Any]]]:
    """Every cached run of ``cells`` on scenario ``scn`` (whatever ``--seeds`` was), by cell, in seed order."""
    out: dict[str, list[dict[str, Any]]] = {}
    for c in cells:
        found = []
        for p in (scenario_dir(work, scn) / "runs").glob(f"{c.name}_s*/ablation.json"):
            m = re.fullmatch(rf"{re.escape(c.name)}_s(\d+)", p.parent.name)
            if m:
                found.append((int(m.group(1)), p))
        for _, p in sorted(found):
            rec = json.loads(p.read_text())
            mp = p.parent / "matched.json"
            rec["matched"] = json.loads(mp.read_text()) if mp.is_file() else None
            out.setdefault(c.name, []).append(rec)
    return out


def ensure_matched(cells: Sequence[Cell], s: Settings, work: Path, log: Any, scn: str = HEADLINE) -> None:
    for c in cells:
        for rec in load_records([c], work, scn).get(c.name, []):
            rec.pop("matched", None)
            matched(c, rec, s, work, log, scn)


# -- 3. the summary ----------------------------------------------------------------------------


def _arr(v: Sequence[Any]) -> np.ndarray:
    return np.array([np.inf if x is None else x for x in v], dtype=float)


def _iqm(runs: list[Sequence[Any]], scale: float = 1.0) -> list[float]:
    m, lo, hi = E.iqm([_arr(r) * scale for r in runs])
    return [m, lo, hi]


def summarise(
    cells: Sequence[Cell],
    records: dict[str, list[dict[str, Any]]],
    bases: dict[str, dict[str, Any]],
    s: Settings,
    scn: str = HEADLINE,
) -> dict[str, Any]:
    """Every figure of the ablation on scenario ``scn`` from the cached baselines and runs."""
    out: dict[str, Any] = {"scenario": scn, "env_ids": env_ids(scn), "baselines": {}, "cells": []}
    for sensing, b in bases.items():
        rows = {}
        for fam, ch in b["families"].items():
            h = ch["held_out"]
            rows[fam] = {
                "label": ch["label"],
                "met_rule_validation": ch["met_rule"],
                "severity_index": _iqm([h["severity_index"]]),
                "rop_m_h": _iqm([h["mean_rop_m_s"]], 3600.0),
                "stick_fraction": _iqm([h["stick_fraction"]]),
            }
        out["baselines"][sensing] = {
            "bar": bar(b),
            "sensing_line": b["sensing_line"],
            "rows": rows,
            "ranking_window_s": b["ranking_window_s"],
            "tune_seconds": b["tune_seconds"],
            "eval_seconds": b["eval_seconds"],
        }
    for cell in cells:
        recs = records.get(cell.name, [])
        row: dict[str, Any] = {
            "cell": cell.name,
            "axis": cell.axis,
            "change": cell.change,
            "algo": cell.algo,
            "sensing": cell.sensing,
            "interface": cell.interface,
            "memory": cell.memory,
            "severity_weight": cell.severity,
            "budget_steps": s.budget * cell.budget,
            "runs": len(recs),
            "seeds": [r["seed"] for r in recs],
            "runs_carried": sum(bool(r.get("carried_from")) for r in recs),
        }
        if recs:
            b = bases[cell.sensing]
            best = b["families"][bar(b)]["held_out"]
            start = b["families"]["startup"]["held_out"]
            sev = [r["held_out"]["severity_index"] for r in recs]
            row["severity_index"] = _iqm(sev)
            row["rop_m_h"] = _iqm([r["held_out"]["mean_rop_m_s"] for r in recs], 3600.0)
            row["stick_fraction"] = _iqm([r["held_out"]["stick_fraction"] for r in recs])
            # paired: the same held-out episodes, per episode agent − baseline
            row["paired_vs_bar"] = _iqm([_arr(x) - _arr(best["severity_index"]) for x in sev])
            row["paired_vs_startup"] = _iqm([_arr(x) - _arr(start["severity_index"]) for x in sev])
            # against the base cell: run of training seed i against the base's run of seed i, per episode
            base_runs = {r["seed"]: r["held_out"]["severity_index"] for r in records.get("base", [])}
            pairs = [(x, base_runs[r["seed"]]) for x, r in zip(sev, recs) if r["seed"] in base_runs]
            if cell.name != "base" and pairs:
                row["paired_vs_base"] = _iqm([_arr(x) - _arr(y) for x, y in pairs])
                row["paired_vs_base_runs"] = len(pairs)
            bar_row = out["baselines"][cell.sensing]["rows"][bar(b)]
            st_row = out["baselines"][cell.sensing]["rows"]["startup"]
            rop_ok = (
                row["rop_m_h"][0] >= bar_row["rop_m_h"][0] - E.rop_tolerance_m_s(bar_row["rop_m_h"][0] / 3600) * 3600
            )
            row["rop_equal_or_better"] = bool(rop_ok)
            row["beats_bar"] = bool(rop_ok and row["severity_index"][2] < bar_row["severity_index"][1])
            row["beats_startup"] = bool(row["severity_index"][2] < st_row["severity_index"][1])
            row["steps_per_s"] = [float(r["steps_per_s"]) for r in recs]
            row["train_seconds"] = [float(r["train_seconds"] or 0) for r in recs]
            row["wall_seconds"] = [float(r["wall_seconds"]) for r in recs]
            row["final_collapsed"] = sum(bool((r.get("validation") or {}).get("final_collapsed")) for r in recs)
            row["surface_speed_rad_s"] = _iqm([r["held_out"]["surface_speed_rad_s"] for r in recs])
            row["wob_kn"] = _iqm([r["held_out"]["wob_n"] for r in recs], 1e-3)
            box = scenarios.config(env_ids(scn)[cell.sensing])
            row["inside_box"] = bool(
                max(own_setpoint(r)[0] for r in recs) <= box.speed_max_rad_s + 1e-6
                and max(own_setpoint(r)[1] for r in recs) <= box.wob_max_n + 1e-3
            )
            ms = [r.get("matched") for r in recs]
            if all(ms):
                msev = [m["held_out"]["severity_index"] for m in ms]
                row["matched_severity_index"] = _iqm(msev)
                row["matched_rop_m_h"] = _iqm([m["held_out"]["mean_rop_m_s"] for m in ms], 3600.0)
                row["paired_vs_matched"] = _iqm([_arr(x) - _arr(y) for x, y in zip(sev, msev)])
                row["beats_matched"] = bool(row["severity_index"][2] < row["matched_severity_index"][1])
        out["cells"].append(row)
    return out


def _fmt(v: Any, digits: int = 3) -> str:
    if v is None or v[0] is None:
        return "–"
    return f"{v[0]:.{digits}f} [{v[1]:.{digits}f}, {v[2]:.{digits}f}]"


def _runs(c: dict[str, Any]) -> str:
    """A cell's run count, marking runs carried over from an earlier measurement (``carried_from``)."""
    n, k = c["runs"], c.get("runs_carried", 0)
    return f"{n} ({k} carried, before the clip)" if k else str(n)


def tables(summary: dict[str, Any], s: Settings) -> str:
    """The markdown tables: the baselines per sensing, then the cells."""
    lines = []
    for sensing, b in summary["baselines"].items():
        lines += [
            f"**Tuned baselines, {sensing} sensors** ({summary['env_ids'][sensing]}, ranking window "
            f"{b['ranking_window_s'][0]:g}–{b['ranking_window_s'][1]:g} s; {s.episodes} held-out episodes; "
            f"the bar: **{b['bar']}**)",
            "",
            "| family | tuned on validation | severity [95 %] | ROP (m/h) | stick fraction |",
            "|---|---|---|---|---|",
        ]
        for fam, r in b["rows"].items():
            name = f"**{fam}** (bar)" if fam == b["bar"] else fam
            lines.append(
                f"| {name} | {r['label'].split(' ', 1)[1]} | {_fmt(r['severity_index'], 4)} | "
                f"{_fmt(r['rop_m_h'], 2)} | {_fmt(r['stick_fraction'])} |"
            )
        lines.append("")
    lines += [
        f"**The cells** (B = {s.budget} steps; {s.episodes} held-out episodes per run; severity, ROP and "
        "stick fraction: IQM over runs × episodes [95 %, runs then episodes resampled]; Δ: paired per "
        "episode, agent − baseline, on the same episodes)",
        "",
        "| cell | axis | change from the base | runs | severity [95 %] | ROP (m/h) | stick fraction | "
        "Δ severity vs the bar | beats the bar | Δ severity vs start-up | beats start-up |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    yes = {True: "yes", False: "no"}
    for c in summary["cells"]:
        if not c["runs"]:
            lines.append(f"| {c['cell']} | {c['axis']} | {c['change']} | 0 (not run) | – | – | – | – | – | – | – |")
            continue
        lines.append(
            f"| {c['cell']} | {c['axis']} | {c['change']} | {_runs(c)} | {_fmt(c['severity_index'], 4)} | "
            f"{_fmt(c['rop_m_h'], 2)} | {_fmt(c['stick_fraction'])} | {_fmt(c['paired_vs_bar'], 4)} | "
            f"{yes[c['beats_bar']]} | {_fmt(c['paired_vs_startup'], 4)} | {yes[c['beats_startup']]} |"
        )
    lines += [
        "",
        "**What the agents do, and what it cost** (mean surface speed and WOB: IQM of the episodes' means; "
        "the drive alone at the agent's own set-point: each run's own drive with no agent, held at that run's "
        "mean speed and WOB, on the same episodes, Δ paired per episode; Δ vs the base cell: each run against "
        "the base cell's run of the same training seed, per episode; steps/s: training steps per second "
        "of `train`'s wall time, validation included; wall: the runs' training time summed)",
        "",
        "| cell | surface speed (rad/s) | WOB (kN) | inside the action box | its drive alone at its set-point | "
        "Δ severity vs it | beats it | Δ severity vs the base cell | final model collapsed | steps/s | "
        "train wall (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in summary["cells"]:
        if not c["runs"]:
            continue
        sps = f"{min(c['steps_per_s']):.0f}–{max(c['steps_per_s']):.0f}"
        m = "matched_severity_index" in c
        lines.append(
            f"| {c['cell']} | {_fmt(c['surface_speed_rad_s'], 2)} | {_fmt(c['wob_kn'], 0)} | {yes[c['inside_box']]} | "
            f"{_fmt(c['matched_severity_index'], 4) if m else '–'} | {_fmt(c['paired_vs_matched'], 4) if m else '–'} | "
            f"{yes[c['beats_matched']] if m else '–'} | {_fmt(c.get('paired_vs_base'), 4)} | "
            f"{c['final_collapsed']} of {c['runs']} | {sps} | "
            f"{sum(c['train_seconds']):.0f} |"
        )
    return "\n".join(lines) + "\n"


def plot(summary: dict[str, Any], path: Path) -> None:
    """Severity per cell with its interval; the bar and the start-up schedule as bands (per sensing)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cells = summary["cells"]
    fig, ax = plt.subplots(figsize=(11, 4.2))
    x = np.arange(len(cells))
    colours = {"shared": ("tab:green", "tab:red"), "ideal": ("tab:olive", "tab:purple")}
    for sensing, b in summary["baselines"].items():
        idx = [i for i, c in enumerate(cells) if c["sensing"] == sensing]
        if not idx:
            continue
        spans = [(i - 0.45, i + 0.45) for i in idx] if sensing == "ideal" else [(-0.5, len(cells) - 0.5)]
        for fam, colour in ((b["bar"], colours[sensing][0]), ("startup", colours[sensing][1])):
            m, lo, hi = b["rows"][fam]["severity_index"]
            for j, (a, z) in enumerate(spans):
                label = f"{fam} ({sensing}): {m:.3f}" if j == 0 else None
                ax.fill_between([a, z], [lo, lo], [hi, hi], color=colour, alpha=0.25, label=label)
                ax.plot([a, z], [m, m], color=colour, lw=1)
    for i, c in enumerate(cells):
        if not c["runs"]:
            continue
        m, lo, hi = c["severity_index"]
        if not all(v is not None and np.isfinite(v) for v in (m, lo, hi)):
            continue  # an infinite severity (a bit at rest) has no point on the plot; the table gives it
        ax.errorbar(
            [i],
            [m],
            yerr=[[m - lo], [hi - m]],
            fmt="o",
            color="black",
            capsize=4,
            label="agents (IQM, 95 %)" if i == 0 else None,
        )
        if "matched_severity_index" in c and all(np.isfinite(v) for v in c["matched_severity_index"]):
            m, lo, hi = c["matched_severity_index"]
            ax.errorbar(
                [i + 0.25],
                [m],
                yerr=[[m - lo], [hi - m]],
                fmt="s",
                color="grey",
                capsize=3,
                ms=4,
                label="its drive alone at its set-point" if i == 0 else None,
            )
    ax.set_xticks(x, [f"{c['cell']}\n({c['runs']} runs)" for c in cells], fontsize=8)
    ax.set_yscale("log")
    ax.set_ylabel("steady severity index, IQM [95 %]")
    ax.set_title("RealisticSensing: agents per ablation cell against the tuned drives")
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def scenario_rows(
    summaries: dict[str, dict[str, Any]], cell_names: Sequence[str] = SCENARIO_CELLS
) -> list[dict[str, Any]]:
    """One row per scenario and cell of ``cell_names`` (the shared-sensing ones): the scenario's bar and
    start-up schedule and the cell's figures against them."""
    rows = []
    for scn, sm in summaries.items():
        b = sm["baselines"]["shared"]
        bar_row, st = b["rows"][b["bar"]], b["rows"]["startup"]
        for c in sm["cells"]:
            if c["cell"] not in cell_names or c["sensing"] != "shared":
                continue
            rows.append(
                {
                    "scenario": scn,
                    "env_id": sm["env_ids"]["shared"],
                    "bar": b["bar"],
                    "bar_label": bar_row["label"],
                    "bar_severity_index": bar_row["severity_index"],
                    "bar_rop_m_h": bar_row["rop_m_h"],
                    "startup_severity_index": st["severity_index"],
                    "startup_rop_m_h": st["rop_m_h"],
                    **{
                        k: c.get(k)
                        for k in (
                            "cell",
                            "runs",
                            "runs_carried",
                            "severity_index",
                            "rop_m_h",
                            "stick_fraction",
                            "paired_vs_bar",
                            "beats_bar",
                            "rop_equal_or_better",
                            "paired_vs_startup",
                            "beats_startup",
                            "surface_speed_rad_s",
                            "wob_kn",
                            "paired_vs_matched",
                        )
                    },
                }
            )
    return rows


def scenario_table(rows: Sequence[dict[str, Any]], s: Settings) -> str:
    """The markdown table of :func:`scenario_rows`, and how many scenarios each cell beats the bar in."""
    yes = {True: "yes", False: "no", None: "–"}
    lines = [
        f"**Per scenario** (shared sensors; B = {s.budget} steps; {s.episodes} held-out episodes per run; the bar: "
        "the scenario's best tuned drive on its held-out episodes; severity and ROP: IQM [95 %]; Δ: paired per "
        "episode, agent − bar, and agent − its own drive alone held at the agent's mean set-point; beats: intervals "
        "disjoint, and for the bar the ROP within the driller's tolerance)",
        "",
        "| scenario | the bar | bar severity | bar ROP (m/h) | start-up severity | cell | runs | severity [95 %] | "
        "ROP (m/h) | Δ severity vs the bar | beats the bar | beats start-up | Δ severity vs its drive alone at its set-point |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if not r["runs"]:
            lines.append(
                f"| {r['scenario']} | {r['bar']} | {_fmt(r['bar_severity_index'], 4)} | {_fmt(r['bar_rop_m_h'], 2)} | "
                f"{_fmt(r['startup_severity_index'], 4)} | {r['cell']} | 0 (not run) | – | – | – | – | – | – |"
            )
            continue
        lines.append(
            f"| {r['scenario']} | {r['bar']} | {_fmt(r['bar_severity_index'], 4)} | {_fmt(r['bar_rop_m_h'], 2)} | "
            f"{_fmt(r['startup_severity_index'], 4)} | {r['cell']} | {_runs(r)} | {_fmt(r['severity_index'], 4)} | "
            f"{_fmt(r['rop_m_h'], 2)} | {_fmt(r['paired_vs_bar'], 4)} | {yes[r['beats_bar']]} | "
            f"{yes[r['beats_startup']]} | {_fmt(r.get('paired_vs_matched'), 4)} |"
        )
    lines.append("")
    for cell in dict.fromkeys(r["cell"] for r in rows):
        mine = [r for r in rows if r["cell"] == cell and r["runs"]]
        won = [r["scenario"] for r in mine if r["beats_bar"]]
        st = [r["scenario"] for r in mine if r["beats_startup"]]
        lines.append(
            f"- `{cell}` beats the bar in {len(won)} of {len(mine)} scenarios run"
            f"{' (' + ', '.join(won) + ')' if won else ''}; the start-up schedule in {len(st)} of {len(mine)}"
            f"{' (' + ', '.join(st) + ')' if st else ''}."
        )
    return "\n".join(lines) + "\n"


def plot_scenarios(
    summaries: dict[str, dict[str, Any]], path: Path, cell_names: Sequence[str] = SCENARIO_CELLS
) -> None:
    """Per scenario: the cells' severities with their intervals against the bar's and the start-up
    schedule's bands (shared sensors)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(summaries)
    fig, axes = plt.subplots(1, n, figsize=(2.6 * n + 1.5, 3.8), squeeze=False)
    for ax, (scn, sm) in zip(axes[0], summaries.items()):
        b = sm["baselines"]["shared"]
        cells = [c for c in sm["cells"] if c["cell"] in cell_names and c["sensing"] == "shared"]
        for fam, colour in ((b["bar"], "tab:green"), ("startup", "tab:red")):
            m, lo, hi = b["rows"][fam]["severity_index"]
            if not all(v is not None and np.isfinite(v) and v > 0 for v in (m, lo, hi)):
                continue  # a bit at rest (infinite severity): the table gives it
            ax.axhspan(lo, hi, color=colour, alpha=0.25, label=f"{fam}: {m:.3f}")
            ax.axhline(m, color=colour, lw=1)
        for i, c in enumerate(cells):
            if not c["runs"] or not all(v is not None and np.isfinite(v) for v in c["severity_index"]):
                continue
            m, lo, hi = c["severity_index"]
            ax.errorbar([i], [m], yerr=[[m - lo], [hi - m]], fmt="o", color="black", capsize=4)
        ax.set_xticks(range(len(cells)), [f"{c['cell']}\n({c['runs']} runs)" for c in cells], fontsize=8)
        ax.set_xlim(-0.6, len(cells) - 0.4)
        ax.set_yscale("log")
        ax.set_title(scn, fontsize=9)
        ax.legend(fontsize=6, loc="best")
    axes[0][0].set_ylabel("steady severity index, IQM [95 %]")
    fig.suptitle(
        "Agents (black: IQM, 95 %) against each scenario's bar and start-up schedule, shared sensors", fontsize=9
    )
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def update_page(page: Path, text: str, marker: str = "ablation") -> None:
    """Replace the part of ``page`` between ``<!-- <marker>:begin -->`` and ``<!-- <marker>:end -->``."""
    doc = page.read_text()
    pat = re.compile(rf"(<!-- {marker}:begin -->\n).*?(<!-- {marker}:end -->)", re.S)
    if not pat.search(doc):
        raise ValueError(f"{page} has no <!-- {marker}:begin --> ... <!-- {marker}:end --> markers")
    page.write_text(pat.sub(lambda m: m.group(1) + text + m.group(2), doc))


def report(
    plan: dict[str, list[Cell]],
    bases: dict[str, dict[str, Any]],
    work: Path,
    out: Path,
    s: Settings,
    page: Path | None,
    started: float,
) -> dict[str, Any]:
    """Summarise what ``work`` holds for the scenarios and cells of ``plan`` (scenario → cells; ``bases``:
    scenario → sensing → its tuned baselines). The headline scenario's figures are the top level of
    ``ablation.json`` (and ``severity.png``, the page's ``ablation`` markers); the other scenarios' are
    under ``scenarios`` (and in ``scenarios.png``); every scenario's base and set-point cells are in
    ``scenario_rows`` and the table between the page's ``ablation-scenarios`` markers."""
    from stickslip.training.reproduce import provenance

    doc: dict[str, Any] = {
        "provenance": provenance(["python", "benchmarks/race_ablation.py", *sys.argv[1:]]),
        "settings": dataclasses.asdict(s),
        "history": HISTORY,
        "severity_weight": SEVERITY,
        "budget_factor": BUDGET_FACTOR,
        "wall_seconds_so_far": time.perf_counter() - started,
    }
    summaries: dict[str, dict[str, Any]] = {}
    for scn, cells in plan.items():
        records = load_records(cells, work, scn)
        summaries[scn] = summarise(cells, records, bases[scn], s, scn)
        part = {"summary": summaries[scn], "baselines": bases[scn], "runs": records}
        if scn == HEADLINE:
            doc.update(part)
        else:
            doc.setdefault("scenarios", {})[scn] = part
    rows = scenario_rows(summaries)
    doc["scenario_rows"] = rows
    _write(out / "ablation.json", doc)
    text = tables(summaries[HEADLINE], s) if HEADLINE in summaries else ""
    across = scenario_table(rows, s) if len(summaries) > 1 or HEADLINE not in summaries else ""
    (out / "tables.md.txt").write_text(text + ("\n" if text and across else "") + across)
    if HEADLINE in summaries:
        plot(summaries[HEADLINE], out / "severity.png")
    if across:
        plot_scenarios(summaries, out / "scenarios.png")
    if page is not None:
        if text:
            update_page(page, text)
        if across:
            update_page(page, across, "ablation-scenarios")
    return doc


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budget", type=int, default=200_000, help="B: training steps of a base-budget run")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--episodes", type=int, default=50, help="held-out episodes (the same for every controller)")
    ap.add_argument("--validation", type=int, default=8, help="validation episodes per tuning candidate")
    ap.add_argument("--eval-freq", type=int, default=None, help="steps between validation checkpoints (default B/4)")
    ap.add_argument("--eval-episodes", type=int, default=8, help="validation episodes of the best-checkpoint callback")
    ap.add_argument(
        "--scenario",
        default=HEADLINE,
        help=f"comma-separated scenarios on the shared sensors, of {', '.join(shared_scenarios())}: the headline "
        f"({HEADLINE}) runs --cells, the others --scenario-cells",
    )
    ap.add_argument("--cells", default="all", help=f"comma-separated, of {', '.join(c.name for c in CELLS)}")
    ap.add_argument(
        "--scenario-cells",
        default=",".join(SCENARIO_CELLS),
        help="the cells of the scenarios other than the headline (shared-sensing cells only)",
    )
    ap.add_argument("--work", type=Path, default=ROOT / "out" / "ablation", help="cache of the tunings and runs")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "benchmark" / "ablation")
    ap.add_argument("--page", type=Path, default=None, help="a docs page whose marked parts get the tables")
    ap.add_argument("--quick", action="store_true", help="tiny episodes and rollouts: the bookkeeping in seconds")
    ap.add_argument("--report-only", action="store_true", help="only summarise what --work holds (no new runs)")
    a = ap.parse_args(argv)
    if a.quick:
        s = Settings(budget=64, seeds=1, episodes=3, validation=1, eval_freq=32, n_eval_episodes=1, quick=True)
    else:
        s = Settings(a.budget, a.seeds, a.episodes, a.validation, a.eval_freq or max(a.budget // 4, 1), a.eval_episodes)

    def pick(spec: str, allowed: Sequence[Cell], what: str) -> list[Cell]:
        names = [c.name for c in allowed] if spec == "all" else spec.split(",")
        unknown = sorted(set(names) - {c.name for c in allowed})
        if unknown:
            ap.error(f"unknown {what} {unknown}: they are {[c.name for c in allowed]}")
        return [c for c in allowed if c.name in names]

    scns = list(dict.fromkeys(a.scenario.split(",")))
    bad = sorted(set(scns) - set(shared_scenarios()))
    if bad:
        ap.error(f"--scenario: {bad} not among the suite's scenarios on the shared sensors {shared_scenarios()}")
    plan = {
        scn: pick(a.cells, CELLS, "cell(s)")
        if scn == HEADLINE
        else pick(a.scenario_cells, [c for c in CELLS if c.sensing == "shared"], "--scenario-cells cell(s)")
        for scn in scns
    }
    work = a.work
    work.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()

    def log(msg: str) -> None:
        print(f"[{time.strftime('%H:%M:%S')} +{time.perf_counter() - started:.0f} s] {msg}", flush=True)

    import torch

    torch.set_num_threads(1)
    if a.report_only:
        missing = [scn for scn in plan if not (scenario_dir(work, scn) / "baselines_shared.json").is_file()]
        if missing:
            ap.error(f"--report-only: {work} holds no tuned baselines of {missing}")
    # every scenario's tunings first, then the runs
    bases = {
        scn: {
            sensing: tune_and_evaluate(sensing, s, work, log, scn, a.report_only)
            for sensing in dict.fromkeys(c.sensing for c in [CELLS[0], *cells])
        }
        for scn, cells in plan.items()
    }
    drives = {scn: {sensing: residual_drive(b) for sensing, b in bs.items()} for scn, bs in bases.items()}
    for scn, ds in drives.items():
        for sensing, d in ds.items():
            log(f"[{scn} {sensing}] the agents' drive: {d['label']}; the bar (held-out): {bar(bases[scn][sensing])}")
    if a.report_only:
        for scn, cells in plan.items():
            ensure_matched(cells, s, work, log, scn)
        report(plan, bases, work, a.out, s, a.page, started)
        return 0
    # seed-major (every scenario's and cell's seed 0 first), so that a grid cut short still has every axis
    for seed in range(s.seeds):
        for scn, cells in plan.items():
            for c in cells:
                rec = train_and_evaluate(c, seed, drives[scn][c.sensing], bases[scn][c.sensing], s, work, log, scn)
                matched(c, rec, s, work, log, scn)
                # no report between runs (its bootstrap intervals and figures took 1-2 min a run on the loaded
                # machine): a grid cut short is reported as far as it got by --report-only
    report(plan, bases, work, a.out, s, a.page, started)
    log("done")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
