"""ROP against stick-slip severity across fixed settings, with the drag bit (``bit_model="rgd"``)
and, for contrast, with the paper's bit.

Every cell of a speed × WOB grid of fixed actions runs one episode of the drag-bit scenario
(``--scenario``, default ``stickslip/DragBit-v1``; warm-up at its own setting, no random start),
under the stiff drive (which leaves stick-slip where it arises) and under SoftSpeed (which cures
much of it at the same setting). The episode and its metrics window are the suite's ranking window
of the scenario (``--window ranking``: DragBit-v1 450 s, metrics from 330 s) or the env's own
(``--window env``: 180 s, metrics from 60 s). For each cell: the episode's severity index, stick
fraction, mean ROP, MSE and contact losses, and the ROP of steady drilling at that setting,
``n d_n Ω/2π`` with ``d_n = (W − n a ℓ σ)/(n a ζ ε)`` (the drag-bit law at the commanded WOB and
surface speed). The figure plots ROP / steady ROP against the severity; the data go to a JSON
beside it, with a ``meta`` entry naming the env ids, the windows and the commit that made them.

    .venv/bin/python benchmarks/rop_vs_severity.py --out docs/figures/rgd_rop_vs_severity.png

``--replot JSON`` redraws a figure from its data (``--env-id``/``--commit`` name a JSON made
before the ``meta`` entry). ``--n-speed``/``--n-wob`` size the grid (cost: the drag bit's env
step is about twice the paper bit's; the 9 × 6 grid of DragBit-v1 with its ranking window runs
3 × 54 episodes of 450 s plus warm-up).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from stickslip import scenarios  # noqa: E402
from stickslip.env import EnvConfig  # noqa: E402
from stickslip.vector import map_grid, run_map_cells  # noqa: E402

#: Where a cell whose bit stuck for good (severity infinite or above this) is drawn.
STUCK_SEVERITY = 100.0
#: Severity bands of the summary (upper edges, each band above the previous edge; then the cells
#: stuck for good, severity ≥ STUCK_SEVERITY).
BANDS = (0.1, 1.0, 3.0)


def steady_rop(cfg: EnvConfig, speed: float, wob: float) -> float:
    """The drag bit's steady ROP at a surface speed (rad/s) and WOB (N), m/s."""
    b = cfg.drag_bit
    n = b.n_blades
    wf = n * b.bit_radius_m * b.wear_flat_length_m * b.contact_stress_pa
    kw = n * b.bit_radius_m * b.cutting_force_ratio * b.intrinsic_specific_energy_pa
    return n * max(wob - wf, 0.0) / kw * speed / (2 * math.pi)


def run(cfg: EnvConfig, n_speed: int, n_wob: int, seed: int) -> list[dict[str, float]]:
    cells = map_grid(n_speed, n_wob)
    col = run_map_cells(cfg, cells, seed, True)
    out = []
    for i, a in enumerate(cells):
        speed, wob = cfg.setpoints(tuple(a))
        out.append({
            "speed_rad_s": speed,
            "wob_n": wob,
            "severity_index": float(col["severity_index"][i]),
            "stick_fraction": float(col["stick_fraction"][i]),
            "mean_rop_m_s": float(col["mean_rop_m_s"][i]),
            "mse_pa": float(col["mse_pa"][i]) if "mse_pa" in col else float("nan"),
            "steady_rop_m_s": steady_rop(cfg, speed, wob) if cfg.bit_model == "rgd" else float("nan"),
            "contact_losses": float(col["contact_losses"][i]),
        })
    return out


def commit() -> str:
    """The short hash of HEAD, with ``+dirty`` if the work tree differs from it (outside docs/figures)."""
    h = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True).stdout
    dirty = subprocess.run(["git", "status", "--porcelain", "--", ".", ":!docs/figures"], capture_output=True,
                           text=True, check=True).stdout.strip()
    return h.strip() + ("+dirty" if dirty else "")


def ratio(r: dict[str, float]) -> float:
    return r["mean_rop_m_s"] / r["steady_rop_m_s"] if r["steady_rop_m_s"] > 0 else float("nan")


def summary(rows: list[dict[str, float]]) -> list[dict[str, Any]]:
    """ROP / steady ROP per severity band (cells with a steady ROP > 0): count, median, min, max."""
    edges = [(-math.inf, BANDS[0]), *zip(BANDS, (*BANDS[1:], STUCK_SEVERITY), strict=True),
             (STUCK_SEVERITY, math.inf)]
    out = []
    for lo, hi in edges:
        stuck = hi == math.inf

        def inside(s: float, lo: float = lo, hi: float = hi, stuck: bool = stuck) -> bool:
            return s >= lo if stuck else lo < s <= hi and s < STUCK_SEVERITY

        band = [ratio(r) for r in rows if r["steady_rop_m_s"] > 0 and inside(r["severity_index"])]
        out.append({"band": "stuck for good" if stuck else f"({max(lo, 0.0):g}, {hi:g}]", "cells": len(band),
                    **({"ratio_median": float(np.median(band)), "ratio_min": float(np.min(band)),
                        "ratio_max": float(np.max(band))} if band else {})})
    return out


def plot(data: dict[str, Any], out: Path) -> None:
    meta = data["meta"]
    stamp = (f"{meta['env_id']} (episodes {meta['episode_s']:g} s, metrics from {meta['metrics_start_s']:g} s), "
             f"commit {meta['commit']}")
    fig, axs = plt.subplots(1, 2, figsize=(12, 4.8))
    ax = axs[0]
    sc = None
    for key, mk in (("rgd/stiff_pi", "o"), ("rgd/soft_speed", "s")):
        rows = [r for r in data[key] if r["steady_rop_m_s"] > 0]
        sev = np.minimum([r["severity_index"] for r in rows], STUCK_SEVERITY)
        sc = ax.scatter(sev, [ratio(r) for r in rows], c=[r["wob_n"] / 1e3 for r in rows], marker=mk,
                        cmap="viridis", label=f"drag bit, {key.split('/')[1]} drive", edgecolors="k", linewidths=0.4)
    assert sc is not None
    fig.colorbar(sc, ax=ax, label="WOB command (kN)")
    ax.axhline(1.0, color="0.5", lw=0.8, label="steady drilling's ROP")
    ax.axvline(0.1, color="r", lw=0.8, ls="--", label="severity 0.1 (the driller's rule)")
    ax.set_xscale("symlog", linthresh=0.1)
    ax.set_xlim(left=0.0)
    ax.set_xlabel(f"episode severity index (Ω_max − Ω_min)/(2 Ω_mean), –\n(bit stuck for good: drawn at {STUCK_SEVERITY:g})")
    ax.set_ylabel("ROP / steady-drilling ROP at the setting, –")
    ax.set_title("drag bit (bit_model = rgd): ROP relative to steady drilling", fontsize=10)
    ax.legend(loc="best", fontsize=7)
    ax = axs[1]
    for key, mk in (("rgd/stiff_pi", "o"), ("paper/stiff_pi", "^")):
        rows = data[key]
        label = (f"drag bit ({meta['env_id']}), stiff drive" if key.startswith("rgd")
                 else f"paper bit ({meta['paper_env_id']}), stiff drive")
        ax.scatter(np.minimum([r["severity_index"] for r in rows], STUCK_SEVERITY),
                   [r["mean_rop_m_s"] * 3600 for r in rows], marker=mk, label=label, edgecolors="k", linewidths=0.4)
    ax.set_xscale("symlog", linthresh=0.1)
    ax.set_xlim(left=0.0)
    ax.set_xlabel(f"episode severity index, –\n(bit stuck for good: drawn at {STUCK_SEVERITY:g})")
    ax.set_ylabel("mean ROP over the metrics window (m/h)")
    ax.set_title("ROP against severity, stiff drive", fontsize=10)
    ax.legend(fontsize=7)
    fig.suptitle(f"ROP against stick-slip severity over a {meta['grid'][0]} × {meta['grid'][1]} grid of fixed "
                 f"settings: {stamp}", fontsize=9)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)


def report(data: dict[str, Any]) -> None:
    for key, rows in data.items():
        if key == "meta":
            continue
        share = np.mean([r["severity_index"] > 0.1 for r in rows])
        print(key, f"(severity > 0.1 in {100 * share:.0f} % of the cells)")
        for r in rows:
            print(f"  {r['speed_rad_s']:5.1f} rad/s {r['wob_n'] / 1e3:6.1f} kN  severity {r['severity_index']:7.3f}"
                  f"  stick {r['stick_fraction']:.3f}  ROP {r['mean_rop_m_s'] * 3600:6.2f} m/h  ratio {ratio(r):.3f}"
                  f"  losses {r['contact_losses']:.0f}")
        if key.startswith("rgd"):
            for b in summary(rows):
                print("   band", b)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("docs/figures/rgd_rop_vs_severity.png"))
    ap.add_argument("--scenario", default="stickslip/DragBit-v1", help="the drag-bit scenario's id")
    ap.add_argument("--paper-scenario", default="stickslip/RealisticSensing-v1", help="the paper-bit contrast's id")
    ap.add_argument("--window", choices=("ranking", "env"), default="ranking",
                    help="the episode and metrics window: the suite's ranking window or the env's own")
    ap.add_argument("--n-speed", type=int, default=9)
    ap.add_argument("--n-wob", type=int, default=6)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--replot", type=Path, help="redraw the figure from this JSON instead of running")
    ap.add_argument("--env-id", help="with --replot: the env id of a JSON without a meta entry")
    ap.add_argument("--commit", help="with --replot: the commit that made a JSON without a meta entry")
    a = ap.parse_args()
    if a.replot is not None:
        data = json.loads(a.replot.read_text())
        if "meta" not in data:
            if not (a.env_id and a.commit):
                sys.exit("--replot of a JSON without a meta entry needs --env-id and --commit")
            data = {"meta": {"env_id": a.env_id, "commit": a.commit, "paper_env_id": a.paper_scenario,
                             "episode_s": 180.0, "metrics_start_s": 60.0, "grid": [a.n_speed, a.n_wob],
                             "seed": a.seed, "note": "meta added on replot"}, **data}
        plot(data, a.out)
        a.out.with_suffix(".json").write_text(json.dumps(data, indent=1) + "\n")
        report(data)
        return
    data = {"meta": {"env_id": a.scenario, "paper_env_id": a.paper_scenario, "commit": commit(),
                     "window": a.window, "grid": [a.n_speed, a.n_wob], "seed": a.seed,
                     "command": " ".join(["benchmarks/rop_vs_severity.py", *sys.argv[1:]])}}
    starts = dict(start_smooth_probability=0.0, start_rest_probability=0.0)

    def cfg_of(env_id: str) -> EnvConfig:
        s = scenarios.scenario(env_id)
        return s.ranking_config(**starts) if a.window == "ranking" else scenarios.config(env_id, **starts)

    base = cfg_of(a.scenario)
    if base.bit_model != "rgd":
        sys.exit(f"--scenario {a.scenario} does not drill with the drag bit")
    data["meta"].update(episode_s=base.episode_s, metrics_start_s=base.metrics_start_s,
                        mass_lumping=base.axial.mass_lumping)
    for mode in ("stiff_pi", "soft_speed"):
        cfg = dataclasses.replace(base, drive=dataclasses.replace(base.drive, mode=mode))
        data[f"rgd/{mode}"] = run(cfg, a.n_speed, a.n_wob, a.seed)
    # the paper's bit on the same grid of speeds (its own WOB range), for contrast
    paper = cfg_of(a.paper_scenario)
    data["meta"].update(paper_episode_s=paper.episode_s, paper_metrics_start_s=paper.metrics_start_s)
    data["paper/stiff_pi"] = run(paper, a.n_speed, a.n_wob, a.seed)
    data["meta"]["summary"] = {k: summary(v) for k, v in data.items() if k.startswith("rgd")}
    plot(data, a.out)
    a.out.with_suffix(".json").write_text(json.dumps(data, indent=1) + "\n")
    report(data)


if __name__ == "__main__":
    main()
