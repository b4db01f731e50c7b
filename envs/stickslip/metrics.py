"""Stick-slip metrics of bit-speed paths and stick-phase events.

* :func:`severity`: the stick-slip severity index in its two common forms,
  ``(ω_max − ω_min)/(2 ω̄)`` and ``(ω_max − ω_min)/ω̄`` of the bit speed.
* :func:`stick_fraction`: the share of time the bit is stuck.
* :func:`cycle_statistics`: period, stick and slip durations from events.
* :func:`switching_times`: per sample, the stick-leaving and stick-entering
  times of the cycle nearest a reference (Fig. 9 of the paper).
* :func:`distribution`: mean, σ, skewness, excess kurtosis and a normality test.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .model import Events

__all__ = [
    "severity",
    "stick_fraction",
    "CycleStatistics",
    "cycle_statistics",
    "all_cycles",
    "switching_times",
    "Distribution",
    "distribution",
]


def severity(bit_speed_rad_s: ArrayLike) -> tuple[float, float]:
    """Stick-slip severity of a bit-speed window: ``((max−min)/(2·mean), (max−min)/mean)``.

    With the first form, 1 or more means the bit stops; < 0.5 is commonly read
    as mild, 0.5–1 moderate, > 1 severe. The window should span several periods.
    """
    w = np.asarray(bit_speed_rad_s, dtype=float)
    if w.size == 0 or not np.all(np.isfinite(w)):
        raise ValueError("bit_speed_rad_s must be a non-empty array of finite values")
    mean = float(w.mean())
    if mean <= 0.0:
        raise ValueError(f"the mean bit speed is {mean} rad/s; the severity index needs a positive mean")
    span = float(w.max() - w.min())
    return span / (2.0 * mean), span / mean


def stick_fraction(stuck: ArrayLike) -> float:
    """Share of the samples (time steps) flagged stuck."""
    s = np.asarray(stuck, dtype=bool)
    if s.size == 0:
        raise ValueError("stuck must be non-empty")
    return float(s.mean())


@dataclass(frozen=True)
class CycleStatistics:
    """Means over the complete stick-slip cycles of a window (NaN where there are none)."""

    n_cycles: int
    period_s: float
    stick_s: float
    slip_s: float


def cycle_statistics(events: Events, t_min_s: float = 0.0, t_max_s: float = np.inf) -> CycleStatistics:
    """Period (entering to entering), stick (entering to leaving) and slip
    (leaving to entering) durations of one sample's events inside a window."""
    m = (events.time_s >= t_min_s) & (events.time_s <= t_max_s)
    t = events.time_s[m]
    ent = events.entering[m]
    enters = t[ent]
    stick, slip = [], []
    for i in range(len(t) - 1):
        if ent[i] and not ent[i + 1]:
            stick.append(t[i + 1] - t[i])
        elif not ent[i] and ent[i + 1]:
            slip.append(t[i + 1] - t[i])
    periods = np.diff(enters)
    nan = float("nan")
    return CycleStatistics(
        n_cycles=int(len(periods)),
        period_s=float(periods.mean()) if len(periods) else nan,
        stick_s=float(np.mean(stick)) if stick else nan,
        slip_s=float(np.mean(slip)) if slip else nan,
    )


def all_cycles(events: Events, t_min_s: float = 0.0, t_max_s: float = np.inf) -> dict[str, NDArray[np.float64]]:
    """Every complete stick and slip phase of every sample inside a window.

    Returns ``sample``, ``cycle`` (index within the sample's window), the phase
    times ``enter_s``, ``leave_s`` (stick from enter to leave) and the next
    ``enter_next_s``, with ``stick_s``, ``slip_s`` and ``period_s``: one row per
    cycle enter → leave → enter, per sample.
    """
    m = (events.time_s >= t_min_s) & (events.time_s <= t_max_s)
    smp, ent, t = events.sample[m], events.entering[m], events.time_s[m]
    order = np.lexsort((t, smp))
    smp, ent, t = smp[order], ent[order], t[order]
    rows = []
    cyc = 0
    for i in range(len(t) - 2):
        if i > 0 and smp[i] != smp[i - 1]:
            cyc = 0
        if ent[i] and not ent[i + 1] and ent[i + 2] and smp[i] == smp[i + 1] == smp[i + 2]:
            rows.append((smp[i], cyc, t[i], t[i + 1], t[i + 2]))
            cyc += 1
    a = np.array(rows, dtype=float).reshape(-1, 5)
    return {
        "sample": a[:, 0].astype(np.int64),
        "cycle": a[:, 1].astype(np.int64),
        "enter_s": a[:, 2],
        "leave_s": a[:, 3],
        "enter_next_s": a[:, 4],
        "stick_s": a[:, 3] - a[:, 2],
        "slip_s": a[:, 4] - a[:, 3],
        "period_s": a[:, 4] - a[:, 2],
    }


def nearest_event(events: Events, t_ref_s: float, entering: bool) -> tuple[float, float]:
    """(time s, bit displacement rad) of the event of the given kind nearest ``t_ref_s``;
    NaNs when there is none."""
    m = events.entering == entering
    if not np.any(m):
        return float("nan"), float("nan")
    t = events.time_s[m]
    i = int(np.argmin(np.abs(t - t_ref_s)))
    return float(t[i]), float(events.displacement_rad[m][i])


def switching_times(
    events: Events, n_samples: int, t_leave_ref_s: float, period_s: float
) -> dict[str, NDArray[np.float64]]:
    """For every sample, the stick-leaving event nearest ``t_leave_ref_s`` (within
    half a period) and the first stick-entering event after it.

    Returns arrays (NaN where a sample has no such event) ``leave_time_s``,
    ``leave_displacement_rad``, ``enter_time_s``, ``enter_displacement_rad``.
    """
    out = {k: np.full(n_samples, np.nan) for k in
           ("leave_time_s", "leave_displacement_rad", "enter_time_s", "enter_displacement_rad")}
    order = np.argsort(events.sample, kind="stable")
    sample = events.sample[order]
    bounds = np.searchsorted(sample, np.arange(n_samples + 1))
    half = 0.5 * period_s
    for s in range(n_samples):
        a, b = bounds[s], bounds[s + 1]
        idx = order[a:b]
        t = events.time_s[idx]
        ent = events.entering[idx]
        q = events.displacement_rad[idx]
        leaves = np.flatnonzero(~ent)
        if leaves.size == 0:
            continue
        j = leaves[np.argmin(np.abs(t[leaves] - t_leave_ref_s))]
        if abs(t[j] - t_leave_ref_s) > half:
            continue
        out["leave_time_s"][s] = t[j]
        out["leave_displacement_rad"][s] = q[j]
        later = np.flatnonzero(ent & (np.arange(len(t)) > j))
        if later.size:
            k = later[0]
            out["enter_time_s"][s] = t[k]
            out["enter_displacement_rad"][s] = q[k]
    return out


@dataclass(frozen=True)
class Distribution:
    """Moments of a sample and D'Agostino–Pearson's K² test of normality."""

    n: int
    mean: float
    std: float
    skewness: float
    excess_kurtosis: float
    normality_p_value: float
    """Small values reject normality."""


def distribution(x: ArrayLike) -> Distribution:
    """Summarise the finite values of ``x``."""
    from scipy import stats

    v = np.asarray(x, dtype=float)
    v = v[np.isfinite(v)]
    if v.size < 8:
        raise ValueError(f"need at least 8 finite values, got {v.size}")
    return Distribution(
        n=int(v.size),
        mean=float(v.mean()),
        std=float(v.std(ddof=1)),
        skewness=float(stats.skew(v)),
        excess_kurtosis=float(stats.kurtosis(v)),
        normality_p_value=float(stats.normaltest(v).pvalue),
    )
