"""ROP against stick-slip severity across fixed settings, with the drag bit (``bit_model="rgd"``)
and, for contrast, with the paper's bit.

Every cell of a speed × WOB grid of fixed actions runs one episode of the ``DragBit`` scenario
(warm-up at its own setting, no random start), under the stiff drive (which leaves stick-slip
where it arises) and under SoftSpeed (which cures much of it at the same setting). For each cell:
the episode's severity index and mean ROP, and the ROP of steady drilling at that setting,
``n d_n Ω/2π`` with ``d_n = (W − n a ℓ σ)/(n a ζ ε)`` (the drag-bit law at the commanded WOB and
surface speed). The figure plots ROP / steady ROP against the severity; the data go to a JSON
beside it.

    .venv/bin/python benchmarks/rop_vs_severity.py --out docs/figures/rgd_rop_vs_severity.png
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from stickslip import scenarios  # noqa: E402
from stickslip.env import EnvConfig  # noqa: E402
from stickslip.vector import map_grid, run_map_cells  # noqa: E402

#: Where a cell whose bit stuck for good (severity infinite or above this) is drawn.
STUCK_SEVERITY = 100.0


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
            "steady_rop_m_s": steady_rop(cfg, speed, wob) if cfg.bit_model == "rgd" else float("nan"),
            "contact_losses": float(col["contact_losses"][i]),
        })
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("docs/figures/rgd_rop_vs_severity.png"))
    ap.add_argument("--n-speed", type=int, default=9)
    ap.add_argument("--n-wob", type=int, default=6)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    base = scenarios.config("DragBit", start_smooth_probability=0.0, start_rest_probability=0.0)
    data: dict[str, list[dict[str, float]]] = {}
    for mode in ("stiff_pi", "soft_speed"):
        cfg = dataclasses.replace(base, drive=dataclasses.replace(base.drive, mode=mode))
        data[f"rgd/{mode}"] = run(cfg, a.n_speed, a.n_wob, a.seed)
    # the paper's bit on the same grid of speeds (its own WOB range), for contrast
    paper = scenarios.config("RealisticSensing", start_smooth_probability=0.0, start_rest_probability=0.0)
    data["paper/stiff_pi"] = run(paper, a.n_speed, a.n_wob, a.seed)

    fig, axs = plt.subplots(1, 2, figsize=(11, 4.3))
    ax = axs[0]
    for key, mk in (("rgd/stiff_pi", "o"), ("rgd/soft_speed", "s")):
        rows = [r for r in data[key] if r["steady_rop_m_s"] > 0]
        sev = np.minimum([r["severity_index"] for r in rows], STUCK_SEVERITY)
        ratio = np.array([r["mean_rop_m_s"] / r["steady_rop_m_s"] for r in rows])
        sc = ax.scatter(sev, ratio, c=[r["wob_n"] / 1e3 for r in rows], marker=mk, cmap="viridis",
                        label=key.split("/")[1], edgecolors="k", linewidths=0.4)
    fig.colorbar(sc, ax=ax, label="WOB command (kN)")
    ax.axhline(1.0, color="0.5", lw=0.8)
    ax.axvline(0.1, color="r", lw=0.8, ls="--", label="severity 0.1")
    ax.set_xscale("symlog", linthresh=0.1)
    ax.set_xlim(left=0.0)
    ax.set_xlabel(f"episode severity index (max − min)/(2 mean); stuck for good at {STUCK_SEVERITY:g}")
    ax.set_ylabel("ROP / steady-drilling ROP at the setting")
    ax.set_title("drag bit (bit_model = rgd), DragBit-v0 settings")
    ax.legend(loc="best", fontsize=8)
    ax = axs[1]
    for key, mk in (("rgd/stiff_pi", "o"), ("paper/stiff_pi", "^")):
        rows = data[key]
        ax.scatter(np.minimum([r["severity_index"] for r in rows], STUCK_SEVERITY),
                   [r["mean_rop_m_s"] * 3600 for r in rows], marker=mk, label=key, edgecolors="k", linewidths=0.4)
    ax.set_xscale("symlog", linthresh=0.1)
    ax.set_xlim(left=0.0)
    ax.set_xlabel("episode severity index")
    ax.set_ylabel("mean ROP (m/h)")
    ax.set_title("ROP against severity, stiff drive")
    ax.legend(fontsize=8)
    fig.tight_layout()
    a.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(a.out, dpi=120)
    a.out.with_suffix(".json").write_text(json.dumps(data, indent=1) + "\n")
    for key, rows in data.items():
        share = np.mean([r["severity_index"] > 0.1 for r in rows])
        print(key, f"(severity > 0.1 in {100 * share:.0f} % of the cells)")
        for r in rows:
            ratio = r["mean_rop_m_s"] / r["steady_rop_m_s"] if r["steady_rop_m_s"] > 0 else float("nan")
            print(f"  {r['speed_rad_s']:5.1f} rad/s {r['wob_n'] / 1e3:6.1f} kN  severity {r['severity_index']:7.3f}"
                  f"  stick {r['stick_fraction']:.3f}  ROP {r['mean_rop_m_s'] * 3600:6.2f} m/h  ratio {ratio:.3f}"
                  f"  losses {r['contact_losses']:.0f}")


if __name__ == "__main__":
    main()
