"""Stick-slip metrics of bit-speed paths and stick-phase events.

* :func:`severity`: the stick-slip severity index in its two common forms,
  ``(ω_max − ω_min)/(2 ω̄)`` and ``(ω_max − ω_min)/ω̄`` of the bit speed.
* :func:`stick_fraction`: the share of time the bit is stuck.
* :func:`cycle_statistics`: period, stick and slip durations from events.
* :func:`cycle_table`: every sample's stick-slip cycles numbered from the start
  of the run, micro-sticks after a first break-away kept inside their cycle.
* :func:`cycle_switching_times`: per sample, the switching points of one
  numbered cycle (Fig. 9 of the paper); :func:`pick_cycle` chooses the number
  from the ensemble, not from one path.
* :func:`switching_times`: the older rule, the events nearest a reference time
  within half a period (kept for comparison; it cuts the ensemble).
* :func:`distribution`: mean, σ, skewness, excess kurtosis and a normality test.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _native
from .model import Events

__all__ = [
    "severity",
    "stick_fraction",
    "CycleStatistics",
    "cycle_statistics",
    "all_cycles",
    "switching_times",
    "CycleTable",
    "cycle_table",
    "pick_cycle",
    "cycle_switching_times",
    "SWITCHING_RULE",
    "main_slip_threshold",
    "Distribution",
    "distribution",
    "windowed_severity",
    "time_to_suppress",
    "rainflow",
    "torque_cycles",
]


def severity(bit_speed_rad_s: ArrayLike) -> tuple[float, float]:
    """Stick-slip severity of a bit-speed window: ``((max−min)/(2·mean), (max−min)/mean)``.

    With the first form, 1 or more means the bit stops; < 0.5 is commonly read
    as mild, 0.5–1 moderate, > 1 severe. The window should span several periods.
    Computed by the same Rust function as the environment's
    ``episode_severity_index``: infinite when the mean bit speed is not positive
    (a bit that never turns forward).
    """
    w = np.asarray(bit_speed_rad_s, dtype=float)
    if w.size == 0 or not np.all(np.isfinite(w)):
        raise ValueError("bit_speed_rad_s must be a non-empty array of finite values")
    return _native.severity_index(float(w.min()), float(w.max()), float(w.mean()))


def windowed_severity(
    bit_speed_min_rad_s: ArrayLike, bit_speed_max_rad_s: ArrayLike, bit_speed_mean_rad_s: ArrayLike, window: int
) -> NDArray[np.float64]:
    """The severity index ``(max − min)/(2·mean)`` of every window of ``window``
    consecutive control intervals, from the intervals' bit-speed min, max and mean
    (``info["bit_speed_min_rad_s"]`` etc.): entry ``t`` covers intervals ``t … t+window−1``.
    Infinite where the window's mean is not positive."""
    lo, hi, mean = (np.asarray(x, dtype=float) for x in (bit_speed_min_rad_s, bit_speed_max_rad_s, bit_speed_mean_rad_s))
    if not (lo.shape == hi.shape == mean.shape and lo.ndim == 1):
        raise ValueError("the bit-speed min, max and mean must be 1-D arrays of the same length")
    if not 1 <= window <= lo.size:
        raise ValueError(f"window = {window} is invalid: must be in [1, {lo.size}] intervals")
    from numpy.lib.stride_tricks import sliding_window_view

    wmin = sliding_window_view(lo, window).min(axis=1)
    wmax = sliding_window_view(hi, window).max(axis=1)
    wmean = sliding_window_view(mean, window).mean(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(wmean > 0, (wmax - wmin) / (2.0 * wmean), np.inf)


def time_to_suppress(windowed: ArrayLike, interval_s: float, threshold: float = 0.1) -> float:
    """Time (s) from the start until the windowed severity stays at or below
    ``threshold`` for the rest of the episode: the start of the first window after
    which no window exceeds it. ``inf`` if the last window exceeds it (never suppressed)."""
    w = np.asarray(windowed, dtype=float)
    if w.size == 0:
        raise ValueError("windowed must be non-empty")
    bad = np.flatnonzero(~(w <= threshold))
    if bad.size == 0:
        return 0.0
    if bad[-1] == w.size - 1:
        return float("inf")
    return float((bad[-1] + 1) * interval_s)


def rainflow(series: ArrayLike) -> list[tuple[float, float]]:
    """Rainflow counting (ASTM E1049, four-point rule) of a load history: a list of
    (range, count) with count 1 for full cycles and 0.5 for the residual half cycles."""
    x = np.asarray(series, dtype=float)
    if x.ndim != 1 or not np.all(np.isfinite(x)):
        raise ValueError("series must be a 1-D array of finite values")
    # turning points
    tp: list[float] = []
    for v in x:
        if tp and v == tp[-1]:
            continue
        if len(tp) >= 2 and (tp[-1] - tp[-2]) * (v - tp[-1]) > 0:
            tp[-1] = v
        else:
            tp.append(float(v))
    out: list[tuple[float, float]] = []
    stack: list[float] = []
    for p in tp:
        stack.append(p)
        while len(stack) >= 4:
            r_inner = abs(stack[-2] - stack[-3])
            if r_inner <= abs(stack[-1] - stack[-2]) and r_inner <= abs(stack[-3] - stack[-4]):
                out.append((r_inner, 1.0))
                del stack[-3:-1]
            else:
                break
    out.extend((abs(b - a), 0.5) for a, b in zip(stack[:-1], stack[1:]))
    return out


def torque_cycles(surface_torque_nm: ArrayLike, min_range_nm: float = 2.0e3) -> float:
    """Torque-fluctuation cycles (a fatigue proxy): the rainflow count of the surface
    torque's cycles whose range is at least ``min_range_nm`` (N·m)."""
    return float(sum(c for r, c in rainflow(surface_torque_nm) if r >= min_range_nm))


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


#: The switching-point rule of :func:`cycle_table` and :func:`cycle_switching_times`, in words.
SWITCHING_RULE = (
    "Events: a stick or slip phase counts once it has lasted min_phase_s and is dated at its first step. "
    "Cycles: every sample's cycles are numbered from the start of the run; cycle n ends with the sample's "
    "n-th main slip, a slip phase lasting at least min_main_slip_s (half the ensemble's median slip "
    "duration unless given); shorter confirmed slips (micro-slips after a first break-away) stay inside the "
    "stick phase of their cycle. Leaving stick = the start of the main slip (final break-away; the first "
    "break-away is reported too); entering stick = the end of the main slip. One cycle number is used for "
    "every sample: the one whose ensemble-median leaving time is nearest the reference time."
)


@dataclass(frozen=True)
class CycleTable:
    """Every sample's stick-slip cycles, numbered from the start of the run.

    Arrays are ``(n_samples, n_cycles)``: row = sample, column = cycle number
    (0 = the first), NaN where a sample has no such cycle. Cycle ``n`` of a
    sample ends with its ``n``-th *main slip*, a confirmed slip phase lasting
    at least ``min_main_slip_s``; shorter confirmed slips (micro-slips after a
    first break-away, each followed by a micro-stick) are counted in
    ``n_micro_slips`` and stay inside the cycle's stick phase.
    """

    min_main_slip_s: float
    """Shortest slip phase counted as a cycle's slip, s."""
    stick_enter_s: NDArray[np.float64]
    """Entry into the cycle's stick phase (the end of the previous main slip), s."""
    first_leave_s: NDArray[np.float64]
    """First break-away of the stick phase, s (equals ``leave_s`` without micro-slips)."""
    first_leave_displacement_rad: NDArray[np.float64]
    leave_s: NDArray[np.float64]
    """Final break-away: the start of the main slip, s."""
    leave_displacement_rad: NDArray[np.float64]
    enter_s: NDArray[np.float64]
    """The end of the main slip (entry into the next stick phase), s; NaN if the run ends first."""
    enter_displacement_rad: NDArray[np.float64]
    n_micro_slips: NDArray[np.int64]
    """Confirmed slips shorter than ``min_main_slip_s`` inside the stick phase (−1 where no cycle)."""

    @property
    def n_samples(self) -> int:
        return int(self.leave_s.shape[0])

    @property
    def n_cycles(self) -> int:
        return int(self.leave_s.shape[1])


def _by_sample(events: Events, n_samples: int) -> list[tuple[NDArray, NDArray, NDArray]]:
    if len(events) and int(events.sample.max()) >= n_samples:
        raise ValueError(
            f"n_samples = {n_samples} is invalid: must be more than the largest sample index in the events, "
            f"{int(events.sample.max())}"
        )
    order = np.lexsort((events.time_s, events.sample))
    sample = events.sample[order]
    bounds = np.searchsorted(sample, np.arange(n_samples + 1))
    out = []
    for s in range(n_samples):
        idx = order[bounds[s]:bounds[s + 1]]
        out.append((events.time_s[idx], events.entering[idx], events.displacement_rad[idx]))
    return out


def main_slip_threshold(events: Events, fraction: float = 0.5) -> float:
    """``fraction`` × the median duration of all complete confirmed slip phases
    (leave → next entering of the same sample) of an ensemble, s."""
    if not (0.0 < fraction <= 1.0):
        raise ValueError(f"fraction = {fraction} is invalid: must be in (0, 1]")
    order = np.lexsort((events.time_s, events.sample))
    s, ent, t = events.sample[order], events.entering[order], events.time_s[order]
    m = (s[1:] == s[:-1]) & ~ent[:-1] & ent[1:]
    if not np.any(m):
        raise ValueError("the events hold no complete slip phase (leaving then entering stick)")
    return float(fraction * np.median(t[1:][m] - t[:-1][m]))


def cycle_table(
    events: Events, n_samples: int, min_main_slip_s: float | None = None, t_end_s: float = np.inf
) -> CycleTable:
    """Number every sample's stick-slip cycles from the start of the run.

    ``min_main_slip_s`` (s) defaults to :func:`main_slip_threshold` of the
    events; a slip still running at ``t_end_s`` (s, the end of the run) counts
    as main if it has lasted ``min_main_slip_s`` by then.
    """
    if min_main_slip_s is None:
        min_main_slip_s = main_slip_threshold(events)
    if not (np.isfinite(min_main_slip_s) and min_main_slip_s > 0.0):
        raise ValueError(f"min_main_slip_s = {min_main_slip_s} is invalid: must be a positive number of seconds")
    rows: list[list[tuple[float, ...]]] = []
    for t, ent, q in _by_sample(events, n_samples):
        cycles: list[tuple[float, ...]] = []
        nan = float("nan")
        stick_t = first_t = first_q = nan
        micro = 0
        n = len(t)
        for i in range(n):
            if ent[i]:
                if not np.isfinite(stick_t):
                    stick_t = float(t[i])
                continue
            nxt = i + 1 if i + 1 < n and ent[i + 1] else -1
            end = float(t[nxt]) if nxt >= 0 else t_end_s
            if not np.isfinite(first_t):
                first_t, first_q = float(t[i]), float(q[i])
            if end - t[i] >= min_main_slip_s:
                e_t = float(t[nxt]) if nxt >= 0 else nan
                e_q = float(q[nxt]) if nxt >= 0 else nan
                cycles.append((stick_t, first_t, first_q, float(t[i]), float(q[i]), e_t, e_q, float(micro)))
                stick_t = first_t = first_q = nan
                micro = 0
            else:
                micro += 1
        rows.append(cycles)
    width = max((len(r) for r in rows), default=0)
    a = np.full((n_samples, width, 8), np.nan)
    for s, r in enumerate(rows):
        if r:
            a[s, : len(r)] = np.array(r)
    n_micro = np.where(np.isfinite(a[:, :, 7]), a[:, :, 7], -1).astype(np.int64)
    return CycleTable(
        min_main_slip_s=float(min_main_slip_s),
        stick_enter_s=a[:, :, 0],
        first_leave_s=a[:, :, 1],
        first_leave_displacement_rad=a[:, :, 2],
        leave_s=a[:, :, 3],
        leave_displacement_rad=a[:, :, 4],
        enter_s=a[:, :, 5],
        enter_displacement_rad=a[:, :, 6],
        n_micro_slips=n_micro,
    )


def pick_cycle(table: CycleTable, t_ref_s: float) -> int:
    """The cycle number whose ensemble-median leaving time (final break-away)
    is nearest ``t_ref_s`` (s), among the cycles that at least half the samples have."""
    if not np.isfinite(t_ref_s):
        raise ValueError(f"t_ref_s = {t_ref_s} is invalid: must be a finite time in s")
    have = np.isfinite(table.leave_s)
    ok = np.flatnonzero(have.sum(axis=0) * 2 >= table.n_samples)
    if ok.size == 0:
        raise ValueError("no cycle is present in at least half of the samples")
    med = np.array([np.median(table.leave_s[have[:, k], k]) for k in ok])
    return int(ok[np.argmin(np.abs(med - t_ref_s))])


def cycle_switching_times(table: CycleTable, cycle: int) -> dict[str, NDArray[np.float64]]:
    """Per sample, the switching points of cycle number ``cycle`` (NaN where a
    sample has no such cycle): ``leave_time_s``, ``leave_displacement_rad`` (the
    final break-away), ``first_leave_time_s``, ``first_leave_displacement_rad``,
    ``enter_time_s``, ``enter_displacement_rad`` and ``n_micro_slips``."""
    if not (isinstance(cycle, (int, np.integer)) and 0 <= cycle < table.n_cycles):
        raise ValueError(f"cycle = {cycle!r} is invalid: must be an integer in [0, {table.n_cycles - 1}]")
    k = int(cycle)
    return {
        "leave_time_s": table.leave_s[:, k].copy(),
        "leave_displacement_rad": table.leave_displacement_rad[:, k].copy(),
        "first_leave_time_s": table.first_leave_s[:, k].copy(),
        "first_leave_displacement_rad": table.first_leave_displacement_rad[:, k].copy(),
        "enter_time_s": table.enter_s[:, k].copy(),
        "enter_displacement_rad": table.enter_displacement_rad[:, k].copy(),
        "n_micro_slips": table.n_micro_slips[:, k].astype(float),
    }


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
