"""The switching-point rule of the paper job (issue 9): cycles numbered from the
start, chosen by the ensemble, micro-slips kept in their cycle, the rule in summary.json."""

from __future__ import annotations

import json

import numpy as np
import pytest

from stickslip import metrics
from stickslip.model import Events, Params, monte_carlo

PERIOD_S = 4.0
STICK_S = 1.2


def _events(samples: list[list[tuple[bool, float]]]) -> Events:
    """Events from per-sample lists of (entering, time_s); displacement = 10·time (rad)."""
    s, e, t = [], [], []
    for i, ev in enumerate(samples):
        for ent, tt in ev:
            s.append(i)
            e.append(ent)
            t.append(tt)
    t_a = np.array(t, dtype=float)
    return Events(np.array(s, dtype=np.uint32), np.array(e, dtype=bool), t_a, 10.0 * t_a)


def _regular(offset_s: float, n_cycles: int = 10) -> list[tuple[bool, float]]:
    """Stick at offset + k·P for STICK_S, then slip until the next stick."""
    ev = []
    for k in range(n_cycles):
        t0 = offset_s + k * PERIOD_S
        ev += [(True, t0), (False, t0 + STICK_S)]
    return ev


def test_cycle_rule_does_not_cut_the_ensemble_where_the_nearest_rule_does():
    # five samples whose cycle-5 leave times are 21.5-23.4 s (median 22.6 s), and a
    # "deterministic" path running 1.5 s late: its own cycle-5 leave is at 24.1 s.
    offsets = [0.3, 1.0, 1.4, 1.8, 2.2]
    ev = _events([_regular(o) for o in offsets])
    want = np.array([o + 5 * PERIOD_S + STICK_S for o in offsets])
    t_ref_det = 2.9 + 5 * PERIOD_S + STICK_S
    old = metrics.switching_times(ev, len(offsets), t_ref_det, PERIOD_S)
    # the nearest-to-the-path rule takes the next cycle for the earliest sample
    np.testing.assert_allclose(old["leave_time_s"][:1], want[:1] + PERIOD_S)
    np.testing.assert_allclose(old["leave_time_s"][1:], want[1:])

    table = metrics.cycle_table(ev, len(offsets))
    k = metrics.pick_cycle(table, 22.0)
    assert k == 5
    sw = metrics.cycle_switching_times(table, k)
    np.testing.assert_allclose(sw["leave_time_s"], want)
    np.testing.assert_allclose(sw["enter_time_s"], want + PERIOD_S - STICK_S)
    np.testing.assert_allclose(sw["leave_displacement_rad"], 10.0 * want)
    # the choice of cycle does not move with the path's own time either
    assert metrics.pick_cycle(table, t_ref_det) == k


def test_cycle_choice_depends_on_the_ensemble_not_on_one_path():
    offsets = np.linspace(0.0, 0.8, 9)
    base = [_regular(o) for o in offsets]
    t_ref = 0.4 + 5 * PERIOD_S + STICK_S
    k0 = metrics.pick_cycle(metrics.cycle_table(_events(base), 9), t_ref)
    # move one path (sample 0) by 1.9 s, nearly half a period: the cycle picked and
    # every other sample's switching points stay the same
    moved = list(base)
    moved[0] = _regular(1.9)
    tab = metrics.cycle_table(_events(moved), 9)
    assert metrics.pick_cycle(tab, t_ref) == k0
    sw_base = metrics.cycle_switching_times(metrics.cycle_table(_events(base), 9), k0)
    sw_moved = metrics.cycle_switching_times(tab, k0)
    np.testing.assert_array_equal(sw_base["leave_time_s"][1:], sw_moved["leave_time_s"][1:])
    assert sw_moved["leave_time_s"][0] == pytest.approx(1.9 + k0 * PERIOD_S + STICK_S)


def test_micro_slip_after_a_first_break_away_stays_in_its_cycle():
    clean = _regular(0.0)
    micro = list(clean)
    # cycle 3: break away at 13.2 s, micro-slip 0.06 s, micro-stick 0.06 s, final break-away 13.32 s
    i = micro.index((False, 3 * PERIOD_S + STICK_S))
    micro[i:i + 1] = [(False, 13.2), (True, 13.26), (False, 13.32)]
    tab = metrics.cycle_table(_events([clean, micro]), 2)
    assert tab.min_main_slip_s == pytest.approx(0.5 * (PERIOD_S - STICK_S))
    assert tab.n_cycles == 10
    sw = metrics.cycle_switching_times(tab, 3)
    assert sw["leave_time_s"][1] == pytest.approx(13.32)
    assert sw["first_leave_time_s"][1] == pytest.approx(13.2)
    assert sw["first_leave_time_s"][0] == sw["leave_time_s"][0] == pytest.approx(13.2)
    assert list(sw["n_micro_slips"]) == [0.0, 1.0]
    # the numbering of the later cycles is not shifted by the extra events
    later = metrics.cycle_switching_times(tab, 7)
    assert later["leave_time_s"][0] == later["leave_time_s"][1]


def test_cycle_rule_bad_input():
    ev = _events([_regular(0.0)])
    with pytest.raises(ValueError, match="min_main_slip_s"):
        metrics.cycle_table(ev, 1, min_main_slip_s=-1.0)
    with pytest.raises(ValueError, match="n_samples"):
        metrics.cycle_table(ev, 0)
    tab = metrics.cycle_table(ev, 1)
    with pytest.raises(ValueError, match="cycle"):
        metrics.cycle_switching_times(tab, tab.n_cycles)
    with pytest.raises(ValueError, match="t_ref_s"):
        metrics.pick_cycle(tab, float("nan"))
    with pytest.raises(ValueError, match="fraction"):
        metrics.main_slip_threshold(ev, 0.0)


@pytest.mark.parametrize("law", ["paper", "karnopp"])
def test_simulated_cycles_are_numbered_consistently(law):
    from stickslip.paper import MIN_PHASE_S, PAPER_LAW_STICK_BAND_RAD_S

    p = Params(duration_s=60.0).with_bit(stick_law=law)
    n = 48
    mc = monte_carlo(p, n_samples=n, seed=7, record_every=1000, min_phase_s=MIN_PHASE_S,
                     paper_stick_band_rad_s=PAPER_LAW_STICK_BAND_RAD_S)
    tab = metrics.cycle_table(mc.events, n, t_end_s=60.0)
    k = metrics.pick_cycle(tab, 50.0)
    sw = metrics.cycle_switching_times(tab, k)
    lv = sw["leave_time_s"]
    assert np.all(np.isfinite(lv))
    # one cycle per column: the spread of a column is far below a period
    assert np.ptp(lv) < 0.5 * 3.8
    assert np.all(sw["enter_time_s"] - lv > tab.min_main_slip_s)


def test_summary_records_the_rule(tmp_path):
    from stickslip.paper import PAPER_LAW_STICK_BAND_RAD_S, reproduce

    s = reproduce(tmp_path, n_samples=8)
    r = json.loads((tmp_path / "summary.json").read_text())
    rule = r["event_rule"]
    assert rule["min_phase_s"] == 0.05 and rule["confirmation_steps"] == 25
    assert rule["paper_stick_band_rad_s"] == PAPER_LAW_STICK_BAND_RAD_S
    assert "numbered from the start" in rule["switching_points"]
    for law in ("paper", "karnopp"):
        rr = r["random"][law]["10_rad_s"]
        assert rule["cycle_picked"][law] == rr["cycle"]
        assert rr["leave_stick_time_s"]["n"] == 8
        assert abs(rr["ensemble_median_leave_s"] - 184.2) < 0.5 * 3.9
    alt = r["random"]["karnopp"]["10_rad_s"]["alternative_rules"]
    assert {"first_break_away_min_phase_0.05_s", "final_break_away_min_phase_0.02_s"} <= set(alt)
    bands = [row["band_rad_s"] for row in r["paper_stick_band_sweep"]]
    assert 0.1 in bands and PAPER_LAW_STICK_BAND_RAD_S in bands
    assert s["elapsed_s"] > 0
