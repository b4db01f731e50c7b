"""Short real PPO/SAC runs on the env and the native VecEnv (issue 3).
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np

from stickslip import DrillStringEnv
from stickslip.sb3 import DrillStringVecEnv

from _helpers import FAST, FAST_STEPS, ID

# ---------------------------------------------------------------- 8. short real training


# the fixture torch_threads is in conftest.py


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
