"""The benchmark suite's leaderboard: tables, sentences and plots from the cached evaluations.

:func:`write_leaderboard` turns what :mod:`stickslip.training.benchmark` measured into
``leaderboard.md`` and ``leaderboard.json`` and, per scenario, a Pareto plot (ROP
against severity), the traces of the hardest episodes and the fixed-setting
stick-slip map. Every value is an interquartile mean over the held-out episodes
(over all episodes of all training runs for an agent) with a 95 % bootstrap
interval, stratified for agents: training runs resampled, then episodes within each.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from stickslip._files import atomic_write_text, save_figure

#: Leaderboard columns: key, label, scale, unit.
COLUMNS: tuple[tuple[str, str, float, str], ...] = (
    ("severity_index", "severity (steady)", 1.0, ""),
    ("stick_fraction", "stick fraction (steady)", 1.0, ""),
    ("mean_rop_m_s", "ROP (steady)", 3600.0, "m/h"),
    ("mse_pa", "MSE (steady)", 1e-6, "MPa"),
    ("time_to_suppress_s", "time to suppress", 1.0, "s"),
    ("stick_time_s", "stick time (episode)", 1.0, "s"),
    ("torque_cycles_per_min", "torque cycles ≥ 2 kN·m", 1.0, "1/min"),
    ("peak_bit_speed_rad_s", "peak bit speed", 1.0, "rad/s"),
)
AGENTS = ("PPO", "SAC", "generalist PPO")
#: Below this steady ROP (1 m/h) a controller does not drill: it ranks last, whatever its severity.
MIN_DRILLING_ROP_M_S = 1.0 / 3600.0


def _metrics(c: dict[str, Any]) -> dict[str, np.ndarray]:
    return {k: np.array([np.inf if v is None else v for v in vs], dtype=float) for k, vs in c["metrics"].items()}


def rows_of(doc: dict[str, Any]) -> list[dict[str, Any]]:
    """One row per controller of a scenario's evaluation: IQM [95 % interval] of every column."""
    from stickslip.evaluation import SUPPRESS_THRESHOLD, iqm

    groups: dict[str, list[dict[str, Any]]] = {}
    for c in doc["controllers"]:
        groups.setdefault(c["name"], []).append(c)
    rows = []
    for name, cs in groups.items():
        ms = [_metrics(c) for c in cs]
        row: dict[str, Any] = {"controller": name, "runs": len(cs), "episodes": sum(len(m["severity_index"]) for m in ms),
                               "agent": name in AGENTS}
        for key, *_ in COLUMNS:
            row[key] = list(iqm([m[key] for m in ms]))
        never = np.concatenate([~np.isfinite(m["time_to_suppress_s"]) for m in ms])
        row["never_suppressed"] = float(never.mean())
        row["meets_rule"] = bool(row["severity_index"][0] <= SUPPRESS_THRESHOLD and row["stick_fraction"][0] == 0.0)
        rows.append(row)

    def rank(r: dict[str, Any]) -> tuple:
        # the driller's rule first (highest ROP among those that meet it), then severity, stick time, MSE;
        # a controller that does not drill (steady ROP below MIN_DRILLING_ROP) ranks last
        if r["mean_rop_m_s"][0] < MIN_DRILLING_ROP_M_S:
            return (2, r["severity_index"][0])
        if r["meets_rule"]:  # ROP equal to 0.1 m/h counts as equal: then the lower severity ranks first
            return (0, -round(r["mean_rop_m_s"][0] * 3600.0, 1), r["severity_index"][0])
        return (1, r["severity_index"][0], r["stick_time_s"][0], r["mse_pa"][0])

    rows.sort(key=rank)
    for i, r in enumerate(rows):
        r["rank"] = i + 1
    return rows


def _fmt(v: list[float], scale: float) -> str:
    m, lo, hi = (x * scale for x in v)
    if not np.isfinite(m):
        return "never" if m == np.inf else "–"
    d = 3 if abs(m) < 1 else 2 if abs(m) < 10 else 1
    hi_s = "∞" if hi == np.inf else f"{hi:.{d}f}"
    return f"{m:.{d}f} [{lo:.{d}f}, {hi_s}]"


def table(rows: list[dict[str, Any]]) -> str:
    head = ["#", "controller", "n"] + [f"{lab} ({u})" if u else lab for _, lab, _, u in COLUMNS] + ["never suppressed"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        n = f"{r['runs']}×{r['episodes'] // r['runs']}" if r["runs"] > 1 else str(r["episodes"])
        name = f"**{r['controller']}**" if r["agent"] else r["controller"]
        cells = [str(r["rank"]), name, n] + [_fmt(r[k], s) for k, _, s, _ in COLUMNS] + [f"{r['never_suppressed']:.0%}"]
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out)


def _disjoint(a: list[float], b: list[float]) -> bool:
    return a[2] < b[1] or b[2] < a[1]


def sentence(name: str, rows: list[dict[str, Any]]) -> str:
    """Which controller wins on ``name`` and by how much, in one sentence."""
    classical = [r for r in rows if not r["agent"] and " at PPO's set-point" not in r["controller"]]
    agents = [r for r in rows if r["agent"]]
    best = classical[0]
    s = (f"**{name}**: {best['controller']} wins among the tuned baselines (severity {_fmt(best['severity_index'], 1)}, "
         f"ROP {best['mean_rop_m_s'][0] * 3600:.1f} m/h{'' if best['meets_rule'] else ', not meeting the rule'})")
    if agents:
        ag = min(agents, key=lambda r: (not r["meets_rule"], -round(r["mean_rop_m_s"][0] * 3600, 1) if r["meets_rule"]
                                        else r["severity_index"][0], r["severity_index"][0]))
        if _disjoint(ag["severity_index"], best["severity_index"]):
            verdict = "lower" if ag["severity_index"][0] < best["severity_index"][0] else "higher"
            cmp = f"a {verdict} severity than it, with disjoint intervals"
        else:
            cmp = "a severity whose interval overlaps it"
        rop = ag["mean_rop_m_s"][0] - best["mean_rop_m_s"][0]
        s += (f"; the best agent, {ag['controller']}, has {cmp} ({_fmt(ag['severity_index'], 1)}) at "
              f"{abs(rop) * 3600:.1f} m/h {'more' if rop >= 0 else 'less'} ROP.")
    else:
        s += "."
    return s


def _pareto(name: str, rows: list[dict[str, Any]], tuning: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8.5, 5.5))
    for fam, ch in tuning["families"].items():
        c = ch["candidates"]
        sev = [10.0 if x["severity_index"] is None else max(x["severity_index"], 1e-3) for x in c]  # None: infinite
        ax.scatter(sev, [x["mean_rop_m_s"] * 3600 for x in c], s=8, alpha=0.35,
                   label=f"{fam} grid (validation)")
    for r in rows:
        m, lo, hi = r["severity_index"]
        y = r["mean_rop_m_s"][0] * 3600
        ax.errorbar([max(m, 1e-3)], [y], xerr=[[max(m - lo, 0)], [max(hi - m, 0) if np.isfinite(hi) else 0]],
                    fmt="*" if r["agent"] else "o", ms=10 if r["agent"] else 6, color="k" if r["agent"] else "C3", capsize=3)
        label = r["controller"].split(":")[0].replace(" at PPO's set-point", "@PPO").split(" (")[0]
        ax.annotate(label, (max(m, 1e-3), y), xytext=(4, 4), textcoords="offset points", fontsize=7)
    ax.axvline(0.1, color="0.5", ls="--", lw=0.8)
    ax.set_xscale("log")
    ax.set_xlabel("steady-state severity index (max−min)/(2·mean), IQM [95 %]")
    ax.set_ylabel("ROP (m/h)")
    ax.set_title(f"{name}: ROP against severity (held-out: red baselines, black agents; dots: tuning grid)", fontsize=9)
    ax.legend(fontsize=6, loc="lower left")
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def _hardest(name: str, doc: dict[str, Any], rows: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    classical = [r for r in rows if not r["agent"] and " at PPO's" not in r["controller"]]
    picks = [classical[0]["controller"]] + [a for a in AGENTS if any(r["controller"] == a for r in rows)]
    chosen = []
    for p in picks:
        cs = [c for c in doc["controllers"] if c["name"] == p]
        worst = max(cs, key=lambda c: max(_metrics(c)["severity_index"]))
        chosen.append((p, worst))
    fig, axs = plt.subplots(len(chosen), 1, figsize=(12, 2.4 * len(chosen) + 0.5), squeeze=False)
    for ax, (p, c) in zip(axs[:, 0], chosen):
        h = {k: np.asarray(v, dtype=float) for k, v in c["hardest"].items()}
        t = h["t_s"]
        ax.fill_between(t, h["bit_speed_min_rad_s"], h["bit_speed_max_rad_s"], color="C1", alpha=0.3, lw=0)
        ax.plot(t, h["bit_speed_rad_s"], color="C1", lw=0.8, label="bit speed (mean, min–max)")
        ax.plot(t, h["surface_speed_rad_s"], color="C0", lw=1.0, label="surface speed")
        ax.set_ylabel("rad/s")
        seed = int(h["seed"][0]) if "seed" in h else -1
        ax.set_title(f"{p}{' (' + c['run'] + ')' if c['run'] else ''}: its hardest held-out episode (seed {seed})",
                     fontsize=9, loc="left")
        ax.grid(alpha=0.3)
    axs[0, 0].legend(fontsize=7, loc="upper right")
    axs[-1, 0].set_xlabel("time in episode (s)")
    fig.suptitle(f"{name}: the hardest episodes", fontsize=10)
    fig.tight_layout()
    save_figure(fig, path, dpi=100)
    plt.close(fig)


def write_leaderboard(evals: dict[str, dict[str, Any]], tunings: dict[str, dict[str, Any]], out: Path) -> dict[str, Path]:
    """Write ``leaderboard.md``, ``leaderboard.json`` and the per-scenario plots into ``out``."""
    from stickslip import scenarios
    from stickslip.plotting import plot_stick_slip_maps
    from stickslip.vector import stick_slip_map

    out = Path(out)
    doc: dict[str, Any] = {"scenarios": {}}
    md = ["# stickslip benchmark suite: the leaderboard", "",
          "Every controller on the same held-out episodes of each scenario. Values: interquartile mean [95 % "
          "bootstrap interval; for agents stratified over training runs, then episodes]. *Steady* metrics cover each "
          "episode from the scenario's `metrics_start_s` on; the others the whole episode. Ranking: the driller's "
          "rule first (the highest ROP among controllers with a steady severity ≤ 0.1 and no sticking), then the "
          "severity, the stick time and the MSE; a controller that does not drill (ROP below 1 m/h) ranks last. ROP here is depth of cut × bit revolutions, so it ranks "
          "controllers only through their mean speed and WOB; it does not fall with vibration. Agents in bold.", ""]
    sentences = []
    for name, ev in evals.items():
        rows = rows_of(ev)
        tun = tunings[name]
        sc = scenarios.scenario(name)
        pareto, hard, smap = out / f"{name}_pareto.png", out / f"{name}_hardest.png", out / f"{name}_map.png"
        _pareto(name, rows, tun, pareto)
        _hardest(name, ev, rows, hard)
        m = stick_slip_map(scenarios.config(name), 7, 7)
        plot_stick_slip_maps([m], smap)
        sent = sentence(name, rows)
        sentences.append(sent)
        doc["scenarios"][name] = {
            "id": sc.id, "summary": sc.summary, "stick_slip_frequency_hz": tun["stick_slip_frequency_hz"],
            "episodes": ev["episodes"], "rows": rows, "sentence": sent,
            "tuned": {f: {k: v for k, v in ch.items() if k != "candidates"} for f, ch in tun["families"].items()},
            "fixed_map_stick_slip_share": m.stick_slip_share,
        }
        md += [f"## {sc.id}", "", sc.summary, "",
               f"Stick-slip frequency (measured, stiff drive): {tun['stick_slip_frequency_hz']:.3f} Hz; fixed settings "
               f"that stick-slip under the stiff drive: {m.stick_slip_share:.0%} of a 7×7 grid. "
               f"{ev['episodes']} held-out episodes per controller.", "", table(rows), "", sent, "",
               "Tuned on the validation episodes (the driller's rule):", ""]
        md += [f"* {f}: {ch['label']}{'' if ch['met_rule'] else ' — no candidate met the rule: the lowest severity'}"
               for f, ch in tun["families"].items()]
        md += ["", f"![Pareto]({pareto.name}) ![hardest]({hard.name})", "", f"![map]({smap.name})", ""]
    md[4:4] = ["## In one sentence per scenario", ""] + [f"* {s}" for s in sentences] + [""]
    paths = {"markdown": out / "leaderboard.md", "json": out / "leaderboard.json"}
    atomic_write_text(paths["markdown"], "\n".join(md) + "\n")
    atomic_write_text(paths["json"], json.dumps(_safe(doc), indent=1))
    return paths


def _safe(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_safe(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(x) if np.isfinite(x) else None
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x
