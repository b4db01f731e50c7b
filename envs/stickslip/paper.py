"""Reproduce Qiu, Yang & Butt (2016): ``python -m stickslip.paper --out DIR``.

Writes Figs. 3-9 as PNG files and ``summary.json`` with the key figures:
whether stick-slip occurs at 10 and 35 rad/s, the stick-slip period, stick and
slip durations, the maximum bit speed, the deterministic switching times
nearest the paper's 184.2 s (leaving stick) and 186.7 s (entering stick), and
the Monte Carlo distributions of the switching times and displacements (mean,
σ, skewness, excess kurtosis, normality-test p-value). Both stick laws are run;
the figures show the paper's law with the Karnopp law beside it.

The Monte Carlo switching points are those of one stick-slip cycle, numbered
from the start of the run in every sample (:func:`stickslip.metrics.cycle_table`),
the number being the one whose ensemble-median leaving time is nearest 184.2 s;
``summary.json["event_rule"]`` states the rule, and the Karnopp statistics are
also given under alternative rules (first break-away; a shorter confirmation).
The paper law's stick indicator uses a band of ``PAPER_LAW_STICK_BAND_RAD_S``
(1.5 rad/s), not the paper's e = 0.1 rad/s, which the law's own chatter defeats;
``summary.json["paper_stick_band_sweep"]`` holds the measurements behind it.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import textwrap
import time
from pathlib import Path
from typing import Any, TypedDict

import numpy as np

from . import metrics
from ._files import atomic_write_text, out_dir, save_figure
from .model import (
    MonteCarloResult,
    Params,
    PdfGrid,
    Trajectory,
    monte_carlo,
    natural_frequencies,
    simulate,
    stability_limit,
)

PAPER_LEAVE_S = 184.2
PAPER_ENTER_S = 186.7
LAWS = ("paper", "karnopp")
SPEEDS = (10.0, 35.0)

#: Confirmation time of a stick or slip phase (events), s; for the paper law also
#: the averaging window of its stick indicator.
MIN_PHASE_S = 0.05
#: Band of the paper law's stick indicator (|mean u| over MIN_PHASE_S), rad/s: the
#: smallest of the swept bands (0.1-2 rad/s) at which no stick phase of 2000 samples
#: x 200 s is split by the law's chatter, with a margin (1.4 rad/s is the first clean
#: one, 1.3 rad/s splits about 1 % of them). The paper's e = 0.1 rad/s finds a stick in
#: only a third of the cycles, for about 0.08 s each.
PAPER_LAW_STICK_BAND_RAD_S = 1.5
#: Bands of the sweep written to summary.json, rad/s.
SWEEP_BANDS_RAD_S = (0.1, 0.5, 1.0, 1.3, 1.5, 2.0)
SWEEP_SAMPLES = 200
#: The alternative confirmation time under which the Karnopp switching points are also reported, s.
ALT_MIN_PHASE_S = 0.02


def event_rule(law: str, min_phase_s: float = MIN_PHASE_S, dt_s: float = Params().dt_s) -> str:
    """The stick indicator and switching-point rule of ``law``, in words."""
    if law == "paper":
        ind = (
            f"stick indicator: |mean u| over the last {min_phase_s:g} s at most "
            f"{PAPER_LAW_STICK_BAND_RAD_S:g} rad/s (the paper's e = 0.1 rad/s is defeated by the law's chatter)"
        )
    else:
        ind = "stick indicator: the Karnopp law's own hold decision (u = 0 exactly)"
    return f"{ind}; phases confirmed after {min_phase_s:g} s ({round(min_phase_s / dt_s)} steps of {dt_s * 1e3:g} ms) and dated at their first step"


def short_rule(law: str, cycle: int, min_phase_s: float = MIN_PHASE_S) -> str:
    """One line for figure titles."""
    ind = f"stick: |mean u| ≤ {PAPER_LAW_STICK_BAND_RAD_S:g} rad/s over {min_phase_s:g} s" if law == "paper" else "stick: Karnopp hold"
    return (
        f"cycle {cycle} counted from the start (the one with ensemble-median leave nearest {PAPER_LEAVE_S} s); "
        f"{ind}; phases confirmed after {min_phase_s:g} s, dated at their first step; leave = final break-away"
    )


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _window(tr: Trajectory, t0: float, t1: float) -> np.ndarray:
    return (tr.t_s >= t0) & (tr.t_s <= t1)


def deterministic_summary(tr: Trajectory, tail_s: float = 50.0) -> dict[str, Any]:
    """Key figures of a noise-free path over its last ``tail_s`` seconds."""
    t_end = float(tr.t_s[-1])
    t0 = t_end - tail_s
    cyc = metrics.cycle_statistics(tr.events, t0, t_end)
    w = _window(tr, t0, t_end)
    u = tr.bit_relative_velocity_rad_s[w]
    leave_t, leave_q = metrics.nearest_event(tr.events, PAPER_LEAVE_S, entering=False)
    enter_t, enter_q = metrics.nearest_event(tr.events, PAPER_ENTER_S, entering=True)
    ssi = metrics.severity(u)
    return {
        "stick_slip": bool(cyc.n_cycles >= 1),
        "n_cycles_in_window": cyc.n_cycles,
        "period_s": cyc.period_s,
        "stick_s": cyc.stick_s,
        "slip_s": cyc.slip_s,
        "max_bit_speed_rad_s": float(u.max()),
        "min_bit_speed_rad_s": float(u.min()),
        "stick_fraction": metrics.stick_fraction(tr.stuck[w]),
        "severity_half_range_over_mean": ssi[0],
        "severity_range_over_mean": ssi[1],
        "leave_stick_nearest_184.2_s": leave_t,
        "leave_stick_displacement_rad": leave_q,
        "enter_stick_nearest_186.7_s": enter_t,
        "enter_stick_displacement_rad": enter_q,
        "window_s": [t0, t_end],
    }


def _dist(x: np.ndarray) -> dict[str, Any]:
    try:
        return dataclasses.asdict(metrics.distribution(x))
    except ValueError as e:
        return {"error": str(e)}


def _fig_det(trs: dict[str, Trajectory], omega: float, path: Path, window_s: float = 25.0) -> None:
    plt = _plt()
    fig, ax = plt.subplots(len(trs), 2, figsize=(12, 4.2 * len(trs)), squeeze=False)
    for r, (law, tr) in enumerate(trs.items()):
        t_end = float(tr.t_s[-1])
        w = _window(tr, t_end - window_s, t_end)
        t, q, u = tr.t_s[w], tr.bit_displacement_rad[w], tr.bit_relative_velocity_rad_s[w]
        ax[r, 0].plot(t, u, lw=0.8)
        ax[r, 0].set_xlabel("Time (s)")
        ax[r, 0].set_ylabel("Relative velocity of the bit (rad/s)")
        ax[r, 0].set_title(f"ω = {omega:g} rad/s, {law} stick law: time history")
        ax[r, 1].plot(q, u, lw=0.6)
        ax[r, 1].set_xlabel("Displacement of the bit (rad)")
        ax[r, 1].set_ylabel("Relative velocity of the bit (rad/s)")
        ax[r, 1].set_title("phase plane")
        e = tr.events
        m = (e.time_s >= t_end - window_s)
        for ent, mk, lab in ((False, "o", "leaving stick"), (True, "s", "entering stick")):
            mm = m & (e.entering == ent)
            if np.any(mm):
                ax[r, 0].plot(e.time_s[mm], np.zeros(mm.sum()), mk, ms=5, mfc="none", label=lab)
                ax[r, 1].plot(e.displacement_rad[mm], np.zeros(mm.sum()), mk, ms=5, mfc="none", label=lab)
        if np.any(m):
            ax[r, 0].legend(loc="upper right", fontsize=8)
        for a in ax[r]:
            a.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def _fig_mean(mc: MonteCarloResult, omega: float, law: str, path: Path, window_s: float = 25.0) -> None:
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.2))
    t_end = float(mc.t_s[-1])
    w = mc.t_s >= t_end - window_s
    t, mu, sd = mc.t_s[w], mc.mean_relative_velocity_rad_s[w], mc.std_relative_velocity_rad_s[w]
    ax[0].fill_between(t, mu - sd, mu + sd, alpha=0.3, label="± 1 σ")
    ax[0].plot(t, mu, lw=0.9, label="mean")
    ax[0].set_xlabel("Time (s)")
    ax[0].set_ylabel("Mean relative velocity of the bit (rad/s)")
    ax[0].set_title(f"Mean response, ω = {omega:g} rad/s, {law} law, {mc.n_samples} samples")
    ax[0].legend(fontsize=8)
    ax[1].plot(mc.mean_displacement_rad[w], mu, lw=0.8)
    ax[1].set_xlabel("Mean displacement of the bit (rad)")
    ax[1].set_ylabel("Mean relative velocity of the bit (rad/s)")
    ax[1].set_title("phase plane of the mean")
    for a in ax:
        a.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def _fig_all_samples(mc: MonteCarloResult, det: Trajectory, law: str, path: Path) -> None:
    plt = _plt()
    from matplotlib.collections import LineCollection

    fig, ax = plt.subplots(figsize=(8, 5.5))
    q, u = mc.path_displacement_rad, mc.path_relative_velocity_rad_s
    segs = np.stack([q, u], axis=-1)
    ax.add_collection(LineCollection(list(segs), linewidths=0.3, alpha=0.08, colors="tab:blue"))
    w = (det.t_s >= mc.path_t_s[0]) & (det.t_s <= mc.path_t_s[-1])
    ax.plot(det.bit_displacement_rad[w], det.bit_relative_velocity_rad_s[w], "k", lw=1.2, label="deterministic")
    ax.autoscale()
    ax.set_xlabel("Displacement of the bit for all MC samples (rad)")
    ax.set_ylabel("Relative velocity of the bit for all MC samples (rad/s)")
    ax.set_title(
        f"All {mc.n_samples} samples, t = {mc.path_t_s[0]:.1f}–{mc.path_t_s[-1]:.1f} s ({law} law, ω = 10 rad/s)"
    )
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def _fig_density(mc: MonteCarloResult, det: Trajectory, law: str, path: Path) -> None:
    plt = _plt()
    from matplotlib.colors import LogNorm

    g = mc.pdf_grid
    assert g is not None and mc.pdf_slip is not None and mc.pdf_stick is not None
    fig, (a, b) = plt.subplots(2, 1, figsize=(10, 9), gridspec_kw={"height_ratios": [2, 1]})
    qe, ue = g.q_edges_rad, g.u_edges_rad_s
    qc, uc = 0.5 * (qe[1:] + qe[:-1]), 0.5 * (ue[1:] + ue[:-1])
    w = (det.t_s >= mc.snapshot_t_s[0] - 2.0) & (det.t_s <= mc.snapshot_t_s[-1] + 2.0)
    a.plot(det.bit_displacement_rad[w], det.bit_relative_velocity_rad_s[w], color="0.8", lw=0.8,
           label="deterministic path")
    pos = mc.pdf_slip[mc.pdf_slip > 0]
    norm = LogNorm(vmin=pos.min(), vmax=pos.max()) if pos.size else None
    im = None
    for i, t in enumerate(mc.snapshot_t_s):
        d = mc.pdf_slip[i]
        if d.sum() == 0:
            continue
        im = a.pcolormesh(qe, ue, np.ma.masked_equal(d.T, 0.0), norm=norm, cmap="viridis", shading="flat")
        wq, wu = d.sum(axis=1), d.sum(axis=0)
        a.annotate(f"{t:.2f} s", (float(qc @ wq / wq.sum()), float(uc @ wu / wu.sum())),
                   xytext=(8, 8), textcoords="offset points", fontsize=8)
    if im is not None:
        fig.colorbar(im, ax=a, label="slip density, eq. 14 (1/(rad·rad/s))")
    a.set_xlabel("Bit displacement (rad)")
    a.set_ylabel("Bit relative speed (rad/s)")
    a.set_title(f"Probability density evolution in stick-slip ({law} law, ω = 10 rad/s, {mc.n_samples} samples)")
    a.legend(fontsize=8, loc="upper left")
    for i, t in enumerate(mc.snapshot_t_s):
        share = float(mc.snapshot_stuck[i].mean())
        if share > 0:
            b.plot(qc, mc.pdf_stick[i], lw=1.2, label=f"t = {t:.2f} s (stuck share {share:.2f})")
    b.set_xlim(qe[0], qe[-1])
    b.set_xlabel("Bit displacement (rad)")
    b.set_ylabel("stick density, eq. 15 (1/rad)")
    b.set_title("Samples in the stick phase (u = 0)")
    if b.lines:
        b.legend(fontsize=7)
    for ax in (a, b):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def _fig_switching(
    sw: dict[str, np.ndarray], det_sw: dict[str, float], law: str, n: int, cycle: int, path: Path
) -> None:
    plt = _plt()
    from scipy import stats

    fig, axs = plt.subplots(2, 2, figsize=(12, 8.4))
    items = [
        ("leave_time_s", "Time of leaving stick, final break-away (s)"),
        ("enter_time_s", "Time of entering stick (s)"),
        ("leave_displacement_rad", "Bit displacement when leaving stick (rad)"),
        ("enter_displacement_rad", "Bit displacement when entering stick (rad)"),
    ]
    for a, (key, label) in zip(axs.ravel(), items):
        x = sw[key][np.isfinite(sw[key])]
        if x.size < 8:
            a.text(0.5, 0.5, "too few events", ha="center", transform=a.transAxes)
            continue
        mu, sd = x.mean(), x.std(ddof=1)
        bins = np.histogram_bin_edges(x, bins=40)
        a.hist(x, bins=bins, density=True, alpha=0.6, label="Monte Carlo")
        first = "first_" + key if key.startswith("leave") else None
        if first is not None and first in sw:
            xf = sw[first][np.isfinite(sw[first])]
            if xf.size and not np.array_equal(xf, x):
                a.hist(xf, bins=bins, density=True, histtype="step", color="C2", lw=1,
                       label="first break-away instead")
        xs = np.linspace(x.min(), x.max(), 300)
        if sd > 0:
            a.plot(xs, stats.norm.pdf(xs, mu, sd), "k--", lw=1, label="normal, same μ and σ")
            a.plot(xs, stats.gaussian_kde(x)(xs), "C1", lw=1.2, label="kernel density")
        dv = det_sw.get(key, float("nan"))
        if np.isfinite(dv):
            a.axvline(dv, color="r", lw=1, label=f"deterministic run, same cycle ({dv:.3f})")
        a.set_xlabel(label)
        a.set_ylabel("Probability density")
        p = stats.normaltest(x).pvalue
        a.set_title(
            f"μ = {mu:.3f}, σ = {sd:.3f}, skew = {stats.skew(x):.2f}, normality p = {p:.2g} ({x.size}/{n} samples)",
            fontsize=9,
        )
        a.legend(fontsize=7)
        a.grid(alpha=0.3)
    fig.suptitle(
        f"Switching points of stick-slip cycle {cycle} ({law} law, ω = 10 rad/s)\n"
        + textwrap.fill("Rule: " + short_rule(law, cycle), 140),
        fontsize=9,
    )
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


class _EventRule(TypedDict):
    """The event-rule keywords of :func:`~stickslip.model.simulate` and :func:`~stickslip.model.monte_carlo`."""

    min_phase_s: float
    paper_stick_band_rad_s: float


def _kw(min_phase_s: float = MIN_PHASE_S) -> _EventRule:
    return {"min_phase_s": min_phase_s, "paper_stick_band_rad_s": PAPER_LAW_STICK_BAND_RAD_S}


def _det_cycle(tr: Trajectory, table: metrics.CycleTable, cycle: int, duration_s: float) -> dict[str, float]:
    """The deterministic run's switching points of the same cycle number (same main-slip threshold)."""
    dt = metrics.cycle_table(tr.events, 1, min_main_slip_s=table.min_main_slip_s, t_end_s=duration_s)
    if cycle >= dt.n_cycles:
        return {}
    return {k: float(v[0]) for k, v in metrics.cycle_switching_times(dt, cycle).items()}


def _switching_stats(sw: dict[str, np.ndarray]) -> dict[str, Any]:
    return {
        "leave_stick_time_s": _dist(sw["leave_time_s"]),
        "enter_stick_time_s": _dist(sw["enter_time_s"]),
        "leave_stick_displacement_rad": _dist(sw["leave_displacement_rad"]),
        "enter_stick_displacement_rad": _dist(sw["enter_displacement_rad"]),
        "slip_duration_s": _dist(sw["enter_time_s"] - sw["leave_time_s"]),
        "first_break_away_time_s": _dist(sw["first_leave_time_s"]),
        "share_with_micro_slips": float(np.mean(sw["n_micro_slips"][np.isfinite(sw["n_micro_slips"])] > 0)),
    }


def band_sweep(base: Params, n_samples: int, seed: int, duration_s: float) -> list[dict[str, Any]]:
    """The paper law's stick indicator at the bands of ``SWEEP_BANDS_RAD_S`` (rad/s):
    deterministic cycle figures and, over ``n_samples`` samples, the share of stick
    phases the chatter splits (confirmed slips shorter than 1 s, stick phases shorter
    than 0.5 s; a real slip lasts about 2.7 s and a stick about 1 s)."""
    rows = []
    tail0 = duration_s - 50.0
    for band in SWEEP_BANDS_RAD_S:
        kw: _EventRule = {"min_phase_s": MIN_PHASE_S, "paper_stick_band_rad_s": band}
        tr = simulate(base.with_bit(noise_intensity=0.0, stick_law="paper"), record_every=1000, **kw)
        c = metrics.cycle_statistics(tr.events, tail0, duration_s)
        mc = monte_carlo(base.with_bit(stick_law="paper"), n_samples=n_samples, seed=seed, record_every=1000, **kw)
        e = mc.events
        o = np.lexsort((e.time_s, e.sample))
        s, ent, t = e.sample[o], e.entering[o], e.time_s[o]
        same = s[1:] == s[:-1]
        d = np.diff(t)
        sticks, slips = d[same & ent[:-1]], d[same & ~ent[:-1]]
        cyc = metrics.all_cycles(e, tail0, duration_s)
        rows.append({
            "band_rad_s": band,
            "deterministic_cycles_last_50_s": c.n_cycles,
            "deterministic_stick_s": c.stick_s,
            "deterministic_slip_s": c.slip_s,
            "mc_samples": n_samples,
            "mc_stick_phases": int(sticks.size),
            "mc_share_stick_phases_under_0.5_s": float(np.mean(sticks < 0.5)) if sticks.size else None,
            "mc_share_slip_phases_under_1_s": float(np.mean(slips < 1.0)) if slips.size else None,
            "mc_cycles_per_sample_last_50_s": float(len(cyc["stick_s"]) / n_samples),
            "mc_stick_s_last_50_s": _dist(cyc["stick_s"]),
            "mc_slip_s_last_50_s": _dist(cyc["slip_s"]),
        })
    return rows


def reproduce(out: Path, n_samples: int = 2000, duration_s: float = 200.0, seed: int = 2016) -> dict[str, Any]:
    """Run everything and write the figures and ``summary.json`` into ``out``."""
    out = out_dir(out)
    t_start = time.perf_counter()
    base = Params(duration_s=duration_s)
    summary: dict[str, Any] = {
        "paper": "Qiu, Yang & Butt, Shock and Vibration 2016",
        "paper_reported": {"leave_stick_s": PAPER_LEAVE_S, "enter_stick_s": PAPER_ENTER_S, "slip_s": 2.5},
        "parameters": dataclasses.asdict(base),
        "natural_frequencies_rad_s": natural_frequencies(base.string).omega_rad_s[:5].tolist(),
        "stability_limit_s": stability_limit(base),
        "monte_carlo": {"n_samples": n_samples, "seed": seed},
        "event_rule": {
            "switching_points": metrics.SWITCHING_RULE,
            "reference_time_s": PAPER_LEAVE_S,
            "min_phase_s": MIN_PHASE_S,
            "confirmation_steps": round(MIN_PHASE_S / base.dt_s),
            "dated_at": "the first step of the confirmed phase",
            "paper_stick_band_rad_s": PAPER_LAW_STICK_BAND_RAD_S,
            "paper_stick_band_reason": (
                "the paper's e = 0.1 rad/s, applied to the paper law's chattering u, finds a stick phase in about a "
                "third of the cycles and for about 0.08 s each; bands up to 1.3 rad/s split stick phases; 1.5 rad/s "
                "is clean with a margin (see paper_stick_band_sweep). Stick durations grow with the band (the "
                "indicator cuts the deceleration and acceleration ramps of u), about 0.12 s per rad/s."
            ),
            "per_law": {law: event_rule(law, dt_s=base.dt_s) for law in LAWS},
            "superseded": (
                "until issue 9: the leave event nearest the deterministic run's own leave time within half a period "
                "(it cut the paper law's ensemble and pulled samples from the next cycle)"
            ),
        },
        "deterministic": {},
        "random": {},
    }

    _say("Deterministic runs (S = 0) at 10 and 35 rad/s, both stick laws ...")
    det: dict[str, dict[float, Trajectory]] = {law: {} for law in LAWS}
    for law in LAWS:
        summary["deterministic"][law] = {}
        for w in SPEEDS:
            p = dataclasses.replace(base, rock_speed_rad_s=w).with_bit(noise_intensity=0.0, stick_law=law)
            det[law][w] = simulate(p, record_every=1, **_kw())
            summary["deterministic"][law][f"{w:g}_rad_s"] = deterministic_summary(det[law][w])
    _fig_det({law: det[law][10.0] for law in LAWS}, 10.0, out / "fig3_stick_slip_10rad_s.png")
    _fig_det({law: det[law][35.0] for law in LAWS}, 35.0, out / "fig4_no_stick_slip_35rad_s.png", window_s=1.0)

    for law in LAWS:
        tr = det[law][10.0]
        _say(f"Monte Carlo, {law} law: {n_samples} samples x {duration_s:g} s at 35 and 10 rad/s ...")
        p35 = dataclasses.replace(base, rock_speed_rad_s=35.0).with_bit(stick_law=law)
        mc35 = monte_carlo(p35, n_samples=n_samples, seed=seed, record_every=1, progress=True, **_kw())
        tail = mc35.t_s >= duration_s - 50.0
        rand: dict[str, Any] = {
            "35_rad_s": {
                "stick_slip": bool(mc35.stuck_fraction[tail].max() > 0.0),
                "max_stuck_fraction_last_50_s": float(mc35.stuck_fraction[tail].max()),
                "min_mean_bit_speed_rad_s": float(mc35.mean_relative_velocity_rad_s[tail].min()),
                "max_std_bit_speed_rad_s": float(mc35.std_relative_velocity_rad_s[tail].max()),
            }
        }
        _fig_mean(mc35, 35.0, law, out / f"fig5_mean_35rad_s_{law}.png", window_s=1.0)

        # A pilot of the first samples (the same paths as in the full run) places the
        # windows of Figs. 7-8 on the ensemble's cycle rather than on the deterministic path.
        p10 = base.with_bit(stick_law=law)
        n_pilot = min(n_samples, 400)
        pilot = monte_carlo(p10, n_samples=n_pilot, seed=seed, record_every=1000, **_kw())
        ptab = metrics.cycle_table(pilot.events, n_pilot, t_end_s=duration_s)
        pk = metrics.pick_cycle(ptab, PAPER_LEAVE_S)
        psw = metrics.cycle_switching_times(ptab, pk)
        t_leave = float(np.nanmedian(psw["leave_time_s"]))
        t_enter = float(np.nanmedian(psw["enter_time_s"]))
        if not np.isfinite(t_enter):
            t_enter = t_leave + 2.5
        last50 = tr.t_s >= duration_s - 50.0
        qmin, qmax = tr.bit_displacement_rad[last50].min(), tr.bit_displacement_rad[last50].max()
        umax = tr.bit_relative_velocity_rad_s[last50].max()
        pad = 0.15 * (qmax - qmin)
        grid = PdfGrid(qmin - pad, qmax + pad, 90, -1.0, umax * 1.25 + 1.0, 90)
        snaps = np.round(np.linspace(t_leave - 0.6, t_enter + 0.6, 10), 3)
        mc10 = monte_carlo(
            p10,
            n_samples=n_samples,
            seed=seed,
            snapshot_times_s=list(snaps),
            pdf_grid=grid,
            path_window_s=(t_leave, t_enter),
            progress=True,
            **_kw(),
        )
        _fig_mean(mc10, 10.0, law, out / f"fig6_mean_10rad_s_{law}.png")
        _fig_all_samples(mc10, tr, law, out / f"fig7_all_samples_phase_plane_{law}.png")
        _fig_density(mc10, tr, law, out / f"fig8_density_evolution_{law}.png")

        table = metrics.cycle_table(mc10.events, n_samples, t_end_s=duration_s)
        k = metrics.pick_cycle(table, PAPER_LEAVE_S)
        sw = metrics.cycle_switching_times(table, k)
        det_sw = _det_cycle(tr, table, k, duration_s)
        _fig_switching(sw, det_sw, law, n_samples, k, out / f"fig9_switching_pdfs_{law}.png")
        tail10 = mc10.t_s >= duration_s - 50.0
        lv = sw["leave_time_s"][np.isfinite(sw["leave_time_s"])]
        rand["10_rad_s"] = {
            "stick_slip": bool(mc10.stuck_fraction[tail10].max() > 0.5),
            "mean_stuck_fraction_last_50_s": float(mc10.stuck_fraction[tail10].mean()),
            "min_mean_bit_speed_rad_s": float(mc10.mean_relative_velocity_rad_s[tail10].min()),
            "max_std_bit_speed_rad_s": float(mc10.std_relative_velocity_rad_s[tail10].max()),
            "cycle": k,
            "min_main_slip_s": table.min_main_slip_s,
            "ensemble_median_leave_s": float(np.median(lv)) if lv.size else None,
            "figs_7_8_window_s": [t_leave, t_enter],
            "deterministic_same_cycle": det_sw,
            **_switching_stats(sw),
        }
        if law == "karnopp":
            alt: dict[str, Any] = {
                f"first_break_away_min_phase_{MIN_PHASE_S:g}_s": {
                    "leave_stick_time_s": _dist(sw["first_leave_time_s"]),
                    "leave_stick_displacement_rad": _dist(sw["first_leave_displacement_rad"]),
                }
            }
            mc_alt = monte_carlo(p10, n_samples=n_samples, seed=seed, record_every=1000, **_kw(ALT_MIN_PHASE_S))
            t_alt = metrics.cycle_table(mc_alt.events, n_samples, t_end_s=duration_s)
            k_alt = metrics.pick_cycle(t_alt, PAPER_LEAVE_S)
            s_alt = metrics.cycle_switching_times(t_alt, k_alt)
            alt[f"final_break_away_min_phase_{ALT_MIN_PHASE_S:g}_s"] = {
                "cycle": k_alt, **{kk: v for kk, v in _switching_stats(s_alt).items() if kk != "first_break_away_time_s"}
            }
            alt[f"first_break_away_min_phase_{ALT_MIN_PHASE_S:g}_s"] = {
                "leave_stick_time_s": _dist(s_alt["first_leave_time_s"]),
            }
            rand["10_rad_s"]["alternative_rules"] = alt
        cyc = metrics.all_cycles(mc10.events, duration_s - 50.0, duration_s)
        rand["10_rad_s"]["all_cycles_last_50_s"] = {
            "n_cycles": int(len(cyc["stick_s"])),
            "stick_s": _dist(cyc["stick_s"]),
            "slip_s": _dist(cyc["slip_s"]),
            "period_s": _dist(cyc["period_s"]),
        }
        summary["random"][law] = rand
        summary["event_rule"].setdefault("cycle_picked", {})[law] = k
        summary["event_rule"].setdefault("min_main_slip_s", {})[law] = table.min_main_slip_s

    _say(f"Paper-law stick band sweep ({min(n_samples, SWEEP_SAMPLES)} samples per band) ...")
    summary["paper_stick_band_sweep"] = band_sweep(base, min(n_samples, SWEEP_SAMPLES), seed, duration_s)
    summary["elapsed_s"] = time.perf_counter() - t_start
    atomic_write_text(out / "summary.json", json.dumps(_json_safe(summary), indent=2, allow_nan=False))
    return summary


def _json_safe(x: Any) -> Any:
    """NaN and infinities become null (strict JSON)."""
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(x) if np.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m stickslip.paper", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True, help="output folder for the PNG files and summary.json")
    ap.add_argument("--samples", type=int, default=2000, help="Monte Carlo samples (default 2000)")
    ap.add_argument("--duration", type=float, default=200.0, help="simulated time, s (default 200)")
    ap.add_argument("--seed", type=int, default=2016, help="Monte Carlo seed (default 2016)")
    a = ap.parse_args(argv)
    if a.samples < 8:
        ap.error(f"--samples = {a.samples} is invalid: must be at least 8")
    if a.duration < 190.0:
        ap.error(f"--duration = {a.duration} is invalid: must be at least 190 s (the switching points are near 184-187 s)")
    try:
        out_dir(a.out)  # before the runs: an unusable --out fails at once
        s = reproduce(a.out, a.samples, a.duration, a.seed)
    except OSError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for law in LAWS:
        for w in ("10_rad_s", "35_rad_s"):
            d = s["deterministic"][law][w]
            print(
                f"{law:8s} {w:9s} stick-slip={d['stick_slip']!s:5s} period={d['period_s']:.3f} s "
                f"stick={d['stick_s']:.3f} s slip={d['slip_s']:.3f} s max bit speed={d['max_bit_speed_rad_s']:.2f} rad/s "
                f"leave={d['leave_stick_nearest_184.2_s']:.3f} s enter={d['enter_stick_nearest_186.7_s']:.3f} s"
            )
        r = s["random"][law]["10_rad_s"]
        print(f"{law:8s} MC switching points of cycle {r['cycle']}: {short_rule(law, r['cycle'])}")
        for k in ("leave_stick_time_s", "enter_stick_time_s"):
            v = r[k]
            if "mean" in v:
                print(
                    f"{law:8s} MC {k}: mean={v['mean']:.3f} σ={v['std']:.3f} skew={v['skewness']:.3f} "
                    f"ex.kurtosis={v['excess_kurtosis']:.3f} normality p={v['normality_p_value']:.3g}"
                )
    alt = s["random"]["karnopp"]["10_rad_s"].get("alternative_rules", {})
    for name, v in alt.items():
        lv = v["leave_stick_time_s"]
        if "mean" in lv:
            print(f"karnopp  MC leave_stick_time_s under {name}: mean={lv['mean']:.3f} σ={lv['std']:.4f} "
                  f"skew={lv['skewness']:.3f} ex.kurtosis={lv['excess_kurtosis']:.3f} normality p={lv['normality_p_value']:.3g}")
    print(f"wrote {a.out}/summary.json and the figures in {s['elapsed_s']:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
