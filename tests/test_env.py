"""The Gymnasium environment ``stickslip/DrillString-v0`` (issue 3).

Registration, both env checkers, spaces and episode structure, determinism,
native vector env = single envs bit for bit (Gymnasium NEXT_STEP autoreset and
SB3 same-step reset), infos, short real PPO/SAC runs, pickling and
SubprocVecEnv (spawn, forkserver), rendering, bad input, the observation
variants, the drive modes and friction randomisation.

"""

from __future__ import annotations

import dataclasses
import math
import pickle
import re
import subprocess
import sys
import textwrap
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.vector import AutoresetMode

import stickslip
from stickslip import DrillStringEnv, EnvConfig, RewardWeights, TopDrive
from stickslip.env import DRIVE_MODES, EPISODE_KEYS, INFO_KEYS, OBS_BOUND, draw_reset
from stickslip.sb3 import DrillStringVecEnv
from stickslip.vector import DrillStringVectorEnv

ID = stickslip.ENV_ID
#: A short configuration: 5 s warm-up, 5 s = 50-step episodes.
FAST = dict(episode_s=5.0, warmup_s=5.0, metrics_start_s=0.0)
FAST_STEPS = 50
EPISODE_INFO = tuple("episode_" + k for k in EPISODE_KEYS)


# ---------------------------------------------------------------- helpers


def make_fast_env() -> DrillStringEnv:
    """Module-level (picklable) factory for SubprocVecEnv."""
    return DrillStringEnv(**FAST)


def random_actions(seed: int, *shape: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1.0, 1.0, (*shape, 2)).astype(np.float32)


def rollout(env, seed, actions, options=None):
    """Reset with ``seed`` and step through ``actions`` (stops at the episode end).

    Returns (obs [T+1, d], rewards [T], infos [T+1] with the reset info first, flags [T, 2])."""
    o, info = env.reset(seed=seed, options=options)
    obs, rew, infos, flags = [o], [], [info], []
    for a in actions:
        o, r, term, trunc, info = env.step(a)
        obs.append(o)
        rew.append(r)
        infos.append(info)
        flags.append((term, trunc))
        if term or trunc:
            break
    return np.array(obs), np.array(rew), infos, np.array(flags)


def assert_infos_equal(a: list[dict], b: list[dict]) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert x.keys() == y.keys()
        for k in x:
            assert np.array_equal(np.asarray(x[k]), np.asarray(y[k])), k


def no_warnings(fn, *args, **kwargs):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fn(*args, **kwargs)
    assert [f"{w.category.__name__}: {w.message}" for w in caught] == []


def run_python(code: str, env: dict | None = None) -> str:
    import os

    full_env = dict(os.environ)
    full_env.update(env or {})
    r = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=120, env=full_env
    )
    assert r.returncode == 0, r.stderr
    return r.stdout


# ---------------------------------------------------------------- 1. registration


def test_registered_on_import_with_time_limit_and_vector_entry_point():
    spec = gym.spec(ID)
    assert spec.entry_point == "stickslip.env:DrillStringEnv"
    assert spec.vector_entry_point == "stickslip.vector:DrillStringVectorEnv"
    assert spec.max_episode_steps == EnvConfig().max_episode_steps == 600
    env = gym.make(ID)
    assert isinstance(env.unwrapped, DrillStringEnv)
    assert env.spec.max_episode_steps == 600
    assert isinstance(env, gym.wrappers.TimeLimit)
    env.close()


def test_make_in_a_fresh_interpreter_after_import():
    out = run_python(
        """
        import gymnasium, stickslip
        env = gymnasium.make("stickslip/DrillString-v0")
        obs, info = env.reset(seed=0)
        print(type(env.unwrapped).__name__, obs.shape)
        """
    )
    assert out.split() == ["DrillStringEnv", "(10,)"]


def test_make_vec_gives_native_vector_env():
    venv = gym.make_vec(ID, num_envs=4)
    assert type(venv) is DrillStringVectorEnv
    assert venv.num_envs == 4
    assert venv.single_action_space == spaces.Box(-1.0, 1.0, (2,), np.float32)
    assert venv.single_observation_space == gym.make(ID).observation_space
    obs, infos = venv.reset(seed=0)
    assert obs.shape == (4, 10) and obs.dtype == np.float32
    obs, rew, term, trunc, infos = venv.step(venv.action_space.sample())
    assert rew.shape == term.shape == trunc.shape == (4,)
    venv.close()


def test_no_thread_pool_at_import():
    out = run_python(
        """
        import os
        import numpy, gymnasium, gymnasium.spaces
        n = lambda: len(os.listdir("/proc/self/task"))
        before = n()
        import stickslip
        after_import = n()
        print(before, after_import)
        """
    )
    before, after_import = map(int, out.split())
    assert after_import == before


# ---------------------------------------------------------------- 2. env checkers


@pytest.mark.parametrize(
    "kwargs",
    [{}, {"observation": "surface"}, {"render_mode": "rgb_array"}, dict(FAST, drive=TopDrive(mode="z_torque"))],
    ids=["default", "surface", "rgb_array", "z_torque"],
)
def test_env_checkers_pass_without_warnings(kwargs):
    from gymnasium.utils.env_checker import check_env as gym_check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(ID, **kwargs)
    no_warnings(gym_check_env, env.unwrapped)
    no_warnings(sb3_check_env, env)
    env.close()


# ---------------------------------------------------------------- 3. spaces and episodes


def test_spaces_types_and_a_whole_default_episode():
    env = gym.make(ID)
    a_sp, o_sp = env.action_space, env.observation_space
    assert isinstance(a_sp, spaces.Box) and a_sp.dtype == np.float32 and a_sp.shape == (2,)
    assert np.all(a_sp.low == -1.0) and np.all(a_sp.high == 1.0)
    assert isinstance(o_sp, spaces.Box) and o_sp.dtype == np.float32 and o_sp.shape == (10,)
    assert np.all(o_sp.low == -OBS_BOUND) and np.all(o_sp.high == OBS_BOUND)

    a_sp.seed(1)
    obs, info = env.reset(seed=1)
    assert obs.dtype == np.float32 and obs.shape == o_sp.shape and o_sp.contains(obs)
    # the warm-up setting is drawn from the documented ranges and is the "last action"
    cfg = env.unwrapped.config
    warm = info["warm_action"]
    assert cfg.warmup_speed_action[0] <= warm[0] <= cfg.warmup_speed_action[1]
    assert cfg.warmup_wob_action[0] <= warm[1] <= cfg.warmup_wob_action[1]
    assert np.array_equal(obs[7:9], warm.astype(np.float32))

    infos = []
    for t in range(1, 601):
        obs, reward, terminated, truncated, info = env.step(a_sp.sample())
        infos.append(info)
        assert obs.dtype == np.float32 and obs.shape == (10,) and o_sp.contains(obs), t
        assert type(reward) is float and math.isfinite(reward)
        assert type(terminated) is bool and type(truncated) is bool
        assert terminated is False
        assert truncated is (t == 600), t
        for k in INFO_KEYS:
            v = info[k]
            assert isinstance(v, float), k
            if k == "mse_pa":
                assert v > 0 and not math.isnan(v)  # inf when the bit did not advance
            else:
                assert math.isfinite(v), k
        assert info["action_clipped"] == 0  # samples of the space are never clipped
        if t < 600:
            assert not any(k.startswith("episode_") for k in info)
    last = infos[-1]
    for k in EPISODE_INFO:
        assert isinstance(last[k], float) and math.isfinite(last[k]), k
    # the episode metrics agree with the per-step infos of the metrics window
    infos = infos[int(round(cfg.metrics_start_s / cfg.control_interval_s)):]
    bit = np.array([i["bit_speed_rad_s"] for i in infos])
    assert last["episode_severity_index_range"] == pytest.approx(2 * last["episode_severity_index"])
    assert last["episode_bit_speed_mean_rad_s"] == pytest.approx(bit.mean(), rel=1e-9)
    assert last["episode_bit_speed_min_rad_s"] == min(i["bit_speed_min_rad_s"] for i in infos)
    assert last["episode_bit_speed_max_rad_s"] == max(i["bit_speed_max_rad_s"] for i in infos)
    span = last["episode_bit_speed_max_rad_s"] - last["episode_bit_speed_min_rad_s"]
    assert last["episode_severity_index"] == pytest.approx(span / (2 * bit.mean()), rel=1e-9)
    assert last["episode_stick_fraction"] == pytest.approx(np.mean([i["stuck_fraction"] for i in infos]), abs=1e-12)
    depth = sum(i["rop_m_s"] * cfg.control_interval_s for i in infos)
    assert last["episode_depth_m"] == pytest.approx(depth, rel=1e-9)
    assert last["episode_mean_rop_m_s"] == pytest.approx(depth / (cfg.episode_s - cfg.metrics_start_s), rel=1e-9)
    # the raw env refuses to step past its end
    with pytest.raises(RuntimeError):
        env.unwrapped.step(np.zeros(2, np.float32))
    env.close()


def test_episode_length_follows_episode_s():
    env = DrillStringEnv(**FAST)
    assert env.config.max_episode_steps == FAST_STEPS
    obs, rew, infos, flags = rollout(env, 0, random_actions(0, 200))
    assert len(rew) == FAST_STEPS
    assert not flags[:, 0].any() and flags[:-1, 1].sum() == 0 and flags[-1, 1]
    assert set(EPISODE_INFO) <= set(infos[-1])


# ---------------------------------------------------------------- 4. determinism


def test_same_seed_bit_identical_and_different_seeds_differ():
    acts = random_actions(11, 600)
    o1, r1, i1, _ = rollout(gym.make(ID), 123, acts)
    o2, r2, i2, _ = rollout(gym.make(ID), 123, acts)
    assert o1.tobytes() == o2.tobytes()
    assert r1.tobytes() == r2.tobytes()
    assert_infos_equal(i1, i2)
    o3, r3, _, _ = rollout(gym.make(ID), 124, acts)
    assert not np.array_equal(o1, o3) and not np.array_equal(r1, r3)


def test_reseeding_the_same_env_restarts_and_seed_none_continues_the_generator():
    acts = random_actions(3, FAST_STEPS)
    env = DrillStringEnv(**FAST)
    a1 = rollout(env, 7, acts)
    a2 = rollout(env, None, acts)  # continues the generator seeded with 7
    assert not np.array_equal(a1[0], a2[0])
    other = DrillStringEnv(**FAST)
    b1 = rollout(other, 7, acts)
    b2 = rollout(other, None, acts)
    for x, y in ((a1, b1), (a2, b2)):
        assert np.array_equal(x[0], y[0]) and np.array_equal(x[1], y[1])
        assert_infos_equal(x[2], y[2])
    # seeding again restarts the stream
    c1 = rollout(env, 7, acts)
    assert np.array_equal(c1[0], a1[0])


def test_reset_options_fix_warm_action_friction_and_noise_seed():
    env = DrillStringEnv(**FAST)
    acts = random_actions(4, FAST_STEPS)
    opts = {"warm_action": [-0.5, 0.5], "friction": [0.3, 0.3, 0.2, 1.0], "noise_seed": 99}
    o1, r1, i1, _ = rollout(env, 1, acts, opts)
    o2, r2, i2, _ = rollout(env, 2, acts, opts)  # everything drawn from the seed is overridden
    assert np.array_equal(o1, o2) and np.array_equal(r1, r2)
    assert np.array_equal(i1[0]["warm_action"], [-0.5, 0.5])
    o3, r3, _, _ = rollout(env, 1, acts, dict(opts, noise_seed=100))  # only the Rust noise stream differs
    assert not np.array_equal(o1, o3)
    # the noise seed is drawn from np_random: without the option it depends on the env seed
    o4, *_ = rollout(env, 1, acts, {"warm_action": [-0.5, 0.5], "friction": [0.3, 0.3, 0.2, 1.0]})
    o5, *_ = rollout(env, 2, acts, {"warm_action": [-0.5, 0.5], "friction": [0.3, 0.3, 0.2, 1.0]})
    assert not np.array_equal(o4, o5)


# ---------------------------------------------------------------- 5. vector = single


def test_vector_env_equals_single_envs_bit_for_bit_with_next_step_autoreset():
    n, seed, T = 5, 40, 3 * FAST_STEPS + 10
    acts = random_actions(5, T, n)  # a different sequence per sub-env
    venv = DrillStringVectorEnv(n, **FAST)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    vobs, vinfo = venv.reset(seed=seed)
    rec = [venv.step(acts[t]) for t in range(T)]
    for i in range(n):
        env = DrillStringEnv(**FAST)
        obs, info = env.reset(seed=seed + i)
        assert np.array_equal(vobs[i], obs)
        for k in INFO_KEYS:
            assert vinfo[k][i] == info[k], k
        ended = False
        n_resets = 0
        for t in range(T):
            o, r, term, trunc, infos = rec[t]
            if ended:  # NEXT_STEP: this step resets sub-env i and ignores its action
                obs, info = env.reset()
                n_resets += 1
                assert (term[i], trunc[i], r[i]) == (False, False, 0.0), t
                assert np.array_equal(o[i], obs), t
                ended = False
            else:
                obs, reward, s_term, s_trunc, info = env.step(acts[t, i])
                assert np.array_equal(o[i], obs), (i, t)
                assert r[i] == reward, (i, t)
                assert (bool(term[i]), bool(trunc[i])) == (s_term, s_trunc), (i, t)
                for k in EPISODE_INFO:
                    if s_trunc:
                        assert infos["_" + k][i] and infos[k][i] == info[k], (k, t)
                    elif k in infos:
                        assert not infos["_" + k][i]
                ended = s_trunc
            for k in INFO_KEYS:
                assert infos[k][i] == info[k] and infos["_" + k][i], (k, t)
        assert n_resets == 3
    # the truncations happen exactly every episode + 1 steps
    trunc = np.array([r[3] for r in rec])
    assert np.flatnonzero(trunc[:, 0]).tolist() == [49, 100, 151]
    assert (trunc == trunc[:, :1]).all()
    assert not np.array([r[2] for r in rec]).any()


def test_vector_env_equals_gymnasium_sync_vector_env():
    # 10 envs: two SIMD blocks of the native engine, the second partly filled
    n, seed, T = 10, 3, 2 * FAST_STEPS + 5
    acts = random_actions(6, T, n)
    native = DrillStringVectorEnv(n, **FAST)
    sync = gym.vector.SyncVectorEnv([make_fast_env] * n, autoreset_mode=AutoresetMode.NEXT_STEP)
    no, ni = native.reset(seed=seed)
    so, si = sync.reset(seed=seed)
    assert np.array_equal(no, so)
    for t in range(T):
        nat = native.step(acts[t])
        syn = sync.step(acts[t])
        for x, y in zip(nat[:4], syn[:4]):
            assert np.array_equal(x, y), t
        for k in set(INFO_KEYS) | (set(EPISODE_INFO) & set(syn[4])):
            assert np.array_equal(nat[4]["_" + k], syn[4]["_" + k]), (k, t)
            m = nat[4]["_" + k]
            assert np.array_equal(nat[4][k][m], syn[4][k][m]), (k, t)
    native.close()
    sync.close()


def test_vector_env_action_clipped_is_zero_on_the_autoreset_step():
    venv = DrillStringVectorEnv(2, **FAST)
    venv.reset(seed=0)
    big = np.full((2, 2), 3.0, np.float32)
    for _ in range(FAST_STEPS):
        *_, infos = venv.step(big)
    assert infos["action_clipped"].tolist() == [2, 2]
    *_, infos = venv.step(big)  # the autoreset step: the action is not applied
    assert infos["action_clipped"].tolist() == [0, 0]


def test_vector_env_reset_infos_carry_warm_action():
    venv = DrillStringVectorEnv(2, **FAST)
    _, infos = venv.reset(seed=0)
    env = DrillStringEnv(**FAST)
    _, info = env.reset(seed=1)
    assert "warm_action" in infos and infos["_warm_action"].all()
    assert np.array_equal(infos["warm_action"][1], info["warm_action"])


# ---------------------------------------------------------------- 6. vector infos


def test_vector_infos_are_dicts_of_arrays_with_masks_and_episode_keys_only_for_ended_envs():
    n = 4
    venv = DrillStringVectorEnv(n, **FAST)
    _, infos = venv.reset(seed=9)
    for k in INFO_KEYS + ("action_clipped",):
        assert isinstance(infos[k], np.ndarray) and infos[k].shape == (n,)
        assert infos["_" + k].dtype == np.bool_ and infos["_" + k].all()
    assert not any(k.startswith(("episode_", "_episode_")) for k in infos)
    acts = random_actions(9, 200, n)
    t = 0
    for _ in range(20):
        venv.step(acts[t])
        t += 1
    # restart env 0 alone: its episode now ends 20 steps after the others'
    mask = np.array([True, False, False, False])
    _, infos = venv.reset(options={"reset_mask": mask})
    assert infos["_surface_speed_rad_s"].tolist() == mask.tolist()
    ends = {}
    for _ in range(FAST_STEPS + 20):
        obs, rew, term, trunc, infos = venv.step(acts[t])
        t += 1
        has_ep = "episode_severity_index" in infos
        assert has_ep == bool(trunc.any()), t
        if has_ep:
            ends[t] = trunc.tolist()
            for k in EPISODE_INFO:
                assert isinstance(infos[k], np.ndarray) and infos[k].shape == (n,)
                assert infos["_" + k].tolist() == trunc.tolist()
                assert np.all(np.isfinite(infos[k][trunc]))
        for k in INFO_KEYS:
            assert infos["_" + k].all()
    assert ends == {FAST_STEPS: [False, True, True, True], 20 + FAST_STEPS: [True, False, False, False]}


def test_vector_env_step_before_reset_and_bad_actions():
    venv = DrillStringVectorEnv(3, **FAST)
    with pytest.raises(RuntimeError):
        venv.step(np.zeros((3, 2), np.float32))
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape"):
        venv.step(np.zeros((2, 2), np.float32))
    a = np.zeros((3, 2), np.float32)
    a[1, 0] = np.nan
    with pytest.raises(ValueError, match="(?i)nan"):
        venv.step(a)
    with pytest.raises(ValueError, match="length 2"):
        venv.reset(seed=[1, 2])
    with pytest.raises(ValueError, match="reset_mask"):
        venv.reset(options={"reset_mask": np.array([1, 0, 0])})
    with pytest.raises(ValueError, match="unknown reset options"):
        venv.reset(options={"bogus": 1})
    venv.close()
    with pytest.raises(RuntimeError):
        venv.step(np.zeros((3, 2), np.float32))


# ---------------------------------------------------------------- 7. SB3 VecEnv


def test_sb3_vecenv_reset_seed_and_same_step_reset():
    n, seed = 3, 21
    acts = random_actions(12, FAST_STEPS + 3, n)
    venv = DrillStringVecEnv(n, **FAST)
    venv.seed(seed)
    obs = venv.reset()
    assert isinstance(obs, np.ndarray) and obs.shape == (n, 10) and obs.dtype == np.float32
    assert len(venv.reset_infos) == n
    singles = [DrillStringEnv(**FAST) for _ in range(n)]
    for i, env in enumerate(singles):
        assert np.array_equal(obs[i], env.reset(seed=seed + i)[0])
    for t in range(FAST_STEPS + 3):
        obs, rew, dones, infos = venv.step(acts[t])
        assert rew.dtype == np.float32 and dones.dtype == np.bool_ and len(infos) == n
        for i, env in enumerate(singles):
            s_obs, s_rew, _, s_trunc, s_info = env.step(acts[t, i])
            assert rew[i] == np.float32(s_rew)
            assert bool(dones[i]) is s_trunc
            for k in INFO_KEYS:
                assert infos[i][k] == s_info[k]
            if s_trunc:
                assert t == FAST_STEPS - 1
                assert np.array_equal(infos[i]["terminal_observation"], s_obs)
                assert infos[i]["TimeLimit.truncated"] is True
                for k in EPISODE_INFO:
                    assert infos[i][k] == s_info[k]
                s_obs, s_info = env.reset()  # same-step reset, generator continued
                assert venv.reset_infos[i]["surface_speed_rad_s"] == s_info["surface_speed_rad_s"]
            else:
                assert "terminal_observation" not in infos[i] and "TimeLimit.truncated" not in infos[i]
            assert np.array_equal(obs[i], s_obs), (i, t)
    # seed() then reset() reproduces; reset() without seed continues the generators
    venv.seed(seed)
    first = venv.reset()
    again = venv.reset()
    venv.seed(seed)
    assert np.array_equal(venv.reset(), first)
    assert not np.array_equal(again, first)
    venv.close()


def test_sb3_vecenv_matches_gymnasium_vector_env_and_vecmonitor_episodes():
    from stable_baselines3.common.vec_env import VecMonitor

    n, seed, T = 4, 5, 2 * FAST_STEPS
    acts = random_actions(13, T, n)
    sb = VecMonitor(DrillStringVecEnv(n, **FAST))
    sb.seed(seed)
    sb_obs = [sb.reset()]
    sb_rew, sb_infos = [], []
    for t in range(T):
        o, r, d, inf = sb.step(acts[t])
        sb_obs.append(o)
        sb_rew.append(r)
        sb_infos.append(inf)
    gv = DrillStringVectorEnv(n, **FAST)
    g_obs = [gv.reset(seed=seed)[0]]
    g_rew = []
    # the Gymnasium env takes one extra (ignored) step to reset
    g_acts = np.concatenate([acts[:FAST_STEPS], np.zeros((1, n, 2), np.float32), acts[FAST_STEPS:]])
    for a in g_acts:
        o, r, *_ = gv.step(a)
        g_obs.append(o)
        g_rew.append(r)
    T0 = FAST_STEPS
    for t in range(T):
        g_t = t + 1 if t < T0 else t + 2  # gymnasium index of the observation after SB3 step t
        if t in (T0 - 1, T - 1):  # SB3 resets in the same step
            term = np.array([inf["terminal_observation"] for inf in sb_infos[t]])
            assert np.array_equal(term, g_obs[g_t])
            if t == T0 - 1:
                assert np.array_equal(sb_obs[t + 1], g_obs[g_t + 1])  # the reset observation
                assert np.array_equal(g_rew[g_t], np.zeros(n))
        else:
            assert np.array_equal(sb_obs[t + 1], g_obs[g_t]), t
        assert np.array_equal(sb_rew[t], g_rew[g_t - 1].astype(np.float32)), t
    # VecMonitor episode statistics
    for t, infs in enumerate(sb_infos):
        for i, inf in enumerate(infs):
            if t in (T0 - 1, T - 1):
                ep_ret = np.float32(0)
                for r in np.array(sb_rew)[t + 1 - T0 : t + 1, i]:
                    ep_ret += r
                assert inf["episode"]["l"] == T0 and inf["episode"]["r"] == ep_ret
            else:
                assert "episode" not in inf
    sb.close()


def test_sb3_vecenv_abstract_methods():
    venv = DrillStringVecEnv(2, **FAST)
    assert venv.get_attr("render_mode") == [None, None]
    assert venv.get_attr("episode_s") == [5.0, 5.0]
    assert venv.env_is_wrapped(gym.Wrapper) == [False, False]
    with pytest.raises(AttributeError):
        venv.set_attr("episode_s", 1.0)
    with pytest.raises(AttributeError):
        venv.env_method("reset")
    with pytest.raises(AttributeError):
        venv.get_attr("no_such_attribute")
    with pytest.raises(ValueError, match="num_envs"):
        DrillStringVecEnv(0)


# ---------------------------------------------------------------- 8. short real training


@pytest.fixture
def torch_threads():
    import torch

    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)


def test_ppo_on_native_vecenv_save_load_evaluate(tmp_path, torch_threads):
    from stable_baselines3 import PPO
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

    venv = VecMonitor(DrillStringVecEnv(num_envs=8, episode_s=10.0, warmup_s=5.0, metrics_start_s=0.0))
    model = PPO("MlpPolicy", venv, n_steps=256, batch_size=256, n_epochs=2, seed=0, device="cpu", verbose=0)
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(total_timesteps=4096)
    assert model.num_timesteps == 4096
    assert any(not (a == b.detach()).all() for a, b in zip(before, model.policy.parameters()))
    eps = list(model.ep_info_buffer)
    assert len(eps) >= 8 * 4 and all(e["l"] == 100 and math.isfinite(e["r"]) for e in eps)

    path = tmp_path / "ppo_stickslip"
    model.save(path)
    loaded = PPO.load(path, device="cpu")
    probe = np.stack([venv.observation_space.sample() for _ in range(16)])
    assert np.array_equal(model.predict(probe, deterministic=True)[0], loaded.predict(probe, deterministic=True)[0])

    def evaluate(m):
        ev = DummyVecEnv([lambda: Monitor(DrillStringEnv(episode_s=10.0, warmup_s=5.0, metrics_start_s=0.0))])
        ev.seed(123)
        return evaluate_policy(m, ev, n_eval_episodes=2, deterministic=True, return_episode_rewards=True)

    rewards, lengths = evaluate(loaded)
    assert lengths == [100, 100] and all(math.isfinite(r) for r in rewards)
    assert evaluate(model) == (rewards, lengths)
    venv.close()


def test_sac_on_single_env(torch_threads):
    from stable_baselines3 import SAC

    env = gym.make(ID, **FAST)
    model = SAC(
        "MlpPolicy",
        env,
        learning_starts=100,
        batch_size=64,
        policy_kwargs=dict(net_arch=[32, 32]),
        seed=0,
        device="cpu",
        verbose=0,
    )
    model.learn(total_timesteps=300)
    assert model.num_timesteps == 300
    rb = model.replay_buffer
    assert rb.size() == 300
    # 6 time-limit ends, stored as timeouts (bootstrapped), never as true terminals
    ends = np.flatnonzero(rb.dones[:300, 0])
    assert ends.tolist() == [FAST_STEPS * k - 1 for k in range(1, 7)]
    assert rb.timeouts[:300, 0].tolist() == rb.dones[:300, 0].tolist()
    assert np.all(np.isfinite(rb.observations[:300])) and np.all(np.abs(rb.actions[:300]) <= 1)
    action, _ = model.predict(env.observation_space.sample(), deterministic=True)
    assert env.action_space.contains(action.astype(np.float32))
    env.close()


# ---------------------------------------------------------------- 9. pickling, subprocesses


def test_env_and_config_pickle():
    cfg = EnvConfig(episode_s=5.0, warmup_s=5.0, metrics_start_s=0.0, drive=TopDrive(mode="soft_speed"), reward=RewardWeights(rop=2.0))
    cfg2 = pickle.loads(pickle.dumps(cfg))
    assert cfg2 == cfg and cfg2.drive.mode == "soft_speed"
    env = DrillStringEnv(cfg)
    acts = random_actions(1, FAST_STEPS)
    ref = rollout(env, 8, acts)
    env.reset(seed=8)
    env.step(acts[0])  # mid-episode: the Rust state is not pickled
    env2 = pickle.loads(pickle.dumps(env))
    assert env2.config == cfg
    with pytest.raises(RuntimeError):
        env2.step(acts[0])
    got = rollout(env2, 8, acts)
    assert np.array_equal(ref[0], got[0]) and np.array_equal(ref[1], got[1])
    # the gym.make wrapper stack pickles too
    wrapped = pickle.loads(pickle.dumps(gym.make(ID, **FAST)))
    assert np.array_equal(rollout(wrapped, 8, acts)[0], rollout(DrillStringEnv(**FAST), 8, acts)[0])


@pytest.mark.parametrize("start_method", ["spawn", "forkserver"])
def test_subproc_vec_env(start_method):
    from stable_baselines3.common.vec_env import SubprocVecEnv

    venv = SubprocVecEnv([make_fast_env] * 2, start_method=start_method)
    try:
        venv.seed(17)
        obs = venv.reset()
        acts = random_actions(2, 5, 2)
        steps = [venv.step(a) for a in acts]
    finally:
        venv.close()
    for i in range(2):
        o, r, _, _ = rollout(make_fast_env(), 17 + i, acts[:, i])
        assert np.array_equal(obs[i], o[0])
        for t, (so, sr, sd, _) in enumerate(steps):
            assert np.array_equal(so[i], o[t + 1]) and sr[i] == r[t] and not sd[i]


# ---------------------------------------------------------------- 10. rendering


def test_rgb_array_frames():
    env = gym.make(ID, render_mode="rgb_array", **FAST)
    env.reset(seed=0)
    f0 = env.render()
    assert isinstance(f0, np.ndarray) and f0.dtype == np.uint8 and f0.ndim == 3 and f0.shape[2] == 3
    for _ in range(20):
        env.step(env.action_space.sample())
    f1 = env.render()
    assert f1.shape == f0.shape and f1.dtype == np.uint8
    assert not np.array_equal(f0, f1)  # the traces grew
    assert f1.std() > 0
    env.close()
    no_mode = DrillStringEnv(**FAST)
    no_mode.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert no_mode.render() is None


def test_rendering_keeps_the_matplotlib_backend():
    out = run_python(
        """
        import matplotlib, matplotlib.pyplot as plt, stickslip
        before = matplotlib.get_backend()
        env = stickslip.DrillStringEnv(render_mode="rgb_array", episode_s=5.0, warmup_s=5.0, metrics_start_s=0.0)
        env.reset(seed=0)
        env.render()
        print(before, matplotlib.get_backend())
        """,
        env={"MPLBACKEND": "svg"},
    )
    before, after = out.split()
    assert after == before


def test_record_video(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(gym.make(ID, render_mode="rgb_array", **FAST), str(tmp_path / "videos"), episode_trigger=lambda e: True)
    env.reset(seed=0)
    done = False
    while not done:
        *_, term, trunc, _ = env.step(env.action_space.sample())
        done = term or trunc
    env.close()
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert videos and videos[0].stat().st_size > 1000


# ---------------------------------------------------------------- 11. bad input


@pytest.mark.parametrize(
    "action, pattern",
    [
        ([np.nan, 0.0], "(?i)nan"),
        ([0.0, np.inf], "(?i)inf"),
        ([-np.inf, 0.5], "(?i)-inf"),
        (np.zeros(3, np.float32), r"shape \(3,\)"),
        (np.zeros((2, 2), np.float32), r"shape \(2, 2\)"),
        (np.zeros(1, np.float32), r"shape \(1,\)"),
    ],
)
def test_bad_actions_raise_value_error(action, pattern):
    env = DrillStringEnv(**FAST)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=pattern):
        env.step(np.asarray(action, dtype=np.float32) if isinstance(action, list) else action)
    env.step(np.zeros(2, np.float32))  # the env is still usable


def test_out_of_range_action_is_clipped_and_counted():
    env = DrillStringEnv(**FAST)
    env.reset(seed=0)
    obs, _, _, _, info = env.step(np.array([5.0, -7.0], np.float32))
    assert info["action_clipped"] == 2
    assert obs[7:9].tolist() == [1.0, -1.0]
    obs, _, _, _, info = env.step(np.array([0.25, -3.0], np.float32))
    assert info["action_clipped"] == 1 and obs[7:9].tolist() == [0.25, -1.0]
    # a clipped action acts exactly as the clipped one
    e1, e2 = DrillStringEnv(**FAST), DrillStringEnv(**FAST)
    e1.reset(seed=3)
    e2.reset(seed=3)
    o1 = e1.step(np.array([5.0, -7.0], np.float32))
    o2 = e2.step(np.array([1.0, -1.0], np.float32))
    assert np.array_equal(o1[0], o2[0]) and o1[1] == o2[1] and o2[4]["action_clipped"] == 0


def test_step_before_reset_and_bad_reset_options():
    env = DrillStringEnv(**FAST)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2, np.float32))
    with pytest.raises(ValueError, match="bogus"):
        env.reset(seed=0, options={"bogus": 1})
    with pytest.raises(ValueError, match="warm_action"):
        env.reset(seed=0, options={"warm_action": [2.0, 0.0]})
    with pytest.raises(TypeError, match="friction"):
        env.reset(seed=0, options={"friction": [0.3, 0.3]})
    with pytest.raises(ValueError, match="mu_cb"):  # what BitRock rejects, reset rejects too
        env.reset(seed=0, options={"friction": [0.3, 0.2, 0.25, 0.9]})
    with pytest.raises(ValueError, match="noise_seed"):
        env.reset(seed=0, options={"noise_seed": -1})


def test_unstable_time_step_names_the_stability_limit():
    with pytest.raises(ValueError) as exc:
        EnvConfig(dt_s=0.01)
    msg = str(exc.value)
    assert "dt_s" in msg and "unstable" in msg
    limit = float(re.search(r"dt_s < 2/omega_max = ([0-9.eE+-]+)", msg).group(1))
    assert 0.002 < limit < 0.01
    # just below the limit is accepted, just above is not
    for dt, ok in ((0.99 * limit, True), (1.01 * limit, False)):
        kw = dict(dt_s=dt, control_interval_s=10 * dt, episode_s=100 * dt, downhole_period_s=10 * dt, warmup_s=0.0, metrics_start_s=0.0)
        if ok:
            EnvConfig(**kw)
        else:
            with pytest.raises(ValueError, match="unstable"):
                EnvConfig(**kw)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(speed_min_rad_s=10.0, speed_max_rad_s=5.0), "speed_max_rad_s"),
        (dict(drive=TopDrive(mode="bogus")), "drive.mode"),
        (dict(control_interval_s=0.005, episode_s=60.0), "control_interval_s"),
        (dict(wob_min_n=-1.0), "wob_min_n"),
        (dict(wob_min_n=6e5), "wob_max_n"),
        (dict(observation="x"), "observation"),
        (dict(episode_s=5.05), "episode_s"),
        (dict(downhole_delay_s=0.05), "downhole_delay_s"),
        (dict(downhole_period_s=0.0), "downhole_period_s"),
        (dict(warmup_s=-1.0), "warmup_s"),
        (dict(dt_s=float("nan")), "dt_s"),
        (dict(drive=TopDrive(inertia_kg_m2=-1.0)), "drive.inertia_kg_m2"),
        (dict(reward=RewardWeights(rop=float("inf"))), "reward.rop"),
        (dict(warmup_speed_action=(0.5, -0.5)), "warmup_speed_action"),
        (dict(gamma_range=(-1.0, 1.0)), "gamma_range"),
    ],
)
def test_invalid_config_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=re.escape(field)):
        EnvConfig(**kwargs)
    # the same through the env and the vector envs' overrides
    with pytest.raises(ValueError, match=re.escape(field)):
        DrillStringEnv(**kwargs)
    with pytest.raises(ValueError, match=re.escape(field)):
        DrillStringVectorEnv(2, **kwargs)


def test_bad_constructor_arguments():
    with pytest.raises(ValueError, match="num_envs"):
        DrillStringVectorEnv(num_envs=0)
    with pytest.raises(ValueError, match="num_envs"):
        DrillStringVectorEnv(num_envs=2.5)
    with pytest.raises(ValueError, match="render_mode"):
        DrillStringEnv(render_mode="bogus")
    with pytest.raises(TypeError, match="config"):
        DrillStringEnv(config=[("episode_s", 5.0)])
    # a mapping of fields is plain data for the same configuration (stickslip.env.make_config)
    assert DrillStringEnv(config={"episode_s": 5.0, "metrics_start_s": 0.0}).config == EnvConfig(episode_s=5.0,
                                                                                                  metrics_start_s=0.0)
    with pytest.raises(TypeError, match="mu_static_range"):
        EnvConfig(mu_static_range=(0.1,))
    with pytest.raises(ValueError, match="max_episode_steps"):
        DrillStringVectorEnv(2, max_episode_steps=0)


# ---------------------------------------------------------------- 12. observation variants


def test_surface_observation():
    env = DrillStringEnv(observation="surface", **FAST)
    assert env.observation_space.shape == (9,) and env.config.obs_dim == 9
    full = DrillStringEnv(**FAST)
    acts = random_actions(7, FAST_STEPS)
    so, sr, _, _ = rollout(env, 2, acts)
    fo, fr, _, _ = rollout(full, 2, acts)
    assert so.shape == (FAST_STEPS + 1, 9)
    assert np.array_equal(so, fo[:, :9]) and np.array_equal(sr, fr)  # the same physics, one channel less
    venv = DrillStringVectorEnv(3, observation="surface", **FAST)
    assert venv.single_observation_space.shape == (9,) and venv.reset(seed=0)[0].shape == (3, 9)


def test_downhole_delay_shifts_the_channel_by_whole_intervals():
    acts = random_actions(8, FAST_STEPS)
    o0, r0, i0, _ = rollout(DrillStringEnv(**FAST), 5, acts)
    o5, r5, i5, _ = rollout(DrillStringEnv(downhole_delay_s=0.5, **FAST), 5, acts)
    assert np.array_equal(o0[:, :9], o5[:, :9]) and np.array_equal(r0, r5)  # the delay changes only channel 9
    # without delay channel 9 is the interval's mean bit speed, normalised
    bit = np.array([i["bit_speed_rad_s"] for i in i0])
    assert np.array_equal(o0[:, 9], (bit / 15.0).astype(np.float32))
    # with 0.5 s delay it is the value of 5 intervals earlier (index 0: the reset observation)
    assert np.array_equal(o5[5:, 9], o0[:-5, 9])
    assert not np.array_equal(o5[:, 9], o0[:, 9])


def test_downhole_period_averages_and_holds():
    acts = random_actions(9, FAST_STEPS)
    o, _, infos, _ = rollout(DrillStringEnv(downhole_period_s=0.3, **FAST), 5, acts)
    ch = o[:, 9].astype(float) * 15.0
    bit = np.array([i["bit_speed_rad_s"] for i in infos])
    changes = np.flatnonzero(np.diff(ch) != 0) + 1
    assert len(changes) >= 10 and np.all(np.diff(changes) % 3 == 0)  # updates every 3rd interval
    for k in range(4, FAST_STEPS + 1):
        # the mean over the last completed 3-interval period (at most 2 intervals old)
        assert any(abs(ch[k] - bit[j - 2 : j + 1].mean()) < 1e-5 * max(1.0, abs(ch[k])) for j in (k, k - 1, k - 2)), k


# ---------------------------------------------------------------- 13. drive modes


@pytest.mark.parametrize("mode", DRIVE_MODES)
def test_drive_modes_run_and_stiff_pi_tracks_the_set_point(mode):
    cfg = EnvConfig(drive=TopDrive(mode=mode), episode_s=30.0)
    env = DrillStringEnv(cfg)
    action = np.array([-0.5, 0.5], np.float32)  # 6 rad/s, 400 kN: stick-slip
    env.reset(seed=0)
    obs_l, infos = [], []
    for _ in range(cfg.max_episode_steps):
        obs, r, term, trunc, info = env.step(action)
        assert math.isfinite(r) and np.all(np.isfinite(obs))
        obs_l.append(obs)
        infos.append(info)
    assert trunc
    assert all(math.isfinite(infos[-1][k]) for k in EPISODE_INFO)
    speed = np.array([i["surface_speed_rad_s"] for i in infos])
    assert np.all(np.isfinite(speed))
    target, wob = cfg.setpoints(action)
    assert (target, wob) == pytest.approx((6.0, 4.0e5))
    assert infos[-1]["wob_n"] == pytest.approx(wob, rel=1e-6)  # the 1 s lag has settled
    last_10s = speed[-int(10.0 / cfg.control_interval_s) :]
    if mode == "stiff_pi":
        assert abs(last_10s.mean() / target - 1) < 0.03
    else:
        ref = DrillStringEnv(dataclasses.replace(cfg, drive=TopDrive(mode="stiff_pi")))
        ref_obs, *_ = rollout(ref, 0, np.repeat(action[None], cfg.max_episode_steps, 0))
        assert not np.array_equal(np.array(obs_l), ref_obs[1:])  # the mode changes the dynamics


# ---------------------------------------------------------------- 14. friction randomisation


def test_randomized_friction_differs_per_episode_and_is_reproducible():
    acts = random_actions(10, FAST_STEPS)
    rnd = dict(FAST, randomize_friction=True)
    env = DrillStringEnv(**rnd)
    e1 = rollout(env, 4, acts)
    e2 = rollout(env, None, acts)
    assert not np.array_equal(e1[0], e2[0])
    other = DrillStringEnv(**rnd)
    assert np.array_equal(rollout(other, 4, acts)[0], e1[0])
    assert np.array_equal(rollout(other, None, acts)[0], e2[0])
    # the same seed without randomisation: the same noise seed and warm-up, other friction
    fixed = rollout(DrillStringEnv(**FAST), 4, acts)
    assert np.array_equal(fixed[2][0]["warm_action"], e1[2][0]["warm_action"])
    assert not np.array_equal(fixed[0], e1[0])
    # the friction drawn from np_random (in the documented ranges) is what the episode uses
    cfg = env.config
    noise_seed, warm, fr = draw_reset(np.random.default_rng(4), cfg, None)[:3]
    mu_sb, _, mu_cb, gamma = fr
    assert fr[0] == mu_sb and cfg.mu_static_range[0] <= mu_sb <= cfg.mu_static_range[1]
    assert cfg.mu_kinetic_ratio_range[0] <= mu_cb / mu_sb <= cfg.mu_kinetic_ratio_range[1]
    assert cfg.gamma_range[0] <= gamma <= cfg.gamma_range[1]
    explicit = rollout(
        DrillStringEnv(**FAST), 0, acts, {"friction": fr, "warm_action": warm, "noise_seed": noise_seed}
    )
    assert np.array_equal(explicit[0], e1[0]) and np.array_equal(explicit[1], e1[1])
    # and the vector env randomises the same way
    venv = DrillStringVectorEnv(2, **rnd)
    vobs, _ = venv.reset(seed=4)
    assert np.array_equal(vobs[0], e1[0][0])


# ---------------------------------------------------------------- episode length through make / make_vec


@pytest.mark.parametrize(
    "kwargs, steps",
    [
        pytest.param(dict(max_episode_steps=100), 100, id="max_episode_steps=100"),
        pytest.param(dict(episode_s=5.0, metrics_start_s=0.0), 50, id="episode_s=5"),
        pytest.param(dict(max_episode_steps=1000), 600, id="max_episode_steps=1000 (episode_s rules)"),
    ],
)
def test_make_and_make_vec_agree_on_the_episode_length(kwargs, steps):
    def length_single():
        env = gym.make(ID, warmup_s=5.0, **kwargs)
        env.reset(seed=0)
        for t in range(1, 2000):
            if env.step(np.zeros(2, np.float32))[3]:
                return t

    def length_vector():
        venv = gym.make_vec(ID, num_envs=2, warmup_s=5.0, **kwargs)
        venv.reset(seed=0)
        for t in range(1, 2000):
            if venv.step(np.zeros((2, 2), np.float32))[3].all():
                return t

    assert length_single() == steps
    assert length_vector() == steps


def test_make_with_shorter_time_limit_reports_episode_metrics():
    env = gym.make(ID, max_episode_steps=100, warmup_s=5.0, metrics_start_s=5.0)
    env.reset(seed=0)
    for _ in range(100):
        *_, trunc, info = env.step(np.zeros(2, np.float32))
    assert trunc
    # documented: the outer TimeLimit ended the episode, so the metrics come from the env
    assert not set(EPISODE_INFO) & set(info)
    m = env.unwrapped.episode_metrics()
    assert set(EPISODE_INFO) <= set(m) and all(np.isfinite(m[k]) for k in EPISODE_INFO)
