"""Hardening (issue 9): the Python side.

* The native vector env in each Gymnasium autoreset mode (NEXT_STEP, SAME_STEP,
  DISABLED) equals ``SyncVectorEnv`` of the single env bit for bit, reached
  through ``gymnasium.make_vec(..., autoreset_mode=...)`` too; only action batches
  of shape ``(num_envs, 2)`` are taken (vector env and SB3 adapter); the SB3
  adapter refuses to step before ``reset()``.
* Saved models load weights-only: nothing in a model file is unpickled.
* Physics pinned to independent numbers (hand-written equations with the
  default constants, never the code's own helpers): the kinetic friction law,
  the noise amplitude, ROP (zero when stuck, depth of cut × bit revolutions),
  the severity index, the reward term by term, the drives' reaction to torque,
  the WOB lag.
* Property-based tests (hypothesis): every numeric field of EnvConfig / Params
  over wide ranges and wrong types must either raise ValueError/TypeError naming
  the field or run with finite outputs; wrong-shaped actions are refused and
  leave the env untouched. The config properties run in a child process, so an
  abort (or a Rust panic that aborts) is reported with the example that caused it.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import stickslip
from stickslip import DrillStringEnv, EnvConfig, metrics
from stickslip.env import EPISODE_KEYS, INFO_KEYS
from stickslip.sb3 import DrillStringVecEnv
from stickslip.vector import DrillStringVectorEnv

ID = stickslip.ENV_ID
ROOT = Path(__file__).resolve().parents[1]
#: 1 s episodes of 10 steps after a 0.5 s warm-up.
TINY = dict(episode_s=1.0, warmup_s=0.5, metrics_start_s=0.0, control_interval_s=0.1)
TINY_STEPS = 10


def make_tiny_env() -> DrillStringEnv:
    return DrillStringEnv(**TINY)


def random_actions(seed: int, *shape: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1.0, 1.0, (*shape, 2)).astype(np.float32)


# ---------------------------------------------------------------- vector env: autoreset modes


def assert_same(a: Any, b: Any, where: str) -> None:
    """Deep equality of Gymnasium vector infos: dicts (same keys), arrays (same shape,
    dtype kind and every element, NaN/inf included), object arrays element by element."""
    if isinstance(a, dict) or isinstance(b, dict):
        assert isinstance(a, dict) and isinstance(b, dict), where
        assert set(a) == set(b), f"{where}: keys differ: only native {sorted(set(a) - set(b))}, only sync {sorted(set(b) - set(a))}"
        for k in a:
            assert_same(a[k], b[k], f"{where}[{k!r}]")
        return
    if isinstance(a, (tuple, list)) or isinstance(b, (tuple, list)):
        assert isinstance(a, (tuple, list)) and isinstance(b, (tuple, list)) and len(a) == len(b), where
        for i, (u, v) in enumerate(zip(a, b)):
            assert_same(u, v, f"{where}[{i}]")
        return
    x, y = np.asarray(a), np.asarray(b)
    assert x.shape == y.shape, f"{where}: shape {x.shape} != {y.shape}"
    if x.dtype == object or y.dtype == object:
        assert x.dtype == y.dtype == object, where
        for i, (u, v) in enumerate(zip(x.ravel(), y.ravel())):
            if u is None or v is None:
                assert u is None and v is None, f"{where}[{i}]"
            else:
                assert_same(u, v, f"{where}[{i}]")
        return
    assert x.dtype.kind == y.dtype.kind, f"{where}: dtype {x.dtype} != {y.dtype}"
    assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), f"{where}: {x} != {y}"


def assert_reset_equal(nat: tuple, syn: tuple, where: str) -> None:
    assert_same(nat[0], syn[0], f"{where} obs")
    assert_same(nat[1], syn[1], f"{where} infos")


def assert_steps_equal(nat: tuple, syn: tuple, where: str) -> None:
    for name, x, y in zip(("obs", "reward", "terminated", "truncated"), nat[:4], syn[:4]):
        assert_same(x, y, f"{where} {name}")
    assert_same(nat[4], syn[4], f"{where} infos")


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_autoreset_modes_equal_sync_vector_env_bit_for_bit(mode):
    # 3 envs, one restarted by reset_mask mid-episode so the episodes end at different steps
    n, T = 3, 3 * TINY_STEPS + 7
    acts = random_actions(1, T, n)
    native = DrillStringVectorEnv(n, autoreset_mode=mode, **TINY)
    sync = gym.vector.SyncVectorEnv([make_tiny_env] * n, autoreset_mode=mode)
    assert native.metadata["autoreset_mode"] == mode == native.autoreset_mode
    assert DrillStringVectorEnv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP  # the class is untouched
    assert_reset_equal(native.reset(seed=7), sync.reset(seed=7), "reset")
    n_final = 0
    for t in range(T):
        if t == 4:
            mask = np.array([False, True, False])
            r1 = native.reset(seed=[None, 100, None], options={"reset_mask": mask})
            r2 = sync.reset(seed=[None, 100, None], options={"reset_mask": mask.copy()})
            assert_reset_equal(r1, r2, "masked reset")
        nat, syn = native.step(acts[t]), sync.step(acts[t])
        assert_steps_equal(nat, syn, f"{mode.name} step {t}")
        if mode == AutoresetMode.SAME_STEP and nat[3].any():
            n_final += int(nat[3].sum())
            fi = nat[4]["final_info"]
            assert set("episode_" + k for k in EPISODE_KEYS) <= set(fi)
            assert "episode_severity_index" not in nat[4]  # the episode metrics are in final_info only
            for i in np.flatnonzero(nat[3]):
                assert nat[4]["final_obs"][i].shape == (10,) and nat[4]["_warm_action"][i]
    if mode == AutoresetMode.SAME_STEP:
        assert n_final == 3 * n  # envs 0, 2 end at steps 9, 19, 29; env 1 (restarted at 4) at 13, 23, 33
    native.close()
    sync.close()


def test_disabled_autoreset_equals_sync_vector_env_and_refuses_to_step_an_ended_env():
    n, T = 3, 3 * TINY_STEPS + 5
    acts = random_actions(2, T, n)
    native = DrillStringVectorEnv(n, autoreset_mode="Disabled", **TINY)
    sync = gym.vector.SyncVectorEnv([make_tiny_env] * n, autoreset_mode=AutoresetMode.DISABLED)
    assert native.metadata["autoreset_mode"] == AutoresetMode.DISABLED
    assert_reset_equal(native.reset(seed=3), sync.reset(seed=3), "reset")
    # restart env 2 at step 3 so that it ends later than the others
    done = np.zeros(n, np.bool_)
    resets = []
    for t in range(T):
        if t == 3:
            m = np.array([False, False, True])
            assert_reset_equal(native.reset(options={"reset_mask": m}), sync.reset(options={"reset_mask": m.copy()}), "t3")
        if done.any():
            # stepping an ended env without reset: SyncVectorEnv asserts (after stepping the envs
            # before it), ours refuses before anything changes and says what to do
            with pytest.raises(RuntimeError, match=r"have ended their episode and autoreset_mode is DISABLED.*reset_mask"):
                native.step(acts[t])
            seeds = [50 + i if d else None for i, d in enumerate(done)]
            r1 = native.reset(seed=seeds, options={"reset_mask": done.copy()})
            r2 = sync.reset(seed=seeds, options={"reset_mask": done.copy()})
            assert_reset_equal(r1, r2, f"reset_mask at {t}")
            assert r1[1]["_warm_action"].tolist() == done.tolist()
            resets.append((t, done.tolist()))
        nat, syn = native.step(acts[t]), sync.step(acts[t])
        assert_steps_equal(nat, syn, f"DISABLED step {t}")
        assert "final_obs" not in nat[4]
        done = nat[3] | nat[2]
    a, b = [True, True, False], [False, False, True]
    assert resets == [(10, a), (13, b), (20, a), (23, b), (30, a), (33, b)]
    native.close()
    sync.close()


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP, AutoresetMode.DISABLED,
                                  "NextStep", "SameStep", "Disabled", "SAME_STEP"])
def test_make_vec_accepts_autoreset_mode(mode):
    venv = gym.make_vec(ID, num_envs=2, autoreset_mode=mode, **TINY)
    assert type(venv) is DrillStringVectorEnv
    want = mode if isinstance(mode, AutoresetMode) else {"NextStep": AutoresetMode.NEXT_STEP,
                                                         "SameStep": AutoresetMode.SAME_STEP,
                                                         "SAME_STEP": AutoresetMode.SAME_STEP,
                                                         "Disabled": AutoresetMode.DISABLED}[mode]
    assert venv.metadata["autoreset_mode"] == want
    venv.reset(seed=0)
    venv.step(np.zeros((2, 2), np.float32))
    venv.close()


@pytest.mark.parametrize("mode", ["next_step", "", 3, None, True, AutoresetMode])
def test_unknown_autoreset_mode_is_refused_naming_the_allowed_ones(mode):
    with pytest.raises(ValueError, match=r"autoreset_mode = .* is invalid: must be one of .*NEXT_STEP.*SAME_STEP.*DISABLED"):
        DrillStringVectorEnv(2, autoreset_mode=mode, **TINY)
    with pytest.raises(ValueError, match=r"autoreset_mode"):
        gym.make_vec(ID, num_envs=2, autoreset_mode=mode, **TINY)


# ---------------------------------------------------------------- action shapes, step before reset


BAD_SHAPES_3 = [(2, 3), (6,), (3,), (3, 2, 1), (1, 3, 2), (3, 1), (3, 3), (), (0, 2), (4, 2)]


def _bad_actions(shape: tuple[int, ...]) -> np.ndarray:
    return np.random.default_rng(0).uniform(-1, 1, shape).astype(np.float32)


@pytest.mark.parametrize("shape", BAD_SHAPES_3)
def test_vector_env_refuses_every_action_shape_but_num_envs_by_2(shape):
    venv = DrillStringVectorEnv(3, **TINY)
    twin = DrillStringVectorEnv(3, **TINY)
    venv.reset(seed=5)
    twin.reset(seed=5)
    with pytest.raises(ValueError, match=r"shape .* expected \(num_envs, 2\) = \(3, 2\)"):
        venv.step(_bad_actions(shape))
    # nothing happened: the next good step equals that of a twin that never saw the bad batch
    a = random_actions(3, 3)
    assert_same(venv.step(a), twin.step(a), "after the refused batch")


@pytest.mark.parametrize("shape", BAD_SHAPES_3)
def test_sb3_adapter_refuses_every_action_shape_but_num_envs_by_2(shape):
    venv = DrillStringVecEnv(3, **TINY)
    twin = DrillStringVecEnv(3, **TINY)
    venv.seed(5)
    twin.seed(5)
    venv.reset()
    twin.reset()
    with pytest.raises(ValueError, match=r"shape .* expected \(num_envs, 2\) = \(3, 2\)"):
        venv.step(_bad_actions(shape))
    a = random_actions(3, 3)
    o1, r1, d1, _ = venv.step(a)
    o2, r2, d2, _ = twin.step(a)
    assert np.array_equal(o1, o2) and np.array_equal(r1, r2) and np.array_equal(d1, d2)


def test_transposed_and_flattened_batches_were_the_silent_failure():
    # the old adapter reshaped (2, n) and (2n,) into (n, 2): a row per env is now required
    venv = DrillStringVecEnv(4, **TINY)
    venv.reset()
    good = random_actions(4, 4)
    for bad in (good.T.copy(), good.ravel(), good.T.ravel()):
        with pytest.raises(ValueError, match="shape"):
            venv.step(bad)
    with pytest.raises(ValueError, match="dtype"):
        venv.step(np.array([["a", "b"]] * 4))
    venv.step(good.astype(np.float64))  # any real dtype of the right shape is fine
    venv.step(good.tolist())


def test_sb3_adapter_step_before_reset_raises_like_the_single_env():
    venv = DrillStringVecEnv(2, **TINY)
    with pytest.raises(RuntimeError, match=r"reset\(\) before step\(\)"):
        venv.step(np.zeros((2, 2), np.float32))
    with pytest.raises(RuntimeError, match=r"reset\(\) before step\(\)"):
        venv.step_async(np.zeros((2, 2), np.float32))
    with pytest.raises(RuntimeError, match="reset"):
        DrillStringEnv(**TINY).step(np.zeros(2, np.float32))
    venv.reset()
    venv.step(np.zeros((2, 2), np.float32))
    venv.close()
    with pytest.raises(RuntimeError, match=r"reset\(\) before step\(\)"):
        venv.step(np.zeros((2, 2), np.float32))


def test_stick_slip_map_refuses_bad_grid_sizes():
    from stickslip.vector import stick_slip_map

    for kw in ({"n_speed": 0}, {"n_wob": 2.5}, {"n_speed": True}, {"n_wob": 10**6}, {"seed": -1}):
        with pytest.raises(ValueError, match=next(iter(kw))):
            stick_slip_map(EnvConfig(**TINY), **kw)
    with pytest.raises(ValueError, match="config"):
        stick_slip_map("not a config")  # type: ignore[arg-type]


# ---------------------------------------------------------------- untrusted models: weights-only loading


class _Payload:
    """Unpickling this creates a marker file: stands for arbitrary code in a model file."""

    def __init__(self, marker: Path) -> None:
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _saved_model(tmp_path: Path, algo: str, policy_kwargs: Any = None) -> Path:
    import torch

    import stickslip.training.train as tr

    torch.set_num_threads(1)
    hp = tr.load_hyperparams(ROOT / "envs/stickslip/training/configs" / f"{algo}.yaml")  # the real configs' policies
    if policy_kwargs is not None:
        hp["policy_kwargs"] = policy_kwargs
    hp.pop("buffer_size", None)
    if algo == "sac":
        hp["buffer_size"] = 100
    env = DrillStringVecEnv(2, **TINY)
    model = tr.make_model(algo, hp, env, seed=3, tb=None)
    path = tmp_path / f"{algo}.zip"
    model.save(path)
    return path


def _rewrite_zip(src: Path, dst: Path, replace: dict[str, bytes]) -> None:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            zout.writestr(item, replace.get(item.filename, zin.read(item.filename)))


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_weights_only_load_predicts_exactly_as_sb3_load(tmp_path, algo):
    from stable_baselines3 import PPO, SAC

    import stickslip.training.evaluate as ev

    path = _saved_model(tmp_path, algo)
    name, policy = ev.load_agent(path)
    assert name == algo
    ref = {"ppo": PPO, "sac": SAC}[algo].load(str(path), device="cpu")
    obs = np.random.default_rng(4).uniform(-3, 3, (64, 10)).astype(np.float32)
    a, _ = policy.predict(obs, deterministic=True)
    b, _ = ref.predict(obs, deterministic=True)
    assert a.shape == (64, 2) and np.array_equal(a, b)
    # and with allow_pickle, SB3's own load
    name2, model = ev.load_agent(path, allow_pickle=True)
    assert name2 == algo and np.array_equal(model.predict(obs, deterministic=True)[0], b)


def test_weights_only_load_never_unpickles_the_model_data(tmp_path):
    import base64

    import cloudpickle

    import stickslip.training.evaluate as ev

    path = _saved_model(tmp_path, "ppo")
    marker = tmp_path / "pwned"
    with zipfile.ZipFile(path) as z:
        data = json.loads(z.read("data"))
    evil = base64.b64encode(cloudpickle.dumps(_Payload(marker))).decode()
    for key in ("policy_class", "observation_space", "action_space", "lr_schedule", "clip_range"):
        data[key][":serialized:"] = evil
    bad = tmp_path / "evil.zip"
    _rewrite_zip(path, bad, {"data": json.dumps(data).encode()})
    name, policy = ev.load_agent(bad)  # still loads: the pickles are never read
    assert name == "ppo" and not marker.exists()
    obs = np.zeros((3, 10), np.float32)
    assert np.array_equal(policy.predict(obs, deterministic=True)[0], ev.load_agent(path)[1].predict(obs, deterministic=True)[0])
    # the payload is real: SB3's full load runs it (this is why a model file is code)
    try:
        ev.load_agent(bad, allow_pickle=True)
    except Exception:  # noqa: BLE001 (the payload is not a policy class; the damage is done anyway)
        pass
    assert marker.exists()


def test_weights_only_load_refuses_a_pickle_in_the_weights(tmp_path):
    import io

    import torch

    import stickslip.training.evaluate as ev

    path = _saved_model(tmp_path, "sac")
    marker = tmp_path / "pwned"
    buf = io.BytesIO()
    torch.save({"actor.latent_pi.0.weight": _Payload(marker)}, buf)
    bad = tmp_path / "evil.zip"
    _rewrite_zip(path, bad, {"policy.pth": buf.getvalue()})
    with pytest.raises(ValueError, match=r"policy.pth could not be loaded weights-only"):
        ev.load_agent(bad)
    assert not marker.exists()


def test_weights_only_load_refuses_pickled_policy_kwargs_and_foreign_files(tmp_path):
    import stickslip.training.evaluate as ev

    path = _saved_model(tmp_path, "ppo", "dict(net_arch=[8, 8], activation_fn=nn.Tanh)")
    with pytest.raises(ValueError, match=r"policy_kwargs are pickled.*--allow-pickle"):
        ev.load_agent(path)
    assert ev.load_agent(path, allow_pickle=True)[0] == "ppo"  # trusted: SB3's load
    junk = tmp_path / "junk.zip"
    junk.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a zip"):
        ev.load_agent(junk)
    empty = tmp_path / "empty.zip"
    with zipfile.ZipFile(empty, "w") as z:
        z.writestr("hello.txt", "hi")
    with pytest.raises(ValueError, match="not an SB3 model"):
        ev.load_agent(empty)
    good = _saved_model(tmp_path, "sac")
    with zipfile.ZipFile(good) as z:
        data = json.loads(z.read("data"))
    data["observation_space"]["_shape"] = [5]
    other = tmp_path / "other.zip"
    _rewrite_zip(good, other, {"data": json.dumps(data).encode()})
    with pytest.raises(ValueError, match="not a model of a stickslip environment"):
        ev.load_agent(other)
    with pytest.raises(FileNotFoundError):
        ev.load_agent(tmp_path / "missing.zip")


def test_docs_and_help_say_a_model_file_is_code():
    import stickslip.training.evaluate as ev

    r = subprocess.run([sys.executable, "-m", "stickslip.training.evaluate", "--help"], capture_output=True, text=True,
                       cwd=ROOT, timeout=120)
    assert r.returncode == 0, r.stderr
    text = " ".join(r.stdout.split())
    assert "A model file is code" in text and "pickles" in text and "only model files you trust" in text
    assert "--allow-pickle" in text and "weights_only=True" in text
    doc = " ".join(ev.__doc__.split())
    assert "A model file is code." in doc and "Load only model files you trust" in doc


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


REWARD_TERMS = ("reward_rop", "reward_oscillation", "reward_stick", "reward_action_change")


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


# ---------------------------------------------------------------- property-based: configs and actions
#
# Every field of EnvConfig (with its TopDrive, RateOfPenetration, RewardWeights, BitRock,
# DrillString and Section) and of Params, over wide ranges, extremes and wrong types: the
# result must be a ValueError/TypeError naming the field, or a short run with finite numbers.
# Each property runs in a child process (one per property, not per example), so that an
# abort is reported with the example that caused it instead of killing the test run.

#: FE steps × elements above which an accepted config is only constructed, not run.
RUN_BUDGET = 3.0e6


def _field_targets(kind: str) -> list[str]:
    from stickslip.env import RateOfPenetration, RewardWeights, TopDrive

    out: list[str] = []

    def add(prefix: str, cls: type, skip: tuple[str, ...] = ()) -> None:
        out.extend(prefix + f.name for f in dataclasses.fields(cls) if f.name not in skip)

    nested = ("string", "bit", "drive", "rop", "reward")
    if kind == "env":
        add("", EnvConfig, nested)
        add("drive.", TopDrive)
        add("rop.", RateOfPenetration)
        add("reward.", RewardWeights)
    else:
        add("", stickslip.Params, ("string", "bit"))
    add("bit.", stickslip.BitRock)
    add("string.", stickslip.DrillString, ("sections",))
    add("string.sections[0].", stickslip.Section)
    return out


def _build(kind: str, target: str, value: Any):
    """The EnvConfig (kind "env", on TINY) or Params (0.5 s) with ``target`` set to ``value``."""
    base: Any = EnvConfig(**TINY) if kind == "env" else stickslip.Params(duration_s=0.5)
    parts = target.split(".")
    if len(parts) == 1:
        return dataclasses.replace(base, **{target: value})
    if parts[0] == "string" and parts[1] == "sections[0]":
        s0, *rest = base.string.sections
        sec = dataclasses.replace(s0, **{parts[2]: value})
        return dataclasses.replace(base, string=dataclasses.replace(base.string, sections=(sec, *rest)))
    sub = dataclasses.replace(getattr(base, parts[0]), **{parts[1]: value})
    return dataclasses.replace(base, **{parts[0]: sub})


def _default_of(kind: str, target: str) -> Any:
    obj: Any = EnvConfig(**TINY) if kind == "env" else stickslip.Params(duration_s=0.5)
    for part in target.split("."):
        obj = obj.sections[0] if part == "sections[0]" else getattr(obj, part)
    return obj


def _cost(kind: str, obj: Any) -> float:
    n_el = sum(s.n_elements for s in obj.string.sections)
    if kind == "env":
        return (obj.warmup_s + 5 * obj.control_interval_s) / obj.dt_s * n_el
    return obj.duration_s / obj.dt_s * n_el


def _names_it(e: Exception, leaf: str) -> bool:
    """The message names the field, or it is the stability limit of the time step (any
    field of the string can move it; the message then names dt_s and the limit)."""
    m = str(e)
    return leaf in m or ("dt_s" in m and "unstable" in m and "2/omega_max" in m)


def _check_field(kind: str, target: str, value: Any) -> None:
    """The property itself (runs in the child process)."""
    leaf = target.split(".")[-1]
    what = f"{kind} {target} = {value!r}"
    try:
        obj = _build(kind, target, value)
    except (ValueError, TypeError) as e:
        assert _names_it(e, leaf), f"{what}: {type(e).__name__} does not name the field {leaf!r}: {e}"
        return
    except Exception as e:  # noqa: BLE001
        raise AssertionError(f"{what}: construction raised {type(e).__name__} (not ValueError/TypeError): {e}") from e
    default = _default_of(kind, target)
    if isinstance(default, bool):
        if not isinstance(value, (bool, np.bool_)):
            raise AssertionError(f"{what}: a bool field accepted a {type(value).__name__}")
    elif isinstance(value, (bool, np.bool_)) or isinstance(value, str) and not isinstance(default, str):
        raise AssertionError(f"{what}: accepted a {type(value).__name__} (must raise TypeError/ValueError naming {leaf!r})")
    if not _cost(kind, obj) <= RUN_BUDGET:
        return  # accepted and well-formed, but too long a run for a test
    try:
        if kind == "env":
            env = DrillStringEnv(obj)
            obs, info = env.reset(seed=0)
            outs = [(obs, 0.0, info)]
            rng = np.random.default_rng(0)
            for _ in range(5):
                obs, r, _, trunc, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
                outs.append((obs, r, info))
                if trunc:
                    break
        else:
            tr = stickslip.simulate(obj)
    except (ValueError, TypeError) as e:
        assert _names_it(e, leaf), f"{what}: accepted, then {type(e).__name__} at run time not naming {leaf!r}: {e}"
        return
    except Exception as e:  # noqa: BLE001
        raise AssertionError(f"{what}: accepted, then the run raised {type(e).__name__}: {e}") from e
    if kind == "env":
        for obs, r, info in outs:
            # MSE is +inf where the bit did not advance, the severity index where the bit's mean
            # speed over the episode is not positive (both documented); everything else finite
            not_turning = info.get("episode_bit_speed_mean_rad_s", 1.0) <= 0.0
            bad = [k for k, v in info.items() if np.ndim(v) == 0 and not isinstance(v, str) and not (
                np.isfinite(v) or k.endswith("mse_pa") and v == np.inf
                or not_turning and k.startswith("episode_severity_index") and v == np.inf)]
            assert np.all(np.isfinite(obs)) and np.isfinite(r) and not bad, (
                f"{what}: accepted, and the env returned non-finite numbers: info {[(k, info[k]) for k in bad]}, "
                f"reward {r}, obs {obs}")
    else:
        arrays = {k: getattr(tr, k) for k in ("t_s", "bit_displacement_rad", "bit_relative_velocity_rad_s",
                                             "bit_torque_nm", "surface_torque_nm")}
        bad = [k for k, v in arrays.items() if not np.all(np.isfinite(v))]
        assert not bad, f"{what}: accepted, and simulate() returned non-finite {bad}"


SPECIAL_VALUES: list[Any] = [
    5e-324, 1e-300, 1e-9, 0.0, -0.0, -1.0, -1e300, 0.5, 2.0, 100.0, 1e9, 1e30, 1e300,
    math.nan, math.inf, -math.inf, 10**30, -(10**30), 0, 1, 3,
    "1.0", "abc", "", True, False, None, [1.0], {"a": 1}, 1 + 2j, (0.1, 0.2), (math.nan, 1.0),
    "full", "surface", "paper", "karnopp", "stiff_pi", "z_torque",
]


def _values():
    from hypothesis import strategies as st

    return st.one_of(
        st.floats(allow_nan=True, allow_infinity=True),
        st.floats(min_value=-1e3, max_value=1e3),
        st.floats(min_value=0.0, max_value=5.0),
        st.integers(min_value=-(10**6), max_value=10**6),
        st.tuples(st.floats(allow_nan=True), st.floats(allow_nan=True)),
        st.text(max_size=5),
    )


def _checker(kind: str, target: str):
    def check(value: Any) -> None:
        print(f"EXAMPLE {kind} {target} = {value!r}", file=sys.stderr, flush=True)
        _check_field(kind, target, value)

    return check


def _run_property(kind: str, max_examples: int) -> None:
    """The hypothesis tests (called in the child process): for every field, the special values
    as explicit examples and ``max_examples`` drawn ones; prints each example to stderr before
    running it and raises listing every field that has a failing example."""
    from hypothesis import HealthCheck, example, given, settings

    failures = []
    for target in _field_targets(kind):
        prop = given(_values())(_checker(kind, target))
        for v in SPECIAL_VALUES:
            prop = example(v)(prop)
        prop = settings(max_examples=max_examples, deadline=None, database=None, derandomize=True,
                        suppress_health_check=list(HealthCheck), report_multiple_bugs=False)(prop)
        try:
            prop()
        except Exception as e:  # noqa: BLE001 (collected, reported together)
            failures.append(str(e).splitlines()[0] if str(e) else repr(e))
    if failures:
        raise AssertionError(f"{len(failures)} fields with a failing example:\n" + "\n".join(failures))


def _run_child(kind: str, max_examples: int) -> None:
    code = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        import test_hardening as t
        t._run_property({kind!r}, {max_examples})
    """)
    env = dict(os.environ, RAYON_NUM_THREADS="1", PYTHONHASHSEED="0")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=900, cwd=ROOT, env=env)
    last = [ln for ln in r.stderr.splitlines() if ln.startswith("EXAMPLE ")]
    if r.returncode < 0 or r.returncode in (134, 139):
        raise AssertionError(f"lead-side: the process died (return code {r.returncode}) on "
                             f"{last[-1] if last else '?'}\n{r.stderr[-3000:]}")
    tail = "\n".join(ln for ln in r.stderr.splitlines() if not ln.startswith("EXAMPLE "))[-8000:]
    assert r.returncode == 0, f"property {kind} failed (lead-side unless the message says otherwise):\n{tail}"


def test_every_env_config_field_is_refused_by_name_or_runs_finite():
    pytest.importorskip("hypothesis")
    _run_child("env", 30)


def test_every_params_field_is_refused_by_name_or_runs_finite():
    pytest.importorskip("hypothesis")
    _run_child("params", 30)


def test_wrong_shaped_actions_are_refused_and_leave_the_env_untouched():
    pytest.importorskip("hypothesis")
    from hypothesis import given, settings
    from hypothesis import strategies as st
    from hypothesis.extra import numpy as hnp

    n = 3
    venv = DrillStringVectorEnv(n, **TINY)
    sb3 = DrillStringVecEnv(n, **TINY)

    @settings(max_examples=60, deadline=None, database=None, derandomize=True)
    @given(hnp.array_shapes(min_dims=0, max_dims=4, min_side=0, max_side=7),
           st.sampled_from([np.float32, np.float64, np.int64]))
    def prop(shape, dtype):
        if shape == (n, 2):
            return
        bad = np.ones(shape, dtype)
        venv.reset(seed=1)
        with pytest.raises(ValueError, match=r"shape"):
            venv.step(bad)
        sb3.seed(1)
        sb3.reset()
        with pytest.raises(ValueError, match=r"shape"):
            sb3.step(bad)
        # untouched: the next good step is that of a fresh reset with the same seed
        a = np.full((n, 2), 0.25, np.float32)
        o1 = venv.step(a)[0]
        o2 = sb3.step(a)[0]
        fresh = DrillStringVectorEnv(n, **TINY)
        fresh.reset(seed=1)
        assert np.array_equal(o1, fresh.step(a)[0]) and np.array_equal(o1, o2)

    prop()


def test_sizes_that_would_exhaust_memory_are_refused_by_name_not_aborted():
    # in a child with a 4 GB address-space limit: an attempted allocation would abort it
    code = textwrap.dedent("""
        import resource
        resource.setrlimit(resource.RLIMIT_AS, (4 << 30, 4 << 30))
        import stickslip as ss
        from stickslip.vector import DrillStringVectorEnv
        fine = ss.DrillString(sections=(ss.Section(length_m=1000.0, outer_diameter_m=0.127,
                                                   inner_diameter_m=0.095, n_elements=100000),))
        cases = {
            "num_envs": lambda: DrillStringVectorEnv(1000000, string=fine, dt_s=1e-6),
            "record_every": lambda: ss.monte_carlo(ss.Params(string=fine, dt_s=1e-6, duration_s=1000.0),
                                                    n_samples=10**8, seed=0, record_every=1),
            "n_samples": lambda: ss.monte_carlo(ss.Params(duration_s=1.0), n_samples=10**12, seed=0),
            "duration_s": lambda: ss.simulate(ss.Params(duration_s=1e300)),
        }
        for name, f in cases.items():
            try:
                f()
                print(name, "ACCEPTED")
            except (ValueError, TypeError, MemoryError) as e:
                print(name, type(e).__name__, str(e).replace("\\n", " "))
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=ROOT,
                       env=dict(os.environ, RAYON_NUM_THREADS="1"))
    assert r.returncode == 0, f"lead-side: the process died (return code {r.returncode}):\n{r.stdout}\n{r.stderr[-3000:]}"
    lines = dict(ln.split(" ", 1) for ln in r.stdout.splitlines())
    for name, msg in lines.items():
        assert "ACCEPTED" not in msg and name in msg, (name, msg)
    assert len(lines) == 4


@pytest.mark.parametrize("kw", [{"num_envs": v} for v in (0, -1, 2.5, "2", True, None, 10**7)]
                         + [{"max_episode_steps": v} for v in (0, -1, 2.5, "3", True)])
def test_vector_constructors_name_the_bad_argument(kw):
    name = next(iter(kw))
    for cls in (DrillStringVectorEnv, DrillStringVecEnv):
        if cls is DrillStringVecEnv and name == "max_episode_steps":
            continue
        args = dict(num_envs=2, **TINY)
        args.update(kw)
        with pytest.raises((ValueError, TypeError), match=name):
            cls(**args)
