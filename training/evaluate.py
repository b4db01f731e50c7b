"""Evaluate saved agents and baselines on held-out friction seeds and write the report.

    python -m training.evaluate runs/ppo_s0/model.zip runs/ppo_s1/model.zip fixed z_torque \\
        [--episodes 100] [--out report] [--speed 9 --wob 3.5e5]

Positional arguments are saved models (``.zip`` files of PPO or SAC; several
runs of the same algorithm are reported together as an interquartile mean) or
baseline names (``fixed``, ``stiff_pi``, ``soft_speed``, ``z_torque``,
``torque_feedback``; ``all`` for every baseline). Baselines hold the set-point
``--speed``/``--wob`` (default: the mean surface speed and WOB of the first
agent, else the middle of the box); every agent also gets ``fixed`` at its own
mean speed and WOB, the baseline it has to beat. Writes ``report.md``,
``results.csv``, ``results.json`` and the plots into ``--out``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from stickslip.controllers import BASELINES, Controller, baseline
from stickslip.env import EnvConfig
from stickslip.evaluation import EpisodeResults, evaluate, markdown_table, matched_fixed, summarise, write_report
from stickslip.vector import stick_slip_map


def load_agent(path: Path) -> tuple[str, Any]:
    """(algorithm, model) of a saved SB3 model."""
    from stable_baselines3 import PPO, SAC

    if not path.is_file():
        raise FileNotFoundError(f"model file {path} does not exist")
    errors = []
    for name, cls in (("ppo", PPO), ("sac", SAC)):
        try:
            return name, cls.load(str(path), device="cpu")
        except Exception as e:  # noqa: BLE001 (the other algorithm's loader fails on this file)
            errors.append(f"{name}: {e}")
    raise ValueError(f"{path} is neither a PPO nor a SAC model ({'; '.join(errors)})")


def run(
    items: list[str],
    out: Path,
    n_episodes: int = 100,
    speed: float | None = None,
    wob: float | None = None,
    config: EnvConfig | None = None,
    with_map: bool = True,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Evaluate ``items`` (model paths and baseline names) and write the report; returns the table rows."""
    if n_episodes < 1:
        raise ValueError(f"--episodes = {n_episodes} is invalid: must be at least 1")
    if not items:
        raise ValueError("give at least one model file or baseline name")
    cfg = config if config is not None else EnvConfig()
    names: list[str] = []
    agents: list[tuple[str, str, Any]] = []
    for it in items:
        if it == "all":
            names += [b for b in BASELINES if b != "stiff_pi"]
        elif it in BASELINES:
            names.append(it)
        elif it.endswith(".zip") or Path(it).exists():
            algo, model = load_agent(Path(it))
            agents.append((algo, it, model))
        else:
            raise ValueError(f"{it!r} is neither a model file nor a baseline name (baselines: {', '.join(BASELINES)}, all)")
    results: list[EpisodeResults] = []
    for algo, path, model in agents:
        r = evaluate([Controller(algo.upper(), model, cfg.drive.mode)], cfg, n_episodes, progress=progress)[0]
        r.run = str(path)
        results.append(r)
    groups: dict[str, list[EpisodeResults]] = {}
    for r in results:
        groups.setdefault(r.name, []).append(r)
    if (speed is None) != (wob is None):
        raise ValueError("give both --speed and --wob, or neither")
    baselines: list[Controller] = []
    for gname, rs in groups.items():
        pooled = EpisodeResults(gname, rs[0].drive_mode, rs[0].seeds,
                                {k: np.concatenate([r.metrics[k] for r in rs]) for k in rs[0].metrics})
        matched = matched_fixed(pooled, cfg)
        baselines.append(matched)
        if speed is None:
            # every baseline at the agent's own mean set-point ("fixed" there is the matched baseline)
            s_, w_ = cfg.setpoints(matched.policy.action)
            for n in dict.fromkeys(names):
                if n not in ("fixed", "stiff_pi"):
                    c = baseline(n, cfg, speed_rad_s=s_, wob_n=w_)
                    baselines.append(Controller(f"{n} at {gname}'s set-point", c.policy, c.drive_mode))
    if names and (speed is not None or not groups):
        if speed is not None:
            speed = float(np.clip(speed, cfg.speed_min_rad_s, cfg.speed_max_rad_s))
            wob = float(np.clip(wob, cfg.wob_min_n, cfg.wob_max_n))
        baselines += [baseline(n, cfg, speed_rad_s=speed, wob_n=wob) for n in dict.fromkeys(names)]
    if baselines:
        results += evaluate(baselines, cfg, n_episodes, progress=progress)
    smap = [stick_slip_map(cfg), stick_slip_map(cfg, warm_from_setting=False)] if with_map else None
    note = ""
    if speed is not None:
        note = f"Baselines hold {speed:.2f} rad/s and {wob / 1e3:.0f} kN."
    elif groups:
        note = ("Every baseline holds the mean surface speed and WOB of the agent it is named after; the drives that "
                "yield to torque (Z-Torque, torque feedback) may then turn slower on average than their set-point, "
                "see the mean surface speed column.")
    paths = write_report(results, out, cfg, smap, notes=note)
    rows = summarise(results)
    print(markdown_table(rows))
    print(f"\nreport: {paths['report']}")
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m training.evaluate", description=__doc__.splitlines()[0])
    ap.add_argument("items", nargs="+", help="model .zip files and/or baseline names (or 'all')")
    ap.add_argument("--episodes", type=int, default=100, help="held-out episodes per controller (default 100)")
    ap.add_argument("--out", type=Path, default=Path("report"))
    ap.add_argument("--speed", type=float, default=None, help="baseline surface speed set-point, rad/s")
    ap.add_argument("--wob", type=float, default=None, help="baseline WOB, N")
    ap.add_argument("--no-map", action="store_true", help="skip the fixed-setting stick-slip map")
    ap.add_argument("--randomize-friction", action="store_true",
                    help="draw the friction coefficients per episode (EnvConfig.randomize_friction)")
    a = ap.parse_args(argv)
    try:
        cfg = EnvConfig(randomize_friction=a.randomize_friction)
        run(a.items, a.out, a.episodes, a.speed, a.wob, config=cfg, with_map=not a.no_map)
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
