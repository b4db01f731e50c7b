"""The coupled axial–torsional string with the drag bit (``bit_model="rgd"``) through the Python
API: the option and its exported defaults, ``simulate``, bad input naming the field, and the
environment (single against the native vector env bit for bit, every drive, the reported axial
quantities)."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import stickslip as ss
from stickslip import _native
from stickslip.env import DRIVE_MODES
from stickslip.vector import DrillStringVectorEnv

SHORT = dict(episode_s=8.0, warmup_s=3.0, metrics_start_s=0.0)


def test_the_option_defaults_to_the_paper_and_every_part_is_exported():
    assert ss.Params().bit_model == "paper" == _native.DEFAULTS["Params"]["bit_model"]
    assert ss.EnvConfig().bit_model == "paper" == _native.DEFAULTS["EnvConfig"]["bit_model"]
    for cls, name in ((ss.DragBit, "DragBit"), (ss.AxialString, "AxialString"), (ss.Hook, "Hook")):
        assert dataclasses.asdict(cls()) == _native.DEFAULTS[name]
    assert dataclasses.asdict(ss.Params().drag_bit) == _native.DEFAULTS["Params"]["drag_bit"]
    assert dataclasses.asdict(ss.EnvConfig().axial) == _native.DEFAULTS["EnvConfig"]["axial"]
    # plain data round trip, the parts as mappings
    cfg = ss.make_config(bit_model="rgd", wob_min_n=5e4, wob_max_n=1.5e5, drag_bit={"n_blades": 6})
    assert cfg.drag_bit.n_blades == 6 and ss.EnvConfig.from_dict(cfg.to_dict()) == cfg


def test_simulate_with_the_drag_bit_drills_at_the_hoisting_speed():
    # steady drilling at 20 rad/s (above the stability boundary): the bit follows the top
    p = ss.Params(bit_model="rgd", rock_speed_rad_s=20.0, duration_s=30.0)
    tr = ss.simulate(p, record_every=5)
    assert tr.axial is not None and ss.simulate(ss.Params(duration_s=1.0)).axial is None
    rop = tr.axial.rop_m_s(tr.t_s, 15.0)
    assert rop == pytest.approx(p.hook.speed_m_s, rel=1e-3)
    # the steady WOB of the drag-bit law at that depth of cut: n a ζ ε d_n + n a ℓ σ
    b = p.drag_bit
    dn = 2 * np.pi * p.hook.speed_m_s / (b.n_blades * p.rock_speed_rad_s)
    w0 = b.n_blades * b.bit_radius_m * (b.cutting_force_ratio * b.intrinsic_specific_energy_pa * dn
                                        + b.wear_flat_length_m * b.contact_stress_pa)
    tail = tr.t_s >= 15.0
    assert tr.axial.wob_n[tail].mean() == pytest.approx(w0, rel=2e-3)
    assert not tr.stuck[tail].any() and tr.axial.contact[tail].all()


def test_stick_slip_from_the_interaction_alone_in_simulate():
    # constant friction coefficient, 3 rad/s: the bit sticks, and the events are the stick decisions
    tr = ss.simulate(ss.Params(bit_model="rgd", rock_speed_rad_s=3.0, duration_s=50.0), record_every=10)
    assert tr.stuck.mean() > 0.3
    assert len(tr.events) > 10 and tr.events.entering[0]
    assert np.all(np.isfinite(tr.events.displacement_rad))


def test_monte_carlo_with_the_drag_bit():
    # each sample is the coupled path on stream (seed, s): sample 0 is simulate's path; the
    # statistics are the paper-law Monte Carlo's, the same bits on 1 and 2 threads (tests/rgd_mc.rs)
    p = ss.Params(bit_model="rgd", rock_speed_rad_s=3.0, duration_s=3.0, bit=ss.BitRock(noise_intensity=2e5))
    mc = ss.monte_carlo(p, n_samples=4, seed=5, record_every=10, path_window_s=(0.0, 3.0))
    tr = ss.simulate(p, seed=5, record_every=10)
    np.testing.assert_array_equal(mc.path_displacement_rad[0], tr.bit_displacement_rad)
    np.testing.assert_array_equal(mc.path_relative_velocity_rad_s[0], tr.bit_relative_velocity_rad_s)
    assert not np.array_equal(mc.path_relative_velocity_rad_s[1], tr.bit_relative_velocity_rad_s)
    np.testing.assert_allclose(mc.mean_relative_velocity_rad_s, mc.path_relative_velocity_rad_s.mean(axis=0), rtol=1e-12)
    assert mc.stuck_fraction.max() > 0.0
    # the axial side per sample: sample 0's ROP and contact losses are simulate's
    assert mc.rop_m_s.shape == mc.mean_wob_n.shape == mc.contact_loss_count.shape == (4,)
    assert mc.rop_m_s[0] == tr.axial.rop_m_s(tr.t_s)
    assert mc.contact_loss_count[0] == len(tr.axial.contact_loss_time_s)
    assert np.all((mc.off_bottom_fraction >= 0.0) & (mc.off_bottom_fraction <= 1.0))
    assert np.all(mc.mean_wob_n > 0.0)
    paper = ss.monte_carlo(ss.Params(duration_s=0.5), n_samples=2)
    assert paper.rop_m_s.size == 0 and paper.contact_loss_count.size == 0  # no axial motion


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: ss.DragBit(history_points=2**21), "drag_bit.history_points"),
        (lambda: ss.DragBit(intrinsic_specific_energy_pa=0.0), "drag_bit.intrinsic_specific_energy_pa"),
        (lambda: ss.AxialString(beta_s=-1.0), "axial.beta_s"),
        (lambda: ss.AxialString(mass_lumping=1.5), "axial.mass_lumping"),
        (lambda: ss.Hook(kind="load", load_n=-1.0), "hook.load_n"),
        (lambda: ss.Hook(kind="pull"), "hook.kind"),
        (lambda: ss.Params(bit_model="lumped"), "bit_model"),
        (lambda: ss.EnvConfig(bit_model="rgd", wob_max_n=2e6), "wob_max_n"),  # above the string weight
        (lambda: ss.monte_carlo(ss.Params(bit_model="rgd", duration_s=1.0), n_samples=0), "n_samples"),
        (lambda: ss.monte_carlo(ss.Params(bit_model="rgd", drag_bit=ss.DragBit(n_blades=4), axial=ss.AxialString(),
                                          duration_s=1.0, dt_s=3e-3), n_samples=2), "dt_s"),
    ],
)
def test_bad_input_names_the_field(make, field):
    with pytest.raises(ss.InvalidParameterError) as e:
        make()
    assert e.value.field == field


def test_a_wrong_type_is_a_type_error_naming_the_field():
    with pytest.raises(TypeError, match="drag_bit"):
        ss.Params(drag_bit={"n_blades": 3})  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="n_blades"):
        ss.DragBit(n_blades=2.5)  # type: ignore[arg-type]


@pytest.mark.parametrize("mode", DRIVE_MODES)
def test_single_and_native_vector_envs_agree_bit_for_bit_for_every_drive(mode):
    n = 3
    kw = dict(SHORT, drive={"mode": mode})
    venv = DrillStringVectorEnv(n, config=ss.scenarios.config("DragBit", **kw))
    acts = np.random.default_rng(1).uniform(-1, 1, (60, n, 2)).astype(np.float32)
    vo, _ = venv.reset(seed=5)
    singles = [gym.make("stickslip/DragBit-v1", **kw) for _ in range(n)]  # the newest: shared sensors
    so = [e.reset(seed=5 + i)[0] for i, e in enumerate(singles)]
    assert np.array_equal(vo, np.stack(so))
    losses = 0.0
    for t in range(len(acts)):
        vo, vr, vte, vtr, vi = venv.step(acts[t])
        for i, e in enumerate(singles):
            o, r, te, tr, info = e.step(acts[t, i])
            assert np.array_equal(o, vo[i]) and r == vr[i], (mode, t, i)
            for k in ("bit_wob_n", "hook_load_n", "contact_losses", "rop_m_s", "wob_n"):
                assert info[k] == vi[k][i], (mode, t, i, k)
            losses += info["contact_losses"]
            assert info["hook_load_n"] > 0 and np.isfinite(info["rop_m_s"])
            if tr:
                e.reset(seed=5 + i + n)
        if vtr.any():
            break
    venv.close()


def test_the_env_reports_the_axial_quantities_and_contact_losses():
    # severe stick-slip at the slowest speed and the largest WOB: the bit bounces in its slips
    env = gym.make("stickslip/DragBit-v0", episode_s=30.0, warmup_s=10.0, metrics_start_s=0.0,
                   start_smooth_probability=0.0, start_rest_probability=0.0)
    env.reset(seed=0)
    a = np.array([-1.0, 1.0], np.float32)
    total = 0.0
    tr = False
    while not tr:
        _, _, _, tr, info = env.step(a)
        total += info["contact_losses"]
    assert info["episode_contact_losses"] == total > 0
    assert info["episode_stick_fraction"] > 0.1
    # the surface's WOB is the weight less the measured hook load
    weight = sum(s.density_kg_m3 * np.pi / 4 * (s.outer_diameter_m**2 - s.inner_diameter_m**2) * s.length_m
                 for s in env.unwrapped.config.string.sections) * env.unwrapped.config.axial.gravity_m_s2
    assert info["wob_n"] + info["hook_load_n"] == pytest.approx(weight, rel=1e-9)


def test_the_committed_drag_bit_figures_are_of_the_current_scenario():
    # docs/rgd.md's ROP map and stability map name the scenario, window and axial mass they were
    # made for: DragBit's current version (a new version needs the figures made again)
    import json
    from pathlib import Path

    from stickslip import scenarios

    figs = Path(__file__).resolve().parents[1] / "docs" / "figures"
    s = scenarios.scenario("DragBit")
    meta = json.loads((figs / "rgd_rop_vs_severity.json").read_text())["meta"]
    assert meta["env_id"] == s.id and meta["window"] == "ranking"
    assert (meta["episode_s"], meta["metrics_start_s"]) == (s.ranking_episode_s, s.ranking_metrics_start_s)
    assert meta["mass_lumping"] == s.config.axial.mass_lumping
    assert json.loads((figs / "rgd_rop_vs_severity_v0.json").read_text())["meta"]["env_id"] == "stickslip/DragBit-v0"
    for p in ("hook", "eps", "zeta"):
        d = json.loads((figs / f"rgd_stability_mixed_{p}.json").read_text())
        assert d["mass_lumping"] == s.config.axial.mass_lumping and len(d["commit"]) >= 7
        for r in d["rows"]:  # the requirement: the simulated onset within 5 % of the boundary
            assert abs(r["onset_rad_s"] / r["boundary_rad_s"] - 1) < 0.05, (p, r["x"])
