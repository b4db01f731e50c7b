"""The stability map of steady drilling of the coupled (RGD) string, with simulated points.

    cargo run --release --example rgd_stability -- hook > /tmp/rgd_hook.json
    cargo run --release --example rgd_stability -- eps > /tmp/rgd_eps.json
    cargo run --release --example rgd_stability -- zeta > /tmp/rgd_zeta.json
    .venv/bin/python benchmarks/plot_rgd_stability.py /tmp/rgd_hook.json /tmp/rgd_eps.json \
        /tmp/rgd_zeta.json docs/figures/rgd_stability_map.png

Three panels, bit speed against the hoisting speed, the rock's intrinsic specific energy and
the cutting force ratio: the linear boundary (every root of the characteristic equation stable above it), the
simulated onset (the kicked steady state's oscillation grows below it, decays above), and on
the grid ω = 2…40 rad/s the simulated growth (red ×) or decay (blue o). See docs/rgd.md,
"The linear stability boundary".
"""

from __future__ import annotations

import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def panel(ax: plt.Axes, data: dict, scale: float, label: str) -> None:
    rows = data["rows"]
    xs = [r["x"] * scale for r in rows]
    for r, x in zip(rows, xs, strict=True):
        grows = [g["omega"] for g in r["grid"] if g["growth_per_s"] > 0]
        decays = [g["omega"] for g in r["grid"] if g["growth_per_s"] <= 0]
        ax.scatter([x] * len(grows), grows, marker="x", color="tab:red", s=14, lw=0.8)
        ax.scatter([x] * len(decays), decays, marker="o", facecolors="none", color="tab:blue", s=12, lw=0.6)
    ax.plot(xs, [r["boundary_rad_s"] for r in rows], "k-", lw=1.6, label="linear boundary (roots of D)")
    ax.plot(xs, [r["onset_rad_s"] for r in rows], "--", color="tab:orange", lw=1.4, label="simulated onset")
    ax.scatter([], [], marker="x", color="tab:red", label="simulation: oscillation grows")
    ax.scatter([], [], marker="o", facecolors="none", color="tab:blue", label="simulation: decays")
    ax.set_xlabel(label)
    ax.set_ylabel("bit speed Ω₀ = ω (rad/s)")
    ax.set_ylim(0, 41)
    ax.grid(alpha=0.3)


def main() -> None:
    *inputs, out = sys.argv[1:]
    data = []
    for path in inputs:
        with open(path) as f:
            data.append(json.load(f))
    labels = {
        "hook": (1e3, "hoisting speed V₀ (mm/s)  [ε = 60 MPa, ζ = 0.6]"),
        "eps": (1e-6, "intrinsic specific energy ε (MPa)  [V₀ = 10 mm/s]"),
        "zeta": (1.0, "cutting force ratio ζ  [V₀ = 10 mm/s, ε = 60 MPa]"),
    }
    fig, axes = plt.subplots(1, len(data), figsize=(5.5 * len(data), 4.5), squeeze=False)
    for ax, d in zip(axes[0], data, strict=True):
        scale, label = labels[d["param"]]
        panel(ax, d, scale, label)
    axes[0][0].legend(fontsize=8, loc="upper right")
    fig.suptitle("Steady drilling of the coupled string (RGD bit, paper string): stable above the boundary")
    fig.tight_layout()
    fig.savefig(out, dpi=120)


if __name__ == "__main__":
    main()
