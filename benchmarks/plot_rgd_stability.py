"""The stability map of steady drilling of the coupled (RGD) string, with simulated points.

    cargo run --release --example rgd_stability -- hook 0.5 > docs/figures/rgd_stability_mixed_hook.json
    cargo run --release --example rgd_stability -- eps 0.5 > docs/figures/rgd_stability_mixed_eps.json
    cargo run --release --example rgd_stability -- zeta 0.5 > docs/figures/rgd_stability_mixed_zeta.json
    .venv/bin/python benchmarks/plot_rgd_stability.py docs/figures/rgd_stability_mixed_{hook,eps,zeta}.json \
        docs/figures/rgd_stability_map.png \
        --reference docs/figures/rgd_stability_{hook,eps,zeta}.json

(the example's second argument is the axial mass's ``mass_lumping``: 0.5 is
``stickslip/DragBit-v1``'s mixed mass, 0 or none the consistent mass of DragBit-v0 and of the paper
frame's default ``Params``).

Three panels, bit speed against the hoisting speed, the rock's intrinsic specific energy and
the cutting force ratio: the linear boundary (every root of the characteristic equation stable above it), the
simulated onset (the kicked steady state's oscillation grows below it, decays above), and on
the grid ω = 2…40 rad/s the simulated growth (red ×) or decay (blue o). ``--reference`` adds the
linear boundary of other runs of the same parameters (e.g. the other axial mass) as a thin line.
The title names each data set's mass lumping and the commit that computed it (from the JSON).
See docs/rgd.md, "The linear stability boundary".
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def mass_label(d: dict[str, Any]) -> str:
    lam = float(d.get("mass_lumping", 0.0))
    return "consistent mass, λ = 0" if lam == 0.0 else f"mixed mass, λ = {lam:g}"


def panel(ax: plt.Axes, data: dict[str, Any], scale: float, label: str, ref: dict[str, Any] | None) -> None:
    rows = data["rows"]
    xs = [r["x"] * scale for r in rows]
    for r, x in zip(rows, xs, strict=True):
        grows = [g["omega"] for g in r["grid"] if g["growth_per_s"] > 0]
        decays = [g["omega"] for g in r["grid"] if g["growth_per_s"] <= 0]
        ax.scatter([x] * len(grows), grows, marker="x", color="tab:red", s=14, lw=0.8)
        ax.scatter([x] * len(decays), decays, marker="o", facecolors="none", color="tab:blue", s=12, lw=0.6)
    ax.plot(xs, [r["boundary_rad_s"] for r in rows], "k-", lw=1.6,
            label=f"linear boundary (roots of D), {mass_label(data)}")
    ax.plot(xs, [r["onset_rad_s"] for r in rows], "--", color="tab:orange", lw=1.4,
            label=f"simulated onset, {mass_label(data)}")
    if ref is not None:
        ax.plot([r["x"] * scale for r in ref["rows"]], [r["boundary_rad_s"] for r in ref["rows"]], ":",
                color="tab:purple", lw=1.2, label=f"linear boundary, {mass_label(ref)} (commit {ref.get('commit', '?')})")
    for r, x in zip(rows, xs, strict=True):
        # an isolated unstable lobe: stable grid points below the boundary (the speed above which all is stable)
        gap = [g["omega"] for g in r["grid"] if g["rhp_zeros"] == 0 and g["omega"] < r["boundary_rad_s"]]
        if gap:
            lobe = [g["omega"] for g in r["grid"] if g["rhp_zeros"] > 0 and g["omega"] > min(gap)]
            ax.annotate(f"unstable lobe {min(lobe):g}–{max(lobe):g} rad/s\n(stable {min(gap):g}–{max(gap):g})",
                        (x, r["boundary_rad_s"]), xytext=(-8, 6), textcoords="offset points", ha="right", fontsize=7)
    ax.scatter([], [], marker="x", color="tab:red", label="simulation: oscillation grows")
    ax.scatter([], [], marker="o", facecolors="none", color="tab:blue", label="simulation: decays")
    ax.set_xlabel(label)
    ax.set_ylabel("bit speed Ω₀ = ω (rad/s)")
    ax.set_ylim(0, 41)
    ax.grid(alpha=0.3)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("paths", nargs="+", type=Path, help="the example's JSON files, then the figure's path")
    ap.add_argument("--reference", nargs="*", type=Path, default=[],
                    help="JSON files of the same parameters whose boundary is drawn as a thin line")
    a = ap.parse_args()
    *inputs, out = a.paths
    data = [json.loads(p.read_text()) for p in inputs]
    refs = {}
    for p in a.reference:
        d = json.loads(p.read_text())
        refs[d["param"]] = d
    labels = {
        "hook": (1e3, "hoisting speed V₀ (mm/s)  [ε = 60 MPa, ζ = 0.6]"),
        "eps": (1e-6, "intrinsic specific energy ε (MPa)  [V₀ = 10 mm/s, ζ = 0.6]"),
        "zeta": (1.0, "cutting force ratio ζ (–)  [V₀ = 10 mm/s, ε = 60 MPa]"),
    }
    fig, axes = plt.subplots(1, len(data), figsize=(5.5 * len(data), 4.9), squeeze=False)
    for ax, d in zip(axes[0], data, strict=True):
        scale, label = labels[d["param"]]
        panel(ax, d, scale, label, refs.get(d["param"]))
    axes[0][0].legend(fontsize=7, loc="upper right")
    made = sorted({f"{mass_label(d)}: commit {d.get('commit', 'not recorded')}" for d in data})
    fig.suptitle("Steady drilling of the coupled string (RGD bit, paper string, hoisting speed prescribed): "
                 f"stable above the boundary\n{'; '.join(made)}", fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=120)


if __name__ == "__main__":
    main()
