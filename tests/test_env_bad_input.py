"""Bad input to the env (issue 3): actions, reset options, the stability limit, invalid
configs naming the field, constructor arguments.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from stickslip import DrillStringEnv, EnvConfig, RewardWeights, TopDrive
from stickslip.vector import DrillStringVectorEnv

from _helpers import FAST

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
