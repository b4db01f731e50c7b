"""Determinism of the Gymnasium env (issue 3): same seed = same bits, reseeding, the reset
options (warm action, friction, noise seed) and friction randomisation.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from stickslip import DrillStringEnv
from stickslip.env import draw_reset
from stickslip.vector import DrillStringVectorEnv

from _helpers import FAST, FAST_STEPS, ID, assert_infos_equal, random_actions, rollout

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
