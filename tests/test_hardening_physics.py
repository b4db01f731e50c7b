"""Hardening (issue 9): physics pinned to independent numbers (hand-written equations with the
default constants, never the code's own helpers): the kinetic friction law, the noise amplitude,
ROP (zero when stuck, depth of cut × bit revolutions), the severity index, the reward term by
term, the drives' reaction to torque, the WOB lag.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

import stickslip
from stickslip import DrillStringEnv, EnvConfig, metrics
from stickslip.env import INFO_KEYS

from _helpers import random_actions

# ---------------------------------------------------------------- physics pinned to independent numbers


def test_kinetic_friction_follows_eq7_with_the_default_numbers():
    b = stickslip.BitRock()
    assert (b.mu_cb, b.mu_sb, b.gamma_b_s_per_rad) == (0.21, 0.3, 0.9)

    def mu2(u):  # eq. 7 with the defaults, written out here (not BitRock.mu_kinetic)
        return 0.21 + (0.3 - 0.21) * np.exp(-0.9 * np.abs(u))

    # the numbers, by hand
    for u, want in ((0.0, 0.3), (1.0, 0.2465912693766539), (2.0, 0.22487689993994278), (5.0, 0.2109998096884418)):
        assert mu2(u) == pytest.approx(want, rel=1e-15)
    # the simulated bit torque while slipping: T − a = W r_b μ2(u) sign(u) (no noise, no ripple)
    p = stickslip.Params(duration_s=20.0).with_bit(noise_intensity=0.0, cutting_ripple_nm=0.0)
    tr = stickslip.simulate(p)
    u, T = tr.bit_relative_velocity_rad_s, tr.bit_torque_nm
    slip = ~tr.stuck & (np.abs(u) > 2 * p.bit.stick_band_rad_s)
    assert slip.sum() > 1000 and np.abs(u[slip]).min() < 1.0 and np.abs(u[slip]).max() > 10.0
    mu = (T[slip] - 5.0e3) / (4.0e5 * 0.22) * np.sign(u[slip])
    assert np.allclose(mu, mu2(u[slip]), rtol=1e-12, atol=0), np.max(np.abs(mu - mu2(u[slip])))
    # and at the hand-computed speeds (the nearest slipping samples; |dμ2/du| <= 0.081 s/rad)
    for u0, want in ((1.0, 0.2465912693766539), (2.0, 0.22487689993994278), (5.0, 0.2109998096884418)):
        j = np.argmin(np.abs(np.abs(u[slip]) - u0))
        assert abs(mu[j] - want) <= 0.081 * abs(abs(u[slip][j]) - u0) + 1e-12


def test_friction_noise_amplitude_is_sqrt_2_pi_S_over_dt():
    # a stiff, short string at 35 rad/s slips steadily (μ2 flat there), so the bit torque
    # minus its deterministic counterpart at the same seed is the noise ξ alone
    collar = stickslip.Section(length_m=50.0, outer_diameter_m=0.2286, inner_diameter_m=0.0762, n_elements=2)
    p = stickslip.Params(string=stickslip.DrillString(sections=(collar,)), rock_speed_rad_s=35.0, duration_s=100.0)
    assert p.dt_s == 0.002 and p.bit.noise_intensity == 15.0
    noisy = stickslip.simulate(p, seed=3)
    quiet = stickslip.simulate(p.with_bit(noise_intensity=0.0), seed=3)
    assert not noisy.stuck.any() and noisy.bit_relative_velocity_rad_s.min() > 30.0
    xi = noisy.bit_torque_nm - quiet.bit_torque_nm
    sigma = 217.08037636748028  # sqrt(2π · 15 / 0.002) N·m
    assert xi.std() == pytest.approx(sigma, rel=0.02)
    assert abs(xi.mean()) < 4 * sigma / math.sqrt(xi.size)
    assert abs(np.corrcoef(xi[1:], xi[:-1])[0, 1]) < 0.05  # white: independent from step to step


def _episode(cfg: EnvConfig, action, seed: int = 2, warm=None, noise_seed: int | None = None):
    env = DrillStringEnv(cfg)
    opts: dict[str, Any] = {"warm_action": np.asarray(action if warm is None else warm, float)}
    if noise_seed is not None:
        opts["noise_seed"] = noise_seed
    _, info0 = env.reset(seed=seed, options=opts)
    rows = []
    a = np.asarray(action, np.float32)
    while True:
        _, r, _, trunc, info = env.step(a)
        info["reward"] = r
        rows.append(info)
        if trunc:
            return info0, rows


def _col(rows, key):
    return np.array([r[key] for r in rows])


def test_rop_is_zero_when_stuck_and_depth_of_cut_times_bit_revolutions():
    # W = 400 kN held from the warm-up on: depth of cut 2 mm per revolution by eq. of RateOfPenetration
    cfg = EnvConfig(episode_s=10.0, warmup_s=10.0, metrics_start_s=0.0)
    a = (-0.6, 0.5)
    assert cfg.setpoints(a)[1] == 4.0e5
    _, rows = _episode(cfg, a)
    wob, rop, sf = _col(rows, "wob_n"), _col(rows, "rop_m_s"), _col(rows, "stuck_fraction")
    bit, surf = _col(rows, "bit_speed_rad_s"), _col(rows, "surface_speed_rad_s")
    assert np.allclose(wob, 4.0e5, rtol=1e-9)
    stuck = sf == 1.0
    assert stuck.sum() >= 10, "the setting should stick-slip"
    assert np.all(rop[stuck] == 0.0), rop[stuck]
    assert np.all(_col(rows, "bit_speed_min_rad_s") >= 0.0)
    assert np.allclose(rop, 2.0e-3 * bit / (2 * math.pi), rtol=1e-9, atol=1e-15)
    # where the bit is free and turns at another speed than the surface: a ROP from the surface speed fails
    free = sf == 0.0
    assert np.any(free & (np.abs(bit - surf) > 0.2 * surf))
    assert not np.allclose(rop[free], 2.0e-3 * surf[free] / (2 * math.pi), rtol=0.05)


def test_severity_index_uses_the_mean_not_the_median():
    # by hand: mean 2.5, median 0, span 10; mean 4, median 2, span 8
    assert metrics.severity([0.0, 0.0, 0.0, 10.0]) == (2.0, 4.0)
    assert metrics.severity([1.0, 2.0, 9.0]) == (1.0, 2.0)
    for start in (0.0, 2.0):
        cfg = EnvConfig(episode_s=6.0, warmup_s=10.0, metrics_start_s=start)
        _, rows = _episode(cfg, (-0.6, 0.5))
        w = rows[int(round(start / 0.1)):]  # the metrics window, whole intervals
        bit = _col(w, "bit_speed_rad_s")
        assert abs(np.median(bit) - bit.mean()) > 0.05 * bit.mean()
        span = _col(w, "bit_speed_max_rad_s").max() - _col(w, "bit_speed_min_rad_s").min()
        last = rows[-1]
        assert last["episode_bit_speed_mean_rad_s"] == pytest.approx(bit.mean(), rel=1e-12)
        assert last["episode_severity_index"] == pytest.approx(span / (2 * bit.mean()), rel=1e-12)
        assert last["episode_severity_index_range"] == pytest.approx(span / bit.mean(), rel=1e-12)
        assert last["episode_stick_fraction"] == pytest.approx(_col(w, "stuck_fraction").mean(), rel=1e-12)
        assert last["episode_mean_rop_m_s"] == pytest.approx(_col(w, "rop_m_s").mean(), rel=1e-12)


@pytest.mark.parametrize("tau, checks", [
    (1.0, {5: 257387.73611494663, 10: 352848.2235314231, 20: 445865.8867053549, 30: 480085.1726528544}),
    (2.0, {10: 257387.73611494663, 20: 352848.2235314231, 40: 445865.8867053549}),
])
def test_wob_follows_its_command_with_a_first_order_lag(tau, checks):
    # 100 kN held through the warm-up, then a step command to 500 kN: W(t) = 500k − 400k·exp(−t/τ)
    cfg = EnvConfig(episode_s=5.0, warmup_s=10.0, metrics_start_s=0.0, wob_time_constant_s=tau)
    info0, rows = _episode(cfg, (0.5, 1.0), warm=(0.5, -1.0))
    assert info0["wob_n"] == pytest.approx(1.0e5, rel=1e-6)
    wob = _col(rows, "wob_n")
    for k, want in checks.items():  # after k intervals of 0.1 s
        assert abs(wob[k - 1] - want) < 0.01 * 4.0e5, (k, wob[k - 1], want)
    assert np.all(np.diff(wob) > 0) and wob[-1] < 5.0e5


def test_each_drive_yields_to_a_rise_of_the_top_torque_with_the_right_sign():
    # the same warm-up (stiff PI) into smooth drilling at 13.8 rad/s, 100 kN; then WOB → 500 kN:
    # the top torque rises for 0.9 s before the bit first sticks
    speeds, torques = {}, {}
    for mode in stickslip.env.DRIVE_MODES:
        cfg = EnvConfig(episode_s=0.9, warmup_s=30.0, metrics_start_s=0.0, drive=stickslip.TopDrive(mode=mode))
        info0, rows = _episode(cfg, (0.8, 1.0), warm=(0.8, -1.0), noise_seed=0)
        speeds[mode] = _col(rows, "surface_speed_rad_s") - cfg.setpoints((0.8, 1.0))[0]
        torques[mode] = _col(rows, "surface_torque_nm") - info0["surface_torque_nm"]
        assert _col(rows, "stuck_fraction").max() == 0.0
        assert np.all(np.diff(torques[mode]) > 0) and torques[mode][-1] > 1000.0, mode
        assert np.all(speeds[mode] < 0), (mode, speeds[mode])  # more load: slower, never faster
    stiff = speeds["stiff_pi"]
    assert stiff[-1] > -0.5  # the stiff PI holds its set-point closely
    # the soft drives give way more, and the torque-following ones (set-point − k·torque/ζ) much more
    assert np.all(speeds["soft_speed"][3:] < stiff[3:]) and speeds["soft_speed"][-1] < stiff[-1] - 0.1
    for mode in ("z_torque", "torque_feedback"):
        assert np.all(speeds[mode][2:] < stiff[2:]), mode
        assert speeds[mode][-1] < stiff[-1] - 1.0, (mode, speeds[mode][-1], stiff[-1])


REWARD_TERMS = ("reward_rop", "reward_oscillation", "reward_stick", "reward_action_change", "reward_severity")


def test_reward_recomputed_term_by_term_from_info():
    w = stickslip.RewardWeights(rop=1.3, oscillation=0.7, stick=2.1, action_change=0.37)
    cfg = EnvConfig(episode_s=6.0, warmup_s=10.0, metrics_start_s=0.0, reward=w)
    missing = [k for k in REWARD_TERMS if k not in INFO_KEYS]
    assert not missing, (
        f"lead-side (issue 9 (a)): the per-step info lacks the reward terms {missing}; "
        f"INFO_KEYS = {INFO_KEYS}"
    )
    r = cfg.rop
    # ROP at the largest WOB and speed, from the RateOfPenetration fields: 6.366e-3 m/s for the defaults
    rop_max = (r.depth_of_cut_ref_m * (cfg.wob_max_n - r.wob_threshold_n) / (r.wob_ref_n - r.wob_threshold_n)
               * cfg.speed_max_rad_s / (2 * math.pi))
    assert rop_max == pytest.approx(0.006366197723675814, rel=1e-15)
    env = DrillStringEnv(cfg)
    _, info = env.reset(seed=4, options={"warm_action": [-0.6, 0.5]})
    prev = np.asarray(info["warm_action"], float)
    acts = random_actions(8, 60)
    acts[:20] = (-0.6, 0.5)  # first in stick-slip (stuck intervals), then random settings
    n_stuck = 0
    for t, a in enumerate(acts):
        obs, reward, _, _, info = env.step(a)
        a64 = a.astype(np.float64)
        terms = {k: info[k] for k in REWARD_TERMS}
        assert reward == pytest.approx(sum(terms.values()), rel=1e-12, abs=1e-12), (t, reward, terms)
        assert terms["reward_rop"] == pytest.approx(w.rop * info["rop_m_s"] / rop_max, rel=1e-9, abs=1e-12), t
        assert terms["reward_stick"] == pytest.approx(-w.stick * info["stuck_fraction"], rel=1e-12, abs=1e-12), t
        assert terms["reward_action_change"] == pytest.approx(-w.action_change * float(np.sum((a64 - prev) ** 2)),
                                                              rel=1e-9, abs=1e-12), t
        # −w·mean|Ω_bit − Ω_surface|/speed_max over the FE steps lies between −w·|mean difference|/speed_max
        # (Jensen) and −w·(largest possible difference in the interval)/speed_max
        near = abs(info["bit_speed_rad_s"] - info["surface_speed_rad_s"])
        s_min, s_max = obs[1] * cfg.speed_max_rad_s, obs[2] * cfg.speed_max_rad_s  # the interval's surface min, max
        far = max(info["bit_speed_max_rad_s"] - s_min, s_max - info["bit_speed_min_rad_s"]) + 1e-4
        osc = terms["reward_oscillation"]
        assert osc <= -w.oscillation * near / cfg.speed_max_rad_s + 1e-12, (t, osc, near)
        assert osc >= -w.oscillation * far / cfg.speed_max_rad_s - 1e-12, (t, osc, far)
        n_stuck += info["stuck_fraction"] > 0.5
        prev = a64
    assert n_stuck >= 3  # the stick term was exercised
