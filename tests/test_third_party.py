"""Smoke tests with third-party trainers and the console scripts.

* A CleanRL-style single-file PPO on the native vector env, handling Gymnasium 1.x's
  NEXT_STEP autoreset: the step after an episode ends is a reset step (action ignored,
  reward 0, the new episode's first observation); it belongs to no episode and is masked
  out of the advantages and the losses.
* TorchRL's Gymnasium wrapper: ``check_env_specs`` and a short rollout.
* Every console script of ``pyproject.toml`` answers ``--help`` from a directory outside
  the repository.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import stickslip  # noqa: F401  (registers the env ids)

torch = pytest.importorskip("torch")
nn = torch.nn

ENV_ID = "stickslip/DrillString-v0"
# short episodes so that several end inside a few hundred steps: 5 s = 50 steps
SHORT = dict(episode_s=5.0, warmup_s=5.0, metrics_start_s=0.0)
EPISODE_STEPS = 50


@pytest.fixture(autouse=True)
def _one_torch_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


# --------------------------------------------------------------------------------------
# CleanRL-style PPO (continuous actions), NEXT_STEP autoreset
# --------------------------------------------------------------------------------------


SQRT2 = np.sqrt(2)  # CleanRL's default orthogonal gain, computed once (not in the signature)


def layer_init(layer, std=SQRT2, bias_const=0.0):
    torch.nn.init.orthogonal_(layer.weight, std)
    torch.nn.init.constant_(layer.bias, bias_const)
    return layer


class Agent(nn.Module):
    def __init__(self, obs_dim: int, act_dim: int):
        super().__init__()
        self.critic = nn.Sequential(
            layer_init(nn.Linear(obs_dim, 32)), nn.Tanh(),
            layer_init(nn.Linear(32, 32)), nn.Tanh(),
            layer_init(nn.Linear(32, 1), std=1.0),
        )
        self.actor_mean = nn.Sequential(
            layer_init(nn.Linear(obs_dim, 32)), nn.Tanh(),
            layer_init(nn.Linear(32, 32)), nn.Tanh(),
            layer_init(nn.Linear(32, act_dim), std=0.01),
        )
        self.actor_logstd = nn.Parameter(torch.zeros(1, act_dim))

    def get_value(self, x):
        return self.critic(x)

    def get_action_and_value(self, x, action=None):
        mean = self.actor_mean(x)
        std = torch.exp(self.actor_logstd.expand_as(mean))
        probs = torch.distributions.Normal(mean, std)
        if action is None:
            action = probs.sample()
        return action, probs.log_prob(action).sum(1), probs.entropy().sum(1), self.critic(x)


def gae_next_step(rewards, values, terminations, truncations, reset_steps, next_value, next_is_reset, gamma, lam):
    """GAE for a NEXT_STEP-autoreset rollout of shape (T, N).

    ``reset_steps[t]``: step t was an autoreset step (its transition is not part of any
    episode). After a truncation the next stored observation is the episode's real last
    observation, so its value bootstraps the truncated step; after a termination nothing
    is bootstrapped. The advantage chain stops at every episode end, and reset steps get
    advantage 0 (they are masked out of the losses as well).
    """
    T = rewards.shape[0]
    valid = 1.0 - reset_steps
    dones = torch.maximum(terminations, truncations)
    advantages = torch.zeros_like(rewards)
    lastgaelam = torch.zeros_like(next_value)
    for t in reversed(range(T)):
        nextvalues = next_value if t == T - 1 else values[t + 1]
        delta = rewards[t] + gamma * nextvalues * (1.0 - terminations[t]) - values[t]
        lastgaelam = delta + gamma * lam * (1.0 - dones[t]) * lastgaelam
        lastgaelam = lastgaelam * valid[t]
        advantages[t] = lastgaelam
    return advantages


def gae_reference(rewards, values, terminations, truncations, reset_steps, next_value, gamma, lam):
    """The same advantages, computed episode by episode from lists (an independent check)."""
    T, N = rewards.shape
    out = np.zeros((T, N))
    for i in range(N):
        # the value of the observation that follows step t (the next stored one, or the last)
        v_next = [float(values[t + 1, i]) if t + 1 < T else float(next_value[i]) for t in range(T)]
        segment: list[int] = []
        for t in range(T + 1):
            if t < T and not reset_steps[t, i]:
                segment.append(t)
            ended = t == T or (segment and (terminations[segment[-1], i] or truncations[segment[-1], i]))
            if ended and segment:
                acc = 0.0
                for s in reversed(segment):
                    boot = 0.0 if terminations[s, i] else v_next[s]
                    delta = float(rewards[s, i]) + gamma * boot - float(values[s, i])
                    last = s == segment[-1]
                    acc = delta + (0.0 if last else gamma * lam * acc)
                    out[s, i] = acc
                segment = []
    return out


def run_ppo(seed: int, num_envs: int = 4, num_steps: int = 64, iterations: int = 4, epochs: int = 4, minibatches: int = 4):
    gamma, lam, clip_coef, ent_coef, vf_coef, max_grad_norm = 0.99, 0.95, 0.2, 0.0, 0.5, 0.5
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    envs = gym.make_vec(ENV_ID, num_envs=num_envs, **SHORT)
    assert envs.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    obs_dim = envs.single_observation_space.shape[0]
    act_dim = envs.single_action_space.shape[0]
    agent = Agent(obs_dim, act_dim)
    start_params = [p.detach().clone() for p in agent.parameters()]
    optimizer = torch.optim.Adam(agent.parameters(), lr=3e-4, eps=1e-5)

    obs = torch.zeros((num_steps, num_envs, obs_dim))
    actions = torch.zeros((num_steps, num_envs, act_dim))
    logprobs = torch.zeros((num_steps, num_envs))
    rewards = torch.zeros((num_steps, num_envs))
    terms = torch.zeros((num_steps, num_envs))
    truncs = torch.zeros((num_steps, num_envs))
    resets = torch.zeros((num_steps, num_envs))
    values = torch.zeros((num_steps, num_envs))

    next_obs, _ = envs.reset(seed=seed)
    next_obs = torch.as_tensor(next_obs)
    autoreset = np.zeros(num_envs, dtype=bool)  # the next step is a reset step
    history = {"reset": [], "trunc": [], "term": [], "reward": [], "adv": [], "losses": []}

    for _ in range(iterations):
        for step in range(num_steps):
            obs[step] = next_obs
            resets[step] = torch.as_tensor(autoreset, dtype=torch.float32)
            with torch.no_grad():
                action, logprob, _, value = agent.get_action_and_value(next_obs)
            values[step] = value.flatten()
            actions[step] = action
            logprobs[step] = logprob
            next_obs_np, reward, terminations, truncations, _ = envs.step(action.numpy())
            rewards[step] = torch.as_tensor(reward, dtype=torch.float32)
            terms[step] = torch.as_tensor(terminations, dtype=torch.float32)
            truncs[step] = torch.as_tensor(truncations, dtype=torch.float32)
            next_obs = torch.as_tensor(next_obs_np)
            autoreset = np.logical_or(terminations, truncations)

        with torch.no_grad():
            next_value = agent.get_value(next_obs).reshape(-1)
            advantages = gae_next_step(rewards, values, terms, truncs, resets, next_value,
                                       torch.as_tensor(autoreset, dtype=torch.float32), gamma, lam)
            returns = advantages + values
        ref = gae_reference(rewards.numpy(), values.numpy(), terms.numpy().astype(bool), truncs.numpy().astype(bool),
                            resets.numpy().astype(bool), next_value.numpy(), gamma, lam)
        np.testing.assert_allclose(advantages.numpy(), ref, rtol=1e-5, atol=1e-5)

        # flatten, keeping only the steps that belong to an episode
        valid = (resets.reshape(-1) == 0).numpy()
        b_obs = obs.reshape(-1, obs_dim)
        b_actions = actions.reshape(-1, act_dim)
        b_logprobs, b_adv, b_ret, b_val = (x.reshape(-1) for x in (logprobs, advantages, returns, values))
        inds = np.flatnonzero(valid)
        mb_size = len(inds) // minibatches
        for _epoch in range(epochs):
            rng.shuffle(inds)
            for k in range(minibatches):
                mb = torch.as_tensor(inds[k * mb_size:(k + 1) * mb_size])
                _, newlogprob, entropy, newvalue = agent.get_action_and_value(b_obs[mb], b_actions[mb])
                logratio = newlogprob - b_logprobs[mb]
                ratio = logratio.exp()
                mb_adv = b_adv[mb]
                mb_adv = (mb_adv - mb_adv.mean()) / (mb_adv.std() + 1e-8)
                pg_loss = torch.max(-mb_adv * ratio, -mb_adv * torch.clamp(ratio, 1 - clip_coef, 1 + clip_coef)).mean()
                newvalue = newvalue.view(-1)
                v_unclipped = (newvalue - b_ret[mb]) ** 2
                v_clipped = (b_val[mb] + torch.clamp(newvalue - b_val[mb], -clip_coef, clip_coef) - b_ret[mb]) ** 2
                v_loss = 0.5 * torch.max(v_unclipped, v_clipped).mean()
                loss = pg_loss - ent_coef * entropy.mean() + vf_coef * v_loss
                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), max_grad_norm)
                optimizer.step()
                history["losses"].append((pg_loss.item(), v_loss.item(), loss.item()))

        history["reset"].append(resets.numpy().copy())
        history["trunc"].append(truncs.numpy().copy())
        history["term"].append(terms.numpy().copy())
        history["reward"].append(rewards.numpy().copy())
        history["adv"].append(advantages.numpy().copy())
    envs.close()
    moved = max(float((p.detach() - p0).abs().max()) for p, p0 in zip(agent.parameters(), start_params))
    return {k: (np.concatenate(v) if k != "losses" else np.array(v)) for k, v in history.items()}, moved


def test_cleanrl_style_ppo_masks_the_next_step_reset_steps():
    h, moved = run_ppo(seed=3)
    reset, trunc, term = h["reset"].astype(bool), h["trunc"].astype(bool), h["term"].astype(bool)
    total_steps = reset.shape[0]
    assert total_steps == 4 * 64
    # the env never terminates; it truncates every 50 steps, then spends one reset step
    assert not term.any()
    for i in range(reset.shape[1]):
        np.testing.assert_array_equal(np.flatnonzero(trunc[:, i]), np.arange(EPISODE_STEPS - 1, total_steps, EPISODE_STEPS + 1))
    # the masked steps are exactly the steps right after a truncation (across rollout boundaries too)
    after_trunc = np.zeros_like(trunc)
    after_trunc[1:] = trunc[:-1]
    np.testing.assert_array_equal(reset, after_trunc)
    assert reset.sum() == 5 * 4  # truncations at steps 49, 100, 151, 202, 253 of each env, each followed by a reset step
    # a reset step carries no reward and no advantage; the other steps do
    assert np.all(h["reward"][reset] == 0.0)
    assert np.all(h["adv"][reset] == 0.0)
    assert np.count_nonzero(h["adv"][~reset]) == (~reset).sum()
    # training happened and stayed finite
    assert np.all(np.isfinite(h["losses"]))
    assert len(h["losses"]) == 4 * 4 * 4
    assert moved > 1e-4


def test_cleanrl_style_ppo_is_reproducible():
    a, moved_a = run_ppo(seed=5, iterations=1, epochs=1)
    b, moved_b = run_ppo(seed=5, iterations=1, epochs=1)
    np.testing.assert_array_equal(a["reward"], b["reward"])
    np.testing.assert_array_equal(a["losses"], b["losses"])
    assert moved_a == moved_b


def test_gae_reference_catches_an_unmasked_reset_step():
    # the check above could fail: the same data without the reset mask gives other advantages
    T, N = 6, 1
    rewards = torch.tensor([[1.0], [1.0], [0.0], [1.0], [1.0], [1.0]])
    values = torch.tensor([[0.5], [0.4], [9.0], [0.3], [0.2], [0.1]])
    terms = torch.zeros(T, N)
    truncs = torch.tensor([[0.0], [1.0], [0.0], [0.0], [0.0], [0.0]])
    resets = torch.tensor([[0.0], [0.0], [1.0], [0.0], [0.0], [0.0]])
    nv = torch.tensor([0.7])
    args = (rewards, values, terms, truncs)
    masked = gae_next_step(*args, resets, nv, torch.zeros(N), 0.9, 0.8)
    ref = gae_reference(*(x.numpy() for x in args[:2]), terms.numpy().astype(bool), truncs.numpy().astype(bool),
                        resets.numpy().astype(bool), nv.numpy(), 0.9, 0.8)
    np.testing.assert_allclose(masked.numpy(), ref, rtol=1e-6)
    # the truncated step bootstraps from the value of the episode's last observation (9.0)
    assert masked[1, 0].item() == pytest.approx(1.0 + 0.9 * 9.0 - 0.4)
    unmasked = gae_next_step(*args, torch.zeros(T, N), nv, torch.zeros(N), 0.9, 0.8)
    assert unmasked[2, 0].item() != 0.0
    assert not np.allclose(unmasked.numpy(), ref)


# --------------------------------------------------------------------------------------
# TorchRL
# --------------------------------------------------------------------------------------


def test_torchrl_gym_env_specs_and_rollout():
    torchrl_envs = pytest.importorskip("torchrl.envs")
    from torchrl.envs.utils import check_env_specs

    def make():
        return torchrl_envs.GymEnv(ENV_ID, **SHORT)

    env = make()
    assert tuple(env.action_spec.shape) == (2,)
    assert tuple(env.observation_spec["observation"].shape) == (10,)
    check_env_specs(env, seed=0)

    env.set_seed(0)
    torch.manual_seed(0)
    n = 2 * EPISODE_STEPS + 20
    td = env.rollout(n, break_when_any_done=False)
    assert td.batch_size == torch.Size([n])
    # TorchRL resets the env itself at the end of an episode: no dead step between episodes
    np.testing.assert_array_equal(td["next", "truncated"].squeeze(-1).nonzero().flatten().numpy(),
                                  [EPISODE_STEPS - 1, 2 * EPISODE_STEPS - 1])
    assert not td["next", "terminated"].any()
    reward = td["next", "reward"].squeeze(-1)
    assert torch.isfinite(reward).all() and (reward != 0).all()
    assert env.observation_spec["observation"].is_in(td["next", "observation"])
    # same seed, same episode
    env2 = make()
    env2.set_seed(0)
    torch.manual_seed(0)
    td2 = env2.rollout(n, break_when_any_done=False)
    assert torch.equal(td["next", "observation"], td2["next", "observation"])
    assert torch.equal(reward, td2["next", "reward"].squeeze(-1))
    env.close()
    env2.close()


# --------------------------------------------------------------------------------------
# console scripts
# --------------------------------------------------------------------------------------

SCRIPTS = ["stickslip-paper", "stickslip-map", "stickslip-train", "stickslip-evaluate", "stickslip-benchmark"]


@pytest.mark.parametrize("name", SCRIPTS)
def test_console_script_help_from_any_directory(name, tmp_path):
    exe = Path(sys.executable).parent / name
    found = exe if exe.exists() else shutil.which(name)
    assert found, f"console script {name!r} is not installed: re-install the package (bash scripts/setup.sh)"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    r = subprocess.run([str(found), "--help"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "usage:" in r.stdout
    assert "--" in r.stdout  # lists its options
