"""The benchmark suite's leaderboard: tables, sentences and plots from the cached evaluations.

:func:`write_leaderboard` turns what :mod:`stickslip.training.benchmark` measured into
``leaderboard.md`` and ``leaderboard.json`` and, per scenario, a Pareto plot (ROP
against severity), the traces of the hardest episodes and the fixed-setting
stick-slip map. Every value is an interquartile mean over the held-out episodes
(over all episodes of all training runs for an agent) with a 95 % bootstrap
interval (percentile), for agents a two-level bootstrap: training runs resampled, then
episodes within each drawn run (:func:`stickslip.evaluation.iqm`). Over all scenarios:
rliable's aggregates (:func:`aggregates`: IQM over runs × scenarios with its stratified
bootstrap interval, probability of improvement, performance profiles).
``python -m stickslip.training.report`` rewrites the leaderboard from saved results.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from stickslip._files import atomic_write_text, out_dir, save_figure
from stickslip.evaluation import MIN_DRILLING_ROP_M_S as E_MIN_DRILLING_ROP_M_S
from stickslip.evaluation import MSE_NA_REASON as E_MSE_NA_REASON
from stickslip.evaluation import ROP_TOLERANCE_M_H, ROP_TOLERANCE_REL, grid_edges
from stickslip.training.train import ALGO_CLASSES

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
#: The rows that are trained agents (every algorithm of the suite, and the generalist); the others are classical drives.
AGENTS = (*ALGO_CLASSES.values(), "generalist PPO")
#: Below this steady ROP (1 m/h) a controller does not drill: it ranks last, whatever its severity.
MIN_DRILLING_ROP_M_S = E_MIN_DRILLING_ROP_M_S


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

    for r in rows:
        if r["mean_rop_m_s"][0] < MIN_DRILLING_ROP_M_S:
            # a controller that does not drill has no specific energy: its MSE (energy over a depth
            # near 0) would read 4e16 MPa
            r["mse_pa"] = [None, None, None]
            r["mse_na"] = MSE_NA_REASON
    rows.sort(key=_ranking_key(rows))
    for i, r in enumerate(rows):
        r["rank"] = i + 1
    return rows


#: Why a row's MSE is ``null`` (``mse_na`` in leaderboard.json; "n/a" in the tables).
MSE_NA_REASON = E_MSE_NA_REASON


def _ranking_key(rows: list[dict[str, Any]]) -> Callable[[dict[str, Any]], tuple]:
    """The leaderboard's order: the driller's rule first (the highest ROP among the rows that meet
    it, ROPs within the rule's tolerance counting as equal and then the lower severity first:
    :func:`stickslip.evaluation.rop_tiers`), then the others by severity, stick time and MSE; a
    controller that does not drill (steady ROP below :data:`MIN_DRILLING_ROP_M_S`) ranks last."""
    from stickslip.evaluation import rop_tiers

    meets = [r for r in rows if r["meets_rule"] and r["mean_rop_m_s"][0] >= MIN_DRILLING_ROP_M_S]
    tier = dict(zip((id(r) for r in meets), rop_tiers([r["mean_rop_m_s"][0] for r in meets])))

    def key(r: dict[str, Any]) -> tuple:
        if r["mean_rop_m_s"][0] < MIN_DRILLING_ROP_M_S:
            return (2, r["severity_index"][0])
        if id(r) in tier:
            return (0, tier[id(r)], r["severity_index"][0], -r["mean_rop_m_s"][0])
        mse = r["mse_pa"][0]
        return (1, r["severity_index"][0], r["stick_time_s"][0], np.inf if mse is None else mse)

    return key


def fmt_cell(v: list[float | None], scale: float) -> str:
    if v[0] is None:
        return "n/a"  # not applicable (e.g. the MSE of a controller that does not drill)
    m, lo, hi = (np.inf if x is None else x * scale for x in v)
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
        cells = [str(r["rank"]), name, n] + [fmt_cell(r[k], s) for k, _, s, _ in COLUMNS] + [f"{r['never_suppressed']:.0%}"]
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out)


def _disjoint(a: list[float], b: list[float]) -> bool:
    return a[2] < b[1] or b[2] < a[1]


def best_of(rows: list[dict[str, Any]]) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """(the best tuned baseline, the best agent or None) among a scenario's ``rows`` in the
    leaderboard's order (:func:`rows_of`): the first classical row that is a tuned family's own
    choice (not a drive at an agent's set-point), and the first agent. The one rule the
    leaderboard's sentence, the README's table and ``--verify``'s sample use."""
    classical = [r for r in rows if not r["agent"] and " at PPO's set-point" not in r["controller"]]
    agents = [r for r in rows if r["agent"]]
    return classical[0], (agents[0] if agents else None)


def sentence(name: str, rows: list[dict[str, Any]]) -> str:
    """Which controller wins on ``name`` and by how much, in one sentence."""
    best, ag = best_of(rows)
    s = (f"**{name}**: {best['controller']} wins among the tuned baselines (severity {fmt_cell(best['severity_index'], 1)}, "
         f"ROP {best['mean_rop_m_s'][0] * 3600:.1f} m/h{'' if best['meets_rule'] else ', not meeting the rule'})")
    if ag is not None:
        if _disjoint(ag["severity_index"], best["severity_index"]):
            verdict = "lower" if ag["severity_index"][0] < best["severity_index"][0] else "higher"
            cmp = f"a {verdict} severity than it, with disjoint intervals"
        else:
            cmp = "a severity whose interval overlaps it"
        rop = ag["mean_rop_m_s"][0] - best["mean_rop_m_s"][0]
        s += (f"; the best agent, {ag['controller']}, has {cmp} ({fmt_cell(ag['severity_index'], 1)}) at "
              f"{abs(rop) * 3600:.1f} m/h {'more' if rop >= 0 else 'less'} ROP.")
    else:
        s += "."
    return s


def _place_labels(ax: Any, xy: list[tuple[float, float]], texts: list[str], fontsize: float = 7.5) -> None:
    """Write ``texts`` beside the points ``xy`` (data coordinates) so that no two labels overlap:
    each label goes to the first free slot (in display space) on a ring of growing radius around
    its point, joined to it by a thin line when moved away from it."""
    fig = ax.figure
    fig.canvas.draw()
    trans, inv = ax.transData, ax.transData.inverted()
    h = fontsize * fig.dpi / 72.0 * 1.25  # the label's height in pixels, with some leading
    placed: list[tuple[float, float, float, float]] = []
    pts = [trans.transform(p) for p in xy]
    order = sorted(range(len(xy)), key=lambda i: (-pts[i][1], pts[i][0]))
    for i in order:
        px, py = pts[i]
        w = 0.62 * fontsize * fig.dpi / 72.0 * len(texts[i]) + 4
        best = None
        for r in (0, 14, 24, 36, 50, 66, 84, 104, 126):
            for ang in ((0.0,) if r == 0 else np.linspace(0, 2 * np.pi, 16, endpoint=False)):
                cx, cy = px + 6 + r * np.cos(ang), py + 4 + r * np.sin(ang)
                box = (cx, cy - h / 2, cx + w, cy + h / 2)
                clash = any(not (box[2] < b[0] or b[2] < box[0] or box[3] < b[1] or b[3] < box[1]) for b in placed)
                # the label must not cover another point either
                clash = clash or any(box[0] - 8 <= qx <= box[2] + 8 and box[1] - 8 <= qy <= box[3] + 8
                                     for j, (qx, qy) in enumerate(pts) if j != i)
                if not clash:
                    best = (cx, cy, box)
                    break
            if best is not None:
                break
        if best is None:
            best = (px + 6, py + 4, (px + 6, py + 4 - h / 2, px + 6 + w, py + 4 + h / 2))
        cx, cy, box = best
        placed.append(box)
        tx, ty = inv.transform((cx, cy))
        moved = np.hypot(cx - px - 6, cy - py - 4) > 1
        ax.annotate(texts[i], xy[i], xytext=(tx, ty), textcoords="data", fontsize=fontsize, va="center", ha="left",
                    arrowprops=dict(arrowstyle="-", lw=0.5, color="0.4", shrinkA=0, shrinkB=2) if moved else None)


def _pareto(name: str, rows: list[dict[str, Any]], tuning: dict[str, Any], path: Path) -> None:
    """ROP against severity: the tuning grid (dots), the held-out results (markers with their
    interval), each marker numbered by its rank, the numbers named in a key beside the plot."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, key) = plt.subplots(1, 2, figsize=(12.5, 6.0), gridspec_kw={"width_ratios": [2.3, 1]})
    for fam, ch in tuning["families"].items():
        c = ch["candidates"]
        sev = [10.0 if x["severity_index"] is None else max(x["severity_index"], 1e-3) for x in c]  # None: infinite
        ax.scatter(sev, [x["mean_rop_m_s"] * 3600 for x in c], s=8, alpha=0.35,
                   label=f"{fam} grid (validation)")
    xy, labels = [], []
    for r in rows:
        m, lo, hi = r["severity_index"]
        y = r["mean_rop_m_s"][0] * 3600
        ax.errorbar([max(m, 1e-3)], [y], xerr=[[max(m - lo, 0)], [max(hi - m, 0) if np.isfinite(hi) else 0]],
                    fmt="*" if r["agent"] else "o", ms=10 if r["agent"] else 6, color="k" if r["agent"] else "C3", capsize=3)
        xy.append((max(m, 1e-3), y))
        labels.append(str(r["rank"]))
    ax.axvline(0.1, color="0.5", ls="--", lw=0.8)
    ax.set_xscale("log")
    ax.set_xlabel("steady-state severity index (max−min)/(2·mean), IQM [95 %]")
    ax.set_ylabel("ROP (m/h)")
    ax.set_title(f"{name}: ROP against severity (held-out: red baselines, black agents; dots: tuning grid)", fontsize=9)
    ax.legend(fontsize=6.5, loc="lower left")
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    _place_labels(ax, xy, labels)
    key.axis("off")
    import textwrap

    lines = [textwrap.fill(f"{r['rank']:>2} {'*' if r['agent'] else ' '} {r['controller']}", 50,
                           subsequent_indent=" " * 5) for r in rows]
    key.text(0.0, 1.0, "rank (* agent): controller\n\n" + "\n".join(lines), va="top", ha="left", fontsize=6.5,
             family="monospace", transform=key.transAxes)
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


#: The aggregates over scenarios: key, label, scale, unit, lower is better.
AGGREGATE_METRICS: tuple[tuple[str, str, float, str, bool], ...] = (
    ("severity_index", "steady severity index", 1.0, "", True),
    ("mean_rop_m_s", "steady ROP", 3600.0, "m/h", False),
)
#: Bootstrap replications of the aggregates' intervals (rliable's stratified bootstrap, seeded).
AGGREGATE_REPS = 2000
#: The thresholds of the performance profile: steady severity index, log-spaced.
PROFILE_TAUS = np.geomspace(0.005, 1.0, 41)


def _family(controller: str) -> str | None:
    """The baseline family of a tuned controller's name (``"z_torque: (...)"``), None for an agent or a
    tuned drive at an agent's set-point."""
    if controller in AGENTS or " at PPO's set-point" in controller or ":" not in controller:
        return None
    return controller.split(":", 1)[0]


def score_matrices(evals: dict[str, dict[str, Any]], key: str) -> dict[str, np.ndarray]:
    """rliable's score matrices: controller -> (runs × scenarios) of each run's interquartile mean
    of ``key`` over its held-out episodes. Agents by algorithm (PPO, SAC, the generalist PPO, which is
    on its own training scenario the PPO of that scenario), tuned baselines by family (one run per
    scenario: a tuned controller is deterministic); a controller missing from a scenario is left out."""
    from stickslip.evaluation import iqm_of
    from stickslip.training.benchmark import GENERALIST

    per: dict[str, dict[str, list[float]]] = {}
    for name, ev in evals.items():
        for c in ev["controllers"]:
            label = c["name"] if c["name"] in AGENTS else _family(c["name"])
            if label is None:
                continue
            v = iqm_of([np.inf if x is None else x for x in c["metrics"][key]])
            per.setdefault(label, {}).setdefault(name, []).append(v)
            if name == GENERALIST and c["name"] == "PPO":
                per.setdefault("generalist PPO", {}).setdefault(name, []).append(v)
    out = {}
    for label, by in per.items():
        if set(by) != set(evals) or len({len(v) for v in by.values()}) != 1:
            continue
        out[label] = np.array([by[n] for n in evals]).T  # runs × scenarios
    return out


def aggregates(evals: dict[str, dict[str, Any]], reps: int = AGGREGATE_REPS, seed: int = 0) -> dict[str, Any]:
    """rliable's aggregates over the scenarios (Agarwal et al. 2021): the IQM over runs × scenarios of
    every :data:`AGGREGATE_METRICS` with its 95 % stratified-bootstrap interval (runs resampled within
    each scenario), the probability that an agent's run has a lower steady severity than a tuned
    baseline's on a scenario (Mann–Whitney, averaged over scenarios) with its interval, and the
    performance profile (the share of runs × scenarios with a steady severity ≤ τ, with its interval).
    Every interval is seeded (``seed``): the same results give the same numbers."""
    import warnings

    from rliable import library as rly
    from rliable import metrics

    def rs() -> np.random.RandomState:
        return np.random.RandomState(seed)

    # rliable's stratified resampling draws from NumPy's global generator (np.random.choice in its
    # update_indices), whatever random_state it is given: seed that generator for each estimate, and
    # put back the caller's state afterwards
    saved = np.random.get_state()

    def seeded() -> np.random.RandomState:
        np.random.seed(seed)
        return rs()

    try:
        with warnings.catch_warnings():
            # rliable hands arch its RandomState as random_state=, which arch deprecates
            warnings.filterwarnings("ignore", message="random_state is deprecated", category=FutureWarning)
            return _aggregates(evals, reps, seeded, rly, metrics)
    finally:
        np.random.set_state(saved)


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> float:
    """P(X > Y) + P(X = Y) / 2 per task, averaged over the tasks, for score matrices (runs × tasks):
    the Mann–Whitney U statistic over ``runs_x · runs_y``, the number rliable's
    ``metrics.probability_of_improvement`` computes (a test checks they agree), counted directly
    here because scipy's ``mannwhitneyu`` costs milliseconds a call and the bootstrap calls it
    ``reps × tasks`` times."""
    gt = (x[:, None, :] > y[None, :, :]).sum(axis=(0, 1))
    eq = (x[:, None, :] == y[None, :, :]).sum(axis=(0, 1))
    return float(np.mean((gt + 0.5 * eq) / (x.shape[0] * y.shape[0])))


def _estimate(rly: Any, scores: Any, func: Callable[..., np.ndarray], reps: int,
              rs: Callable[[], Any]) -> tuple[np.ndarray, np.ndarray]:
    """rliable's point estimate of ``func`` on ``scores`` (a matrix, or a list of them) and its
    stratified-bootstrap interval (2 × ...). With one run per task every resample is the sample
    itself, so the interval is the point, and it is not resampled."""
    arrays = scores if isinstance(scores, list) else [scores]
    if all(a.shape[0] == 1 for a in arrays):
        p = np.asarray(func(*arrays))
        return p, np.stack([p, p])
    point, ci = rly.get_interval_estimates({"x": scores}, func, reps=reps, random_state=rs())
    return np.asarray(point["x"]), np.asarray(ci["x"])


def _aggregates(evals: dict[str, dict[str, Any]], reps: int, rs: Callable[[], Any], rly: Any, metrics: Any) -> dict[str, Any]:
    doc: dict[str, Any] = {"scenarios": list(evals), "reps": reps, "iqm": {}, "profile": {}, "probability_of_improvement": {}}
    sev = score_matrices(evals, "severity_index")
    for key, *_ in AGGREGATE_METRICS:
        sc = score_matrices(evals, key)
        for label, m in sc.items():
            point, ci = _estimate(rly, m, lambda x: np.array([metrics.aggregate_iqm(x)]), reps, rs)
            doc["iqm"].setdefault(label, {"runs": int(m.shape[0])})[key] = [float(point[0]), float(ci[0, 0]),
                                                                            float(ci[1, 0])]
    taus = PROFILE_TAUS
    for label, m in sev.items():
        # a share of scores <= tau is a share of negated scores >= -tau; rliable counts > (ties at tau are measure zero)
        point, ci = _estimate(rly, -m, lambda x: rly.score_distributions(x, -taus), reps, rs)
        doc["profile"][label] = {"share": point.tolist(), "low": ci[0].tolist(), "high": ci[1].tolist()}
    doc["profile_taus"] = taus.tolist()
    baselines = [k for k in sev if k not in AGENTS]
    for a in (k for k in AGENTS if k in sev):
        for b in baselines:
            point, ci = _estimate(rly, [-sev[a], -sev[b]], lambda x, y: np.array([probability_of_improvement(x, y)]),
                                  reps, rs)
            doc["probability_of_improvement"].setdefault(a, {})[b] = [float(point[0]), float(ci[0, 0]), float(ci[1, 0])]
    return doc


def _profile_plot(agg: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from rliable import plot_utils

    taus = np.asarray(agg["profile_taus"])
    prof = {k: np.asarray(v["share"]) for k, v in agg["profile"].items()}
    cis = {k: np.array([v["low"], v["high"]]) for k, v in agg["profile"].items()}
    fig, ax = plt.subplots(figsize=(8.5, 4.8))
    styles = {k: ("-" if k in AGENTS else "--") for k in prof}
    plot_utils.plot_performance_profiles(prof, taus, performance_profile_cis=cis, ax=ax, linestyles=styles,
                                         xlabel=r"steady severity index $\tau$",
                                         ylabel=r"share of runs × scenarios with severity $\leq \tau$",
                                         labelsize="medium", ticklabelsize="small")
    ax.set_xscale("log")
    ax.axvline(0.1, color="0.5", ls=":", lw=0.8)
    ax.legend(fontsize=7, loc="upper left", ncol=2)
    ax.set_title(f"Performance profiles over {len(agg['scenarios'])} scenarios (agents solid, tuned baselines dashed; "
                 "95 % stratified-bootstrap bands)", fontsize=9)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def aggregate_markdown(agg: dict[str, Any], profile_png: str | None) -> list[str]:
    """The leaderboard's section on the aggregates over scenarios."""
    md = ["## Over all scenarios (rliable)", "",
          f"Aggregates over the {len(agg['scenarios'])} scenarios with [rliable](https://github.com/google-research/rliable) "
          "(Agarwal et al., *Deep RL at the edge of the statistical precipice*, 2021). A run's score on a scenario is "
          "the interquartile mean of its held-out episodes; a tuned baseline family counts as one run per scenario (it "
          "is deterministic, so its interval, which resamples runs, is a point), the generalist PPO is, on its own training scenario, that scenario's PPO. IQM: the "
          "interquartile mean over runs × scenarios; intervals: 95 % stratified bootstrap (runs resampled within each "
          f"scenario, {agg['reps']} replications, percentile). The severity index is dimensionless in every scenario, "
          "so it aggregates unnormalised; ROP in m/h.", ""]
    head = ["controller", "runs"] + [f"IQM {lab}" + (f" ({u})" if u else "") for _, lab, _, u, _ in AGGREGATE_METRICS]
    md += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    order = sorted(agg["iqm"], key=lambda k: agg["iqm"][k].get("severity_index", [np.inf])[0])
    for k in order:
        v = agg["iqm"][k]
        name = f"**{k}**" if k in AGENTS else k
        md.append("| " + " | ".join([name, str(v["runs"])] + [fmt_cell(v[key], s) if key in v else "–"
                                                          for key, _, s, _, _ in AGGREGATE_METRICS]) + " |")
    poi = agg["probability_of_improvement"]
    if poi:
        base = list(next(iter(poi.values())))
        md += ["", "Probability of improvement: the probability that the agent's run has a lower steady severity than "
               "the tuned baseline's on a scenario drawn at random (Mann–Whitney U over the runs, averaged over "
               "scenarios) [95 % interval]. It compares severity only, not ROP (see the IQM table).", "",
               "| agent | " + " | ".join(f"P(lower than {b})" for b in base) + " |", "|" + "---|" * (len(base) + 1)]
        for a, row in poi.items():
            md.append(f"| **{a}** | " + " | ".join(f"{row[b][0]:.2f} [{row[b][1]:.2f}, {row[b][2]:.2f}]" for b in base)
                      + " |")
    if profile_png:
        md += ["", "Performance profiles: the share of runs × scenarios whose steady severity is at most τ (higher is "
               "better; the dotted line is the driller's rule, 0.1).", "", f"![performance profiles]({profile_png})"]
    return md + [""]


def write_leaderboard(evals: dict[str, dict[str, Any]], tunings: dict[str, dict[str, Any]], out: Path,
                      provenance: dict[str, Any] | None = None,
                      map_shares: dict[str, float] | None = None) -> dict[str, Path]:
    """Write ``leaderboard.md``, ``leaderboard.json`` and the per-scenario plots into ``out``;
    ``provenance`` (e.g. ``{"measured_at": commit, "command": ...}``) is recorded in both and said
    above the tables. The hardest episodes' plot of a scenario needs the traces of its evaluation
    (``hardest``, kept in the benchmark's cache but not in the committed per-episode metrics): without
    them an existing plot is kept as it is. A scenario in ``map_shares`` (its fixed-setting map's
    stick-slip share, measured before) keeps its map plot and that share: the map is not run again
    (it would run today's code, not the code that measured the results)."""
    from stickslip import scenarios
    from stickslip.env import make_config
    from stickslip.plotting import plot_stick_slip_maps
    from stickslip.vector import stick_slip_map

    out = Path(out)
    doc: dict[str, Any] = {"provenance": provenance or {}, "scenarios": {}}
    md = ["# stickslip benchmark suite: the leaderboard", "",
          "Every controller on the same held-out episodes of each scenario. Values: interquartile mean [95 % "
          "bootstrap interval, percentile; for agents a two-level bootstrap: training runs resampled, then episodes "
          "within each drawn run]. *Steady* metrics cover each "
          "episode from the start of the scenario's ranking window on (tuning and evaluation run on its ranking "
          "configuration, `stickslip.scenarios.ranking_config`); the others the whole episode. Ranking: the driller's "
          "rule first (the highest ROP among controllers with a steady severity ≤ 0.1 and no sticking, ROPs within "
          f"{ROP_TOLERANCE_M_H:g} m/h or {ROP_TOLERANCE_REL:.0%} counting as equal and then the lower severity first), "
          "then the severity, the stick time and the MSE; a controller that does not drill (ROP below 1 m/h) ranks "
          "last, and its MSE is n/a. ROP here is depth of cut × bit revolutions, so it ranks "
          "controllers only through their mean speed and WOB; it does not fall with vibration. Agents in bold.", ""]
    if provenance:
        md += [provenance_sentence(provenance), ""]
    sentences = []
    for name, ev in evals.items():
        rows = rows_of(ev)
        tun = tunings[name]
        sc = scenarios.scenario(name)
        pareto, hard, smap = out / f"{name}_pareto.png", out / f"{name}_hardest.png", out / f"{name}_map.png"
        cfg = make_config(ev["config"]) if "config" in ev else scenarios.config(name)  # what it ran on
        _pareto(name, rows, tun, pareto)
        if all("hardest" in c for c in ev["controllers"]):
            _hardest(name, ev, rows, hard)
        if map_shares is not None and name in map_shares and smap.exists():
            share = float(map_shares[name])
        else:
            m = stick_slip_map(cfg, 7, 7)
            plot_stick_slip_maps([m], smap)
            share = m.stick_slip_share
        sent = sentence(name, rows)
        sentences.append(sent)
        doc["scenarios"][name] = {
            "id": sc.id, "summary": sc.summary, "sensing": scenarios.sensing(sc.config),
            "stick_slip_frequency_hz": tun["stick_slip_frequency_hz"],
            "episodes": ev["episodes"], "episode_s": cfg.episode_s, "metrics_start_s": cfg.metrics_start_s,
            "rows": rows, "sentence": sent,
            "tuned": {f: {k: v for k, v in ch.items() if k != "candidates"} | {"grid_edges": grid_edges(ch)}
                      for f, ch in tun["families"].items()},
            "fixed_map_stick_slip_share": share,
        }
        md += [f"## {sc.id}", "", sc.summary, "", f"Sensing (every controller): {scenarios.sensing(sc.config)}.", "",
               f"Stick-slip frequency (measured, stiff drive): {tun['stick_slip_frequency_hz']:.3f} Hz; fixed settings "
               f"that stick-slip under the stiff drive: {share:.0%} of a 7×7 grid. "
               f"{ev['episodes']} held-out episodes per controller, each {cfg.episode_s:g} s with its steady metrics "
               f"from {cfg.metrics_start_s:g} s on.", "", table(rows), "", sent, "",
               "Tuned on the validation episodes (the driller's rule):", ""]
        md += [f"* {f}: {ch['label']}{'' if ch['met_rule'] else ' — no candidate met the rule: the lowest severity'}"
               + tuned_note(ch) for f, ch in tun["families"].items()]
        pics = f"![Pareto]({pareto.name})" + (f" ![hardest]({hard.name})" if hard.exists() else "")
        md += ["", pics, "", f"![map]({smap.name})", ""]
    agg = aggregates(evals)
    doc["aggregates"] = agg
    profile = out / "profiles.png"
    if agg["profile"]:
        _profile_plot(agg, profile)
    head = ["## In one sentence per scenario", ""] + [f"* {s}" for s in sentences] + [""]
    at = 6 if provenance else 4
    md[at:at] = head + aggregate_markdown(agg, profile.name if agg["profile"] else None)
    paths = {"markdown": out / "leaderboard.md", "json": out / "leaderboard.json"}
    atomic_write_text(paths["markdown"], "\n".join(md) + "\n")
    atomic_write_text(paths["json"], json.dumps(_safe(doc), indent=1))
    return paths


def return_rank_correlation(doc: dict[str, Any]) -> dict[str, Any]:
    """How well the episode return orders a scenario's controllers the way the leaderboard does:
    Spearman's ρ and Kendall's τ (scipy, with their p-values) between each row's leaderboard rank
    and the rank of its IQM ``episode_return`` (highest return first), over the rows of ``doc`` (an
    evaluation document whose controllers' metrics hold ``episode_return``). 1: the return orders
    them exactly as the leaderboard; 0: unrelated; −1: reversed."""
    from scipy.stats import kendalltau, spearmanr

    from stickslip.evaluation import iqm_of

    rows = rows_of(doc)
    by: dict[str, list[float]] = {c["name"]: [] for c in doc["controllers"]}
    for c in doc["controllers"]:
        by[c["name"]] += [-np.inf if v is None else v for v in c["metrics"]["episode_return"]]
    ret = [iqm_of(by[r["controller"]]) for r in rows]
    rank = [r["rank"] for r in rows]
    rho, p_rho = spearmanr(rank, [-x for x in ret])
    tau, p_tau = kendalltau(rank, [-x for x in ret])
    return {"controllers": [r["controller"] for r in rows], "rank": rank, "episode_return": ret,
            "spearman_rho": float(rho), "spearman_p": float(p_rho), "kendall_tau": float(tau), "kendall_p": float(p_tau)}


def tuned_note(choice: dict[str, Any]) -> str:
    """What the leaderboard says after a tuned family's choice: the gains at an edge of their grid, if any."""
    edges = grid_edges(choice)
    if not edges:
        return ""
    return " — at the edge of its grid (" + ", ".join(f"{k} {v:g}" for k, v in edges.items()) + ")"


def _hours(seconds: float) -> str:
    return f"{seconds / 3600:.2f} h" if seconds >= 3600 else f"{seconds / 60:.1f} min" if seconds >= 60 else f"{seconds:.1f} s"


def timing_clause(p: dict[str, Any]) -> str:
    """What the suite cost, from the provenance's measured ``wall`` and ``task_seconds``
    (:func:`stickslip.training.benchmark.timing`); empty when it records neither."""
    parts = []
    wall = p.get("wall")
    if wall and wall.get("calls"):
        n = len(wall["calls"])
        parts.append(f"wall time {_hours(float(wall['seconds']))}" + (f" over {n} calls (resumed)" if n > 1 else ""))
    ts = p.get("task_seconds") or {}
    train = [r for r in ts.get("train", []) if r.get("train_seconds")]
    if train:
        rates = [r["steps_per_s"] for r in train if r.get("steps_per_s")]
        parts.append(f"{len(train)} training runs, {_hours(sum(r['train_seconds'] for r in train))} of training in all"
                     + (f" at {min(rates):.0f}–{max(rates):.0f} steps/s" if rates else ""))
    for k, what in (("tune", "tuning"), ("evaluate", "evaluation")):
        sec = [v for v in (ts.get(k) or {}).values() if v]
        if sec:
            parts.append(f"{_hours(sum(sec))} of {what}")
    return ", ".join(parts)


def provenance_sentence(p: dict[str, Any], page: str = "this page") -> str:
    """Where the figures come from, in one sentence (``page``: what was written from the saved results)."""
    s = f"These figures were measured at commit `{p.get('measured_at', 'unknown')}`"
    if p.get("command"):
        s += f" by `{p['command']}`"
    if p.get("written_at"):
        s += f"; {page} was written from the saved results at commit `{p['written_at']}` (`{p.get('written_by', '')}`)"
    if p.get("machine"):
        m = p["machine"]
        s += f" on {m.get('cpu', '?')} ({m.get('logical_cpus', '?')} logical CPUs, the {m.get('simd', '?')} SIMD path)"
    if p.get("versions"):
        v = p["versions"]
        s += " with " + ", ".join(f"{k} {v[k]}" for k in ("stickslip", "numpy", "gymnasium", "stable-baselines3", "torch")
                                  if v.get(k))
    if p.get("fingerprint"):
        f = p["fingerprint"]
        s += (f" (source fingerprints: package `{(f.get('package') or '?')[:12]}`, core `{(f.get('core') or '?')[:12]}`"
              f"{', with uncommitted changes' if p.get('dirty') else ''}; `leaderboard.json` has them whole)")
    if not any(p.get(k) for k in ("versions", "fingerprint", "machine")):
        s += (". It records no versions, source fingerprints or machine: it was measured before the suite recorded "
              "them, by older code than today's")
    cost = timing_clause(p)
    if cost:
        s += f"; {cost} (measured)"
    fb = p.get("final_against_best")
    if fb and fb.get("recorded"):
        s += (f". Of its {fb['recorded']} training runs, {fb['final_worse_than_best']} ended with a final model worse than "
              f"their best validation checkpoint ({fb['final_collapsed']} by more than its spread over the validation "
              "episodes); every agent here is its best checkpoint")
    return s + ". Newer code may measure other numbers: run the suite again to measure it."


def readme_results(doc: dict[str, Any]) -> str:
    """The README's summary of a ``leaderboard.json`` document ``doc``: a provenance line, a table of
    each scenario's best tuned baseline and best agent (:func:`best_of` over its ranked rows, as the
    leaderboard's sentence chooses them) with their steady severity (IQM [95 % interval]) and ROP,
    and the leaderboard's sentence per scenario. ``docs/hooks.py`` puts it between the README's
    ``<!-- gen: suite-results -->`` lines."""
    out = [provenance_sentence(doc.get("provenance") or {}, page="the leaderboard"), "",
           "| scenario | best tuned baseline | its severity | ROP (m/h) | best agent | its severity | ROP (m/h) |",
           "|---|---|---|---|---|---|---|"]
    sentences = []
    for name, sc in doc["scenarios"].items():
        best, ag = best_of(sorted(sc["rows"], key=lambda r: r["rank"]))
        cells = [name, best["controller"], fmt_cell(best["severity_index"], 1), f"{best['mean_rop_m_s'][0] * 3600:.1f}"]
        cells += ([ag["controller"], fmt_cell(ag["severity_index"], 1), f"{ag['mean_rop_m_s'][0] * 3600:.1f}"]
                  if ag is not None else ["–", "–", "–"])
        out.append("| " + " | ".join(cells) + " |")
        sentences.append(f"* {sc['sentence']}")
    return "\n".join(out + [""] + sentences)


def load_results(folder: Path) -> tuple[dict[str, dict[str, Any]], dict[str, dict[str, Any]]]:
    """(evaluations, tunings) by scenario from a folder of saved results: the benchmark's ``--out``
    (``<Scenario>/results.json`` and ``tuning.json``) or the committed copy
    (``<Scenario>_episodes.json`` and ``<Scenario>_tuning.json``), in the suite's order."""
    from stickslip import scenarios

    folder = Path(folder)
    evals, tunings = {}, {}
    for name in scenarios.SCENARIOS:
        for ev, tu in ((folder / name / "results.json", folder / name / "tuning.json"),
                       (folder / f"{name}_episodes.json", folder / f"{name}_tuning.json")):
            if ev.is_file() and tu.is_file():
                evals[name], tunings[name] = json.loads(ev.read_text()), json.loads(tu.read_text())
                break
    if not evals:
        raise FileNotFoundError(f"{folder} holds no saved results (<Scenario>/results.json or <Scenario>_episodes.json)")
    return evals, tunings


#: The files of a suite's ``--out`` that make its published leaderboard (besides the per-scenario plots).
PUBLISHED = ("leaderboard.md", "leaderboard.json", "profiles.png")
#: A scenario's plots that :func:`write_leaderboard` writes and the published leaderboard shows.
PLOTS = ("pareto", "hardest", "map")


def publish(results: Path, docs: Path) -> list[Path]:
    """Copy a finished suite (the benchmark's ``--out`` folder ``results``, with its
    ``leaderboard.json``) into the documentation folder ``docs`` (``docs/benchmark``): the
    leaderboard and its plots as they are, and into ``docs/suite/`` each scenario's evaluation
    without its traces (``<Scenario>_episodes.json``: the per-episode metrics that ``--verify``
    and the model cards read) and its tuning (``<Scenario>_tuning.json``). Nothing is recomputed.
    Returns the files written. FileNotFoundError if ``results`` holds no leaderboard or a scenario
    of it has no saved evaluation."""
    results, docs = Path(results), Path(docs)
    lb = results / "leaderboard.json"
    if not lb.is_file():
        raise FileNotFoundError(f"{results} holds no leaderboard.json: the suite has not finished there")
    names = list(json.loads(lb.read_text())["scenarios"])
    written = []
    suite = out_dir(docs / "suite")
    for n in names:
        ev, tu = results / n / "results.json", results / n / "tuning.json"
        if not (ev.is_file() and tu.is_file()):
            raise FileNotFoundError(f"{results}/{n} has no results.json and tuning.json: not the suite that wrote the leaderboard")
        doc = json.loads(ev.read_text())
        doc["controllers"] = [{k: v for k, v in c.items() if k not in ("trace", "hardest")} for c in doc["controllers"]]
        for path, text in ((suite / f"{n}_episodes.json", json.dumps(doc)), (suite / f"{n}_tuning.json", tu.read_text())):
            atomic_write_text(path, text)
            written.append(path)
    for f in [*PUBLISHED, *(f"{n}_{k}.png" for n in names for k in PLOTS)]:
        if (results / f).is_file():
            from stickslip._files import atomic_write_bytes

            atomic_write_bytes(docs / f, (results / f).read_bytes())
            written.append(docs / f)
    return written


def main(argv: list[str] | None = None) -> int:
    """``python -m stickslip.training.report``: rewrite the leaderboard from saved results, without running anything."""
    import argparse
    import subprocess

    ap = argparse.ArgumentParser(prog="python -m stickslip.training.report", description=main.__doc__)
    ap.add_argument("--results", type=Path, default=Path("docs/benchmark/suite"),
                    help="the saved results: the benchmark's --out, or docs/benchmark/suite (the committed copy)")
    ap.add_argument("--out", type=Path, default=Path("docs/benchmark"))
    ap.add_argument("--measured-at", default=None,
                    help="the commit that measured the results (default: the provenance of the results' leaderboard.json, else of --out's)")
    ap.add_argument("--command", default=None, help="the command that measured them (default: as --measured-at)")
    ap.add_argument("--publish", type=Path, default=None, metavar="SUITE",
                    help="copy the finished suite in SUITE (the benchmark's --out) into --out as it is: its leaderboard, "
                         "plots and per-episode metrics (--out/suite); nothing is recomputed")
    a = ap.parse_args(argv)
    if a.publish is not None:
        try:
            files = publish(a.publish, a.out)
        except FileNotFoundError as e:
            ap.error(str(e))
        print(f"published {a.publish} into {a.out}: {len(files)} files")
        return 0
    try:
        evals, tunings = load_results(a.results)
    except FileNotFoundError as e:
        ap.error(str(e))
    old: dict[str, Any] = {}
    shares: dict[str, float] = {}
    # the provenance and maps of the measurement: the results' own leaderboard (a suite's --out), else the one in --out
    src = next((f for f in (a.results / "leaderboard.json", a.out / "leaderboard.json") if f.is_file()), None)
    if src is not None:
        before = json.loads(src.read_text())
        old = before.get("provenance") or {}
        # the maps were measured with the results: kept, not run again with today's code
        shares = {n: sc["fixed_map_stick_slip_share"] for n, sc in before.get("scenarios", {}).items()
                  if sc.get("fixed_map_stick_slip_share") is not None}
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=False,
                            cwd=Path(__file__).parent).stdout.strip()
    # what the measurement recorded (versions, fingerprints, machine, ...) is kept; the rewrite is said beside it
    prov = {**old, "measured_at": a.measured_at or old.get("measured_at", "unknown"),
            "command": a.command if a.command is not None else old.get("command", ""),
            "written_at": commit or "unknown", "written_by": "python -m stickslip.training.report"}
    out_dir(a.out)
    paths = write_leaderboard(evals, tunings, a.out, provenance=prov, map_shares=shares)
    print(f"wrote {paths['markdown']} and {paths['json']}")
    return 0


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


if __name__ == "__main__":
    raise SystemExit(main())
