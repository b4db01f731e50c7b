"""Evaluate controllers against random friction and write the benchmark report.

:func:`evaluate` runs each controller on the same held-out set of episode
seeds, all episodes of a controller at once in the native vector env, with
deterministic actions. :func:`summarise` gives per-controller means with 95 %
bootstrap intervals, :func:`iqm` the interquartile mean over several training
seeds with a stratified bootstrap interval (the rliable recommendation), and
:func:`write_report` the markdown report, CSV/JSON and plots.

Seed sets: training envs use seeds below :data:`EVAL_SEED_BASE`; the held-out
evaluation episodes use ``EVAL_SEED_BASE + i`` and the validation episodes of
the training-time evaluation callback ``VALIDATION_SEED_BASE + i``, so the
three sets are disjoint.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .controllers import Controller, FixedSetting
from .env import EPISODE_KEYS, INFO_KEYS, EnvConfig
from .vector import DrillStringVectorEnv

__all__ = [
    "TRAIN_SEED_MAX",
    "EVAL_SEED_BASE",
    "VALIDATION_SEED_BASE",
    "eval_seeds",
    "validation_seeds",
    "EpisodeResults",
    "evaluate",
    "bootstrap_ci",
    "iqm",
    "summarise",
    "METRICS",
    "write_report",
]

#: Training seeds (and their sub-env offsets) stay below this.
TRAIN_SEED_MAX = 1_000_000
#: Held-out evaluation episodes use seeds EVAL_SEED_BASE + i.
EVAL_SEED_BASE = 1_000_000
#: Validation episodes (EvalCallback during training) use VALIDATION_SEED_BASE + i.
VALIDATION_SEED_BASE = 2_000_000


def eval_seeds(n: int) -> list[int]:
    """The seeds of the ``n`` held-out evaluation episodes."""
    return [EVAL_SEED_BASE + i for i in range(n)]


def validation_seeds(n: int) -> list[int]:
    """The seeds of the ``n`` validation episodes."""
    return [VALIDATION_SEED_BASE + i for i in range(n)]


#: Reported metrics: key, label, unit scale, unit, lower is better.
METRICS: tuple[tuple[str, str, float, str, bool], ...] = (
    ("severity_index", "SSI (max−min)/(2·mean)", 1.0, "", True),
    ("severity_index_range", "SSI (max−min)/mean", 1.0, "", True),
    ("stick_fraction", "stick fraction", 1.0, "", True),
    ("mean_rop_m_s", "ROP", 3600.0, "m/h", False),
    ("mse_pa", "MSE", 1e-6, "MPa", True),
    ("bit_speed_max_rad_s", "max bit speed", 1.0, "rad/s", True),
    ("surface_torque_max_nm", "peak surface torque", 1e-3, "kN·m", True),
    ("surface_speed_rad_s", "mean surface speed", 1.0, "rad/s", False),
    ("wob_n", "mean WOB", 1e-3, "kN", False),
)


@dataclass
class EpisodeResults:
    """Per-episode metrics of one controller, and the trace of its first episode."""

    name: str
    drive_mode: str
    seeds: list[int]
    metrics: dict[str, NDArray[np.float64]]
    """key → [episode] (EPISODE_KEYS, plus surface_speed_rad_s and wob_n means)."""
    trace: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    """Per-step info of the first episode (INFO_KEYS and t_s)."""
    run: str = ""
    """The training run (seed) of an agent, for the IQM across runs."""


def evaluate(
    controllers: Sequence[Controller],
    config: EnvConfig | None = None,
    n_episodes: int = 100,
    progress: bool | Callable[[str, int, int], None] = False,
) -> list[EpisodeResults]:
    """Run every controller for ``n_episodes`` held-out episodes (seeds
    :func:`eval_seeds`), deterministic actions, one vector env per controller."""
    if isinstance(n_episodes, bool) or not isinstance(n_episodes, (int, np.integer)) or n_episodes < 1:
        raise ValueError(f"n_episodes = {n_episodes!r} is invalid: must be an integer >= 1")
    if not controllers:
        raise ValueError("controllers is empty: give at least one")
    base = config if config is not None else EnvConfig()
    seeds = eval_seeds(int(n_episodes))
    bar = None
    if progress is True:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(controllers), unit="controller", desc="evaluating")
    out = []
    for c in controllers:
        cfg = c.config(base)
        venv = DrillStringVectorEnv(len(seeds), config=cfg)
        obs, _ = venv.reset(seed=seeds)
        steps = venv._b.max_steps
        surf = np.zeros(len(seeds))
        wob = np.zeros(len(seeds))
        trace = {k: np.zeros(steps) for k in INFO_KEYS}
        ep = None
        for t in range(steps):
            act, _ = c.policy.predict(obs, deterministic=True)
            obs, _, _, trunc, infos = venv.step(act)  # shape (episodes, 2), checked by the env
            surf += infos["surface_speed_rad_s"] / steps
            wob += infos["wob_n"] / steps
            for k in INFO_KEYS:
                trace[k][t] = infos[k][0]
            if trunc.all():
                ep = {k: infos["episode_" + k].copy() for k in EPISODE_KEYS}
            if callable(progress):
                progress(c.name, t + 1, steps)
        assert ep is not None, "the episodes did not end together"
        ep["surface_speed_rad_s"] = surf
        ep["wob_n"] = wob
        trace["t_s"] = np.arange(1, steps + 1, dtype=np.float64) * cfg.control_interval_s
        out.append(EpisodeResults(c.name, c.drive_mode, seeds, ep, trace))
        venv.close()
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    return out


def _finite_or_inf(x: Any) -> NDArray[np.float64]:
    v = np.asarray(x, dtype=float).reshape(-1)
    return v[~np.isnan(v)]


def iqm_of(v: Any) -> float:
    """The interquartile mean: the mean of the middle 50 % (infinite values sort to the ends)."""
    v = np.sort(_finite_or_inf(v))
    n = v.size
    if n == 0:
        return float("nan")
    lo, hi = int(np.floor(0.25 * n)), int(np.ceil(0.75 * n))
    return float(v[lo:hi].mean()) if hi > lo else float(v.mean())


def bootstrap_ci(
    x: Any, stat: Callable[[NDArray[np.float64]], float] = np.mean, n_boot: int = 2000, level: float = 0.95, seed: int = 0
) -> tuple[float, float, float]:
    """(statistic, low, high): the percentile bootstrap interval of ``stat`` over
    ``x`` (NaNs dropped), from ``n_boot`` resamples drawn with ``seed``."""
    v = _finite_or_inf(x)
    if v.size == 0:
        return float("nan"), float("nan"), float("nan")
    if not 0 < level < 1:
        raise ValueError(f"level = {level} is invalid: must be in (0, 1)")
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, v.size, size=(n_boot, v.size))
    with np.errstate(invalid="ignore"):
        boots = np.array([stat(v[i]) for i in idx])
    a = (1 - level) / 2
    return float(stat(v)), float(np.quantile(boots, a)), float(np.quantile(boots, 1 - a))


def iqm(runs: Sequence[Any], n_boot: int = 2000, level: float = 0.95, seed: int = 0) -> tuple[float, float, float]:
    """Interquartile mean over all episodes of several training runs, with a
    two-level stratified bootstrap interval: runs resampled with replacement,
    then episodes within each drawn run, so that both the spread between
    training seeds and that between episodes widen the interval."""
    rs = [_finite_or_inf(r) for r in runs]
    rs = [r for r in rs if r.size]
    if not rs:
        return float("nan"), float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    point = iqm_of(np.concatenate(rs))
    boots = np.empty(n_boot)
    for b in range(n_boot):
        pick = rng.integers(0, len(rs), len(rs))
        boots[b] = iqm_of(np.concatenate([rs[j][rng.integers(0, rs[j].size, rs[j].size)] for j in pick]))
    a = (1 - level) / 2
    return point, float(np.quantile(boots, a)), float(np.quantile(boots, 1 - a))


def summarise(results: Sequence[EpisodeResults]) -> list[dict[str, Any]]:
    """One row per controller: the interquartile mean of every metric over the
    episodes (over all runs of an agent trained with several seeds) with its 95 %
    bootstrap interval (stratified over runs), and the plain mean."""
    groups: dict[str, list[EpisodeResults]] = {}
    for r in results:
        groups.setdefault(r.name, []).append(r)
    rows = []
    for name, rs in groups.items():
        row: dict[str, Any] = {"controller": name, "drive_mode": rs[0].drive_mode, "runs": len(rs),
                               "episodes": sum(len(r.seeds) for r in rs)}
        for key, *_ in METRICS:
            m, lo, hi = iqm([r.metrics[key] for r in rs])
            row[key] = m
            row[key + "_lo"] = lo
            row[key + "_hi"] = hi
            allv = np.concatenate([_finite_or_inf(r.metrics[key]) for r in rs])
            row[key + "_mean"] = float(np.mean(allv)) if allv.size else float("nan")
        rows.append(row)
    return rows


def _fmt(row: dict[str, Any], key: str, scale: float) -> str:
    m, lo, hi = row[key] * scale, row[key + "_lo"] * scale, row[key + "_hi"] * scale
    if not np.isfinite(m):
        return "–"
    digits = 3 if abs(m) < 10 else 1
    return f"{m:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def markdown_table(rows: Sequence[dict[str, Any]]) -> str:
    """The results as a markdown table (IQM [95 % interval])."""
    head = ["controller", "drive", "n"] + [f"{label} ({unit})" if unit else label for _, label, _, unit, _ in METRICS]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        n = f"{r['runs']}×{r['episodes'] // max(r['runs'], 1)}" if r["runs"] > 1 else str(r["episodes"])
        cells = [r["controller"], r["drive_mode"], n] + [_fmt(r, k, s) for k, _, s, _, _ in METRICS]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_report(
    results: Sequence[EpisodeResults],
    out: Path,
    config: EnvConfig | None = None,
    stick_slip_map: Any = None,
    notes: str = "",
) -> dict[str, Path]:
    """Write ``report.md`` (the table and the plots), ``results.csv``,
    ``results.json`` and the PNG plots into ``out``; return their paths."""
    from .plotting import plot_bars, plot_stick_slip_maps, plot_traces

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cfg = config if config is not None else EnvConfig()
    rows = summarise(results)
    paths = {
        "report": out / "report.md",
        "csv": out / "results.csv",
        "json": out / "results.json",
        "bars": out / "ssi_rop.png",
        "traces": out / "traces.png",
    }
    with open(paths["csv"], "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    per_episode = {
        f"{r.name}#{r.run}" if r.run else r.name: {
            "drive_mode": r.drive_mode,
            "seeds": r.seeds,
            **{k: [None if not np.isfinite(x) else float(x) for x in v] for k, v in r.metrics.items()},
        }
        for r in results
    }
    safe_rows = [{k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in r.items()} for r in rows]
    paths["json"].write_text(json.dumps({"summary": safe_rows, "episodes": per_episode}, indent=1))
    plot_bars(rows, paths["bars"])
    firsts: dict[str, EpisodeResults] = {}
    for r in results:
        firsts.setdefault(r.name, r)
    plot_traces(list(firsts.values()), paths["traces"])
    if stick_slip_map is not None:
        paths["map"] = out / "stick_slip_map.png"
        maps = stick_slip_map if isinstance(stick_slip_map, list) else [stick_slip_map]
        plot_stick_slip_maps(maps, paths["map"])
    n_ep = len(results[0].seeds)
    text = [
        "# stickslip benchmark: stick-slip controllers against random friction",
        "",
        f"{n_ep} held-out episodes per controller (seeds {EVAL_SEED_BASE}…{EVAL_SEED_BASE + n_ep - 1}, disjoint from "
        f"training and validation), each {cfg.episode_s:g} s after a {cfg.warmup_s:g} s warm-up into developed "
        "stick-slip under the stiff drive (the same start for every controller); deterministic actions. The metrics "
        f"cover each episode from {cfg.metrics_start_s:g} s on (the controller's steady state, not its way out of the "
        "start). Values: interquartile mean over the episodes (over all episodes of all training seeds for an agent) "
        "[95 % bootstrap interval; for agents stratified: training runs, then episodes, resampled].",
        "",
        f"Environment: speed {cfg.speed_min_rad_s}–{cfg.speed_max_rad_s} rad/s, WOB {cfg.wob_min_n / 1e3:.0f}–"
        f"{cfg.wob_max_n / 1e3:.0f} kN, control interval {cfg.control_interval_s} s, observation '{cfg.observation}', "
        f"friction noise S = {cfg.bit.noise_intensity}, randomised friction coefficients: {cfg.randomize_friction}. "
        "ROP here is depth of cut × bit revolutions, so at a matched mean speed and WOB it is equal by construction; "
        "it differs between controllers only through their mean speed and WOB.",
        "",
        markdown_table(rows),
        "",
        "![SSI and ROP](ssi_rop.png)",
        "",
        "Bit speed (interval mean with its min–max band) and the surface-torque / bit-speed phase plane of every "
        f"controller on the same episode (seed {EVAL_SEED_BASE}):",
        "",
        "![traces](traces.png)",
    ]
    if "map" in paths:
        text += ["", "Fixed settings over the action box (the fixed-speed stick-slip map; each panel says its start):",
                 "", "![map](stick_slip_map.png)"]
    if notes:
        text += ["", notes]
    paths["report"].write_text("\n".join(text) + "\n")
    return paths


def matched_fixed(agent: EpisodeResults, config: EnvConfig) -> Controller:
    """The fixed setting at the agent's mean surface speed and WOB (the baseline to beat)."""
    s = float(np.clip(np.mean(agent.metrics["surface_speed_rad_s"]), config.speed_min_rad_s, config.speed_max_rad_s))
    w = float(np.clip(np.mean(agent.metrics["wob_n"]), config.wob_min_n, config.wob_max_n))
    return Controller(f"fixed at {agent.name}'s set-point ({s:.1f} rad/s, {w / 1e3:.0f} kN)", FixedSetting.at(config, s, w))
