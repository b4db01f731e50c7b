"""The Python API of the paper model: physics, determinism, bad input, GIL release."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import stickslip as ss
from stickslip import metrics


def det(**kw) -> ss.Params:
    """Paper defaults without noise, with changes."""
    law = kw.pop("stick_law", "paper")
    return dataclasses.replace(ss.Params(), **kw).with_bit(noise_intensity=0.0, stick_law=law)


# ---------------------------------------------------------------- physics


def test_uniform_shaft_frequencies_match_analytic():
    sec = ss.Section(length_m=1000.0, outer_diameter_m=0.127, inner_diameter_m=0.095, n_elements=200)
    m = ss.natural_frequencies(ss.DrillString(sections=(sec,)))
    c = sec.wave_speed_m_s
    for k in range(1, 4):
        exact = (2 * k - 1) * math.pi * c / (2 * sec.length_m)
        assert abs(m.omega_rad_s[k - 1] / exact - 1) < 1e-3
    assert m.shapes.shape == (200, 200)
    assert m.node_depth_m[-1] == pytest.approx(1000.0)


def test_paper_string_modes_and_stability_limit():
    m = ss.natural_frequencies()
    # first mode: collars swinging on the pipe spring, about sqrt(k_pipe / J_collars)
    pipe, collar = ss.DrillString().sections
    rough = math.sqrt(pipe.stiffness_nm_per_rad / (collar.inertia_kg_m2 + pipe.inertia_kg_m2 / 3))
    assert abs(m.omega_rad_s[0] / rough - 1) < 0.05
    assert ss.stability_limit() == pytest.approx(2.0 / m.omega_rad_s[-1])
    assert 0.002 < ss.stability_limit() < 0.004


@pytest.mark.parametrize("law", ["paper", "karnopp"])
@pytest.mark.parametrize("noise", [0.0, 15.0])
def test_stick_slip_at_10_not_at_35(law, noise):
    for omega, expect in ((10.0, True), (35.0, False)):
        p = dataclasses.replace(ss.Params(), rock_speed_rad_s=omega).with_bit(noise_intensity=noise, stick_law=law)
        tr = ss.simulate(p, seed=3)
        tail = tr.t_s >= 150.0
        u = tr.bit_relative_velocity_rad_s[tail]
        n_enter = int(np.sum(tr.events.entering & (tr.events.time_s >= 150.0)))
        if expect:
            assert n_enter >= 5, (law, omega, n_enter)
            assert tr.stuck[tail].mean() > 0.1
            assert u.max() > 2 * omega  # the bit speeds up to over twice the rotary speed
        else:
            assert n_enter == 0 and not tr.stuck[tail].any()
            assert u.min() > 0.9 * omega


def test_static_twist_under_constant_torque():
    s = ss.DrillString()
    p = dataclasses.replace(ss.Params(), rock_speed_rad_s=0.0, alpha_per_s=1.0, duration_s=100.0).with_bit(
        wob_n=0.0, cutting_ripple_nm=0.0, noise_intensity=0.0, cutting_torque_nm=7000.0
    )
    tr = ss.simulate(p, record_every=100)
    assert tr.bit_displacement_rad[-1] == pytest.approx(7000.0 * s.compliance_rad_per_nm, rel=1e-6)
    # the top element carries the whole torque
    assert tr.surface_torque_nm[-1] == pytest.approx(7000.0, rel=1e-4)


def test_karnopp_stick_line_is_flat_and_torque_bounded():
    p = det(stick_law="karnopp")
    tr = ss.simulate(p)
    b = p.bit
    stuck = tr.stuck
    assert stuck.mean() > 0.1
    # stuck and stuck at the step before: the bit turns exactly with the rock
    both = stuck[1:] & stuck[:-1]
    assert np.all(tr.bit_relative_velocity_rad_s[1:][both] == 0.0)
    ripple = b.cutting_torque_nm + b.cutting_ripple_nm * np.sin(b.n_cutters * p.rock_speed_rad_s * tr.t_s)
    friction = tr.bit_torque_nm - ripple
    limit = b.wob_n * b.bit_radius_m * b.mu_static
    assert np.all(np.abs(friction[stuck]) <= limit * (1 + 1e-9))


def test_paper_switching_points_are_near_the_papers():
    """The paper reports leaving stick at 184.2 s and entering it at 186.7 s (10 rad/s)."""
    tr = ss.simulate(det(stick_law="karnopp"))
    t_leave, _ = metrics.nearest_event(tr.events, 184.2, entering=False)
    t_enter, _ = metrics.nearest_event(tr.events, 186.7, entering=True)
    assert abs(t_leave - 184.2) < 0.5 and abs(t_enter - 186.7) < 0.5
    assert 2.0 < t_enter - t_leave < 3.2


# ---------------------------------------------------------------- determinism


def test_same_seed_same_path_different_seed_different_path():
    p = dataclasses.replace(ss.Params(), duration_s=30.0)
    a = ss.simulate(p, seed=11)
    b = ss.simulate(p, seed=11)
    c = ss.simulate(p, seed=12)
    assert np.array_equal(a.bit_relative_velocity_rad_s, b.bit_relative_velocity_rad_s)
    assert not np.array_equal(a.bit_relative_velocity_rad_s, c.bit_relative_velocity_rad_s)


@pytest.mark.parametrize("n_samples", [40, 3 * 64 + 7])  # one chunk, and several (a tree of nodes)
def test_sample_zero_of_monte_carlo_equals_simulate(n_samples):
    p = dataclasses.replace(ss.Params(), duration_s=20.0).with_bit(stick_law="karnopp")
    mc = ss.monte_carlo(p, n_samples=n_samples, seed=5, record_every=10, path_window_s=(0.0, 20.0))
    tr = ss.simulate(p, seed=5, record_every=10)
    assert np.array_equal(mc.path_relative_velocity_rad_s[0], tr.bit_relative_velocity_rad_s)
    assert np.array_equal(mc.path_displacement_rad[0], tr.bit_displacement_rad)
    e0 = mc.events.of_sample(0)
    assert np.array_equal(e0.time_s, tr.events.time_s)


_MC_SCRIPT = """
import hashlib, dataclasses, numpy as np, stickslip as ss
p = dataclasses.replace(ss.Params(), duration_s=15.0)
mc = ss.monte_carlo(p, n_samples=150, seed=9, snapshot_times_s=[5.0, 10.0])
h = hashlib.sha256()
for a in (mc.mean_displacement_rad, mc.std_displacement_rad, mc.mean_relative_velocity_rad_s,
          mc.std_relative_velocity_rad_s, mc.snapshot_displacement_rad, mc.events.time_s):
    h.update(np.ascontiguousarray(a).tobytes())
print(h.hexdigest())
"""


def test_monte_carlo_bit_identical_with_1_and_2_threads():
    digests = []
    for n in ("1", "2"):
        env = dict(os.environ, RAYON_NUM_THREADS=n)
        r = subprocess.run([sys.executable, "-c", _MC_SCRIPT], env=env, capture_output=True, text=True, check=True)
        digests.append(r.stdout.strip())
    assert digests[0] == digests[1]


@pytest.mark.parametrize("n_samples", [20, 64, 3 * 64 + 5])  # within one chunk, one, several
def test_monte_carlo_statistics(n_samples):
    p = dataclasses.replace(ss.Params(), duration_s=20.0)
    mc = ss.monte_carlo(p, n_samples=n_samples, seed=1)
    assert mc.std_relative_velocity_rad_s[-1] > 0
    # without noise every sample is the deterministic path (also across the tree's nodes)
    q = det(duration_s=20.0)
    mc0 = ss.monte_carlo(q, n_samples=n_samples, seed=1, record_every=5)
    tr = ss.simulate(q, record_every=5)
    assert np.all(mc0.std_relative_velocity_rad_s == 0.0)
    np.testing.assert_allclose(mc0.mean_relative_velocity_rad_s, tr.bit_relative_velocity_rad_s, rtol=0, atol=1e-12)


@pytest.mark.parametrize("n_samples", [64, 2 * 64 + 30])
def test_pdf_integrates_to_one(n_samples):
    p = dataclasses.replace(ss.Params(), duration_s=30.0)
    grid = ss.PdfGrid(-5.0, 40.0, 60, -2.0, 30.0, 50)
    mc = ss.monte_carlo(p, n_samples=n_samples, seed=2, snapshot_times_s=[10.0, 20.0, 29.0], pdf_grid=grid)
    dq = 45.0 / 60
    du = 32.0 / 50
    for s in range(3):
        total = mc.pdf_slip[s].sum() * dq * du + mc.pdf_stick[s].sum() * dq
        assert total == pytest.approx(1.0, abs=1e-9)


# ---------------------------------------------------------------- GIL, progress, cancel


def test_gil_is_released_during_monte_carlo():
    p = dataclasses.replace(ss.Params(), duration_s=60.0)
    done = threading.Event()

    def work():
        ss.monte_carlo(p, n_samples=128, seed=0)
        done.set()

    th = threading.Thread(target=work)
    th.start()
    ticks = 0
    while not done.is_set():
        ticks += 1
        time.sleep(0.001)
    th.join()
    assert ticks > 20  # the Python thread kept running


def test_progress_callback_and_cancel():
    p = dataclasses.replace(ss.Params(), duration_s=20.0)
    seen: list[int] = []
    ss.monte_carlo(p, n_samples=64, progress=seen.append)
    assert seen and seen[-1] == 64

    def stop(done: int) -> None:
        raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        ss.monte_carlo(dataclasses.replace(p, duration_s=200.0), n_samples=2000, progress=stop)


# ---------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    "kw, field",
    [
        (dict(length_m=-1.0), "length_m"),
        (dict(length_m=0.0), "length_m"),
        (dict(outer_diameter_m=0.0), "outer_diameter_m"),
        (dict(inner_diameter_m=0.2), "inner_diameter_m"),
        (dict(inner_diameter_m=0.127), "inner_diameter_m"),
        (dict(inner_diameter_m=-0.01), "inner_diameter_m"),
        (dict(n_elements=0), "n_elements"),
        (dict(n_elements=-3), "n_elements"),
        (dict(density_kg_m3=float("nan")), "density_kg_m3"),
        (dict(shear_modulus_pa=float("inf")), "shear_modulus_pa"),
        (dict(length_m=float("nan")), "length_m"),
    ],
)
def test_bad_section(kw, field):
    base = dict(length_m=100.0, outer_diameter_m=0.127, inner_diameter_m=0.095, n_elements=5)
    base.update(kw)
    with pytest.raises(ValueError, match=field) as e:
        ss.Section(**base)
    assert "must" in str(e.value)


@pytest.mark.parametrize(
    "field",
    [f.name for f in dataclasses.fields(ss.BitRock) if f.name != "stick_law"],
)
def test_nan_anywhere_in_bit_is_rejected(field):
    with pytest.raises(ValueError, match=field):
        ss.BitRock(**{field: float("nan")})


@pytest.mark.parametrize("field", ["rock_speed_rad_s", "alpha_per_s", "beta_s", "dt_s", "duration_s"])
def test_nan_anywhere_in_params_is_rejected(field):
    with pytest.raises(ValueError, match=field):
        ss.Params(**{field: float("nan")})


def test_unstable_time_step_states_the_limit():
    limit = ss.stability_limit()
    with pytest.raises(ValueError, match="dt_s") as e:
        ss.Params(dt_s=limit * 1.001)
    assert repr(limit) in str(e.value)
    ss.Params(dt_s=limit * 0.99)  # just below is fine


def test_other_bad_values():
    with pytest.raises(ValueError, match="noise_intensity"):
        ss.BitRock(noise_intensity=-1.0)
    with pytest.raises(ValueError, match="stick_law"):
        ss.BitRock(stick_law="coulomb")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="sections"):
        ss.DrillString(sections=())
    with pytest.raises(ValueError, match="n_samples"):
        ss.monte_carlo(n_samples=0)
    with pytest.raises(ValueError, match="record_every"):
        ss.simulate(record_every=0)
    with pytest.raises(ValueError, match="seed"):
        ss.simulate(seed=-1)
    with pytest.raises(ValueError, match="snapshot_times_s"):
        ss.monte_carlo(ss.Params(duration_s=10.0), n_samples=8, snapshot_times_s=[5.0, 4.0])
    with pytest.raises(ValueError, match="snapshot_times_s"):
        ss.monte_carlo(ss.Params(duration_s=10.0), n_samples=8, snapshot_times_s=[11.0])
    with pytest.raises(ValueError, match="pdf_grid"):
        ss.monte_carlo(ss.Params(duration_s=10.0), n_samples=8, pdf_grid=ss.PdfGrid(1.0, 0.0, 5, 0.0, 1.0, 5))


# ---------------------------------------------------------------- metrics and the paper job


def test_severity_and_distribution():
    assert metrics.severity([0.0, 10.0, 20.0]) == pytest.approx((1.0, 2.0))  # the bit stops: severe
    with pytest.raises(ValueError):
        metrics.severity([])
    # a bit that never turns forward: infinitely severe, as the env's episode_severity_index says
    assert metrics.severity([0.0, 0.0]) == (np.inf, np.inf)
    assert metrics.severity([-1.0, 0.5]) == (np.inf, np.inf)
    rng = np.random.default_rng(0)
    d = metrics.distribution(rng.normal(3.0, 2.0, 5000))
    assert d.mean == pytest.approx(3.0, abs=0.1) and d.std == pytest.approx(2.0, rel=0.05)
    assert d.normality_p_value > 1e-3
    skewed = metrics.distribution(rng.exponential(1.0, 5000))
    assert skewed.skewness > 1.5 and skewed.normality_p_value < 1e-6


def test_paper_reproduction_writes_figures_and_summary(tmp_path):
    out = tmp_path / "paper"
    r = subprocess.run(
        [sys.executable, "-m", "stickslip.paper", "--out", str(out), "--samples", "48"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    s = json.loads((out / "summary.json").read_text())
    for law in ("paper", "karnopp"):
        assert s["deterministic"][law]["10_rad_s"]["stick_slip"] is True
        assert s["deterministic"][law]["35_rad_s"]["stick_slip"] is False
        assert s["random"][law]["35_rad_s"]["stick_slip"] is False
        assert "mean" in s["random"][law]["10_rad_s"]["leave_stick_time_s"]
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert len(pngs) == 12
    assert all((out / p).stat().st_size > 10_000 for p in pngs)
