"""RLlib: the stickslip ids as RLlib env names with remote env runners, and stickslip.training.rllib_train.

One local Ray (2 CPUs, no dashboard) for the module; torch with one thread everywhere.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("ray.rllib")

import numpy as np  # noqa: E402
import ray  # noqa: E402
import torch  # noqa: E402
from ray.rllib.algorithms.ppo import PPOConfig  # noqa: E402

import stickslip  # noqa: E402
from stickslip.rllib import env_ids, make_env  # noqa: E402

from _helpers import ROOT

#: RealisticSensing with 10 s episodes (100 control intervals) so that episodes end within a tiny batch.
SHORT = {"episode_s": 10.0, "metrics_start_s": 0.0}


@pytest.fixture(scope="module")
def local_ray():
    torch.set_num_threads(1)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "RAYON_NUM_THREADS": "1"}})
    yield
    ray.shutdown()


def _python(code: str) -> str:
    env = dict(os.environ, OMP_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-3000:]
    return out.stdout.strip().splitlines()[-1]


def test_import_stickslip_does_not_import_ray():
    assert _python("import stickslip, sys; print('ray' in sys.modules)") == "False"


def test_registered_with_tune_whatever_the_import_order():
    check = ("from ray.tune.registry import _global_registry as g, ENV_CREATOR as E; "
             "print(all(g.contains(E, i) for i in stickslip.rllib.env_ids()))")
    assert _python("import stickslip, stickslip.rllib; " + check) == "True"
    assert _python("import ray.tune.registry; import stickslip, stickslip.rllib; " + check) == "True"
    # a second Ray session starts with an empty registry: stickslip registers again
    again = ("import stickslip, stickslip.rllib, ray; "
             "from ray.tune.registry import _global_registry as g, ENV_CREATOR as E; "
             "ray.init(num_cpus=1, include_dashboard=False); a = g.contains(E, 'stickslip/Paper-v0'); ray.shutdown(); "
             "ray.init(num_cpus=1, include_dashboard=False); b = g.contains(E, 'stickslip/Paper-v0'); ray.shutdown(); "
             "print(a and b)")
    assert _python(again) == "True"


def test_env_ids_and_bad_id():
    older = [s.id for s in stickslip.scenarios.SUPERSEDED]
    assert env_ids() == [stickslip.ENV_ID] + [s.id for s in stickslip.SCENARIOS.values()] + older
    with pytest.raises(ValueError, match="stickslip/Nope-v0"):
        make_env("stickslip/Nope-v0", {})
    with pytest.raises(TypeError, match="config must be a stickslip.EnvConfig, a mapping"):
        make_env("stickslip/Paper-v0", {"config": 5.0})
    # a mapping is plain data for the configuration, as in gymnasium.make
    env = make_env("stickslip/Paper-v0", {"config": {"episode_s": 5.0, "metrics_start_s": 0.0}})
    assert env.unwrapped.config == stickslip.EnvConfig(episode_s=5.0, metrics_start_s=0.0)


def test_make_env_applies_env_config_like_gym_make():
    env = make_env("stickslip/DeepWell-v0", {"episode_s": 120.0, "drive": {"mode": "z_torque"}})
    cfg = stickslip.scenarios.env_config("stickslip/DeepWell-v0", {"episode_s": 120.0, "drive": {"mode": "z_torque"}})
    assert env.unwrapped.config == cfg
    assert env.spec.max_episode_steps == stickslip.SCENARIOS["DeepWell"].config.max_episode_steps
    venv = make_env("stickslip/DeepWell-v0", {"episode_s": 120.0, "num_envs": 3})
    assert type(venv).__name__ == "DrillStringVectorEnv" and venv.num_envs == 3
    assert venv.config.episode_s == 120.0 and venv.config.string == cfg.string
    env.close(); venv.close()


@ray.remote(num_cpus=1)
def _build_in_worker(env_id: str) -> tuple[bool, tuple[int, ...], tuple[int, ...], float]:
    """What an RLlib env runner does with a string env: Tune's registry, with an EnvContext."""
    import sys

    from ray.rllib.env.env_context import EnvContext
    from ray.tune.registry import ENV_CREATOR, _global_registry

    had_stickslip = "stickslip" in sys.modules
    creator = _global_registry.get(ENV_CREATOR, env_id)
    ctx = EnvContext({}, worker_index=1, num_workers=1)
    env = creator(ctx)
    obs, _ = env.reset(seed=3)
    _, reward, *_ = env.step(env.action_space.sample())
    venv = creator(ctx | {"num_envs": 2})
    vobs, _ = venv.reset(seed=3)
    env.close(); venv.close()
    return had_stickslip, obs.shape, vobs.shape, float(reward)


def test_every_id_resolves_in_a_remote_worker(local_ray):
    ids = env_ids()
    results = ray.get([_build_in_worker.remote(i) for i in ids])
    for env_id, (_, shape, vshape, reward) in zip(ids, results):
        dim = stickslip.scenarios.env_config(env_id).obs_dim
        assert shape == (dim,), env_id
        assert vshape == (2, dim), env_id
        assert math.isfinite(reward), env_id


def test_ppo_one_iteration_with_a_remote_env_runner(local_ray):
    config = (
        PPOConfig()
        .environment("stickslip/RealisticSensing-v0", env_config=SHORT)
        .env_runners(num_env_runners=1, num_envs_per_env_runner=2, gym_env_vectorize_mode="vector_entry_point")
        .training(train_batch_size_per_learner=400, minibatch_size=100, num_epochs=1)
        .debugging(seed=0)
    )
    def runner_env(runner: Any) -> tuple[str, float]:  # nested: pickled by value for the runner
        env = runner.env.unwrapped
        return type(env).__name__, env.config.episode_s

    algo = config.build_algo()
    try:
        result = algo.train()
        group = algo.env_runner_group
        assert group is not None
        kinds = group.foreach_env_runner(runner_env, local_env_runner=False)
    finally:
        algo.stop()
    assert kinds == [("DrillStringVectorEnv", 10.0)]
    runners, learner = result["env_runners"], result["learners"]["default_policy"]
    assert runners["num_env_steps_sampled"] >= 400
    for key in ("total_loss", "policy_loss", "vf_loss"):
        assert np.isfinite(learner[key]), key
    # 10 s episodes of 0.1 s intervals: the native env's next-step autoreset gives RLlib whole episodes
    assert runners["num_episodes"] >= 2
    assert runners["episode_len_mean"] == 100
    assert np.isfinite(runners["episode_return_mean"])


def test_rllib_train_main_writes_run_json_and_checkpoint(local_ray, tmp_path):
    from stickslip.training.rllib_train import main

    def run(out: Path) -> dict[str, Any]:
        return main(["--env", "stickslip/Paper-v0", "--env-kwargs", json.dumps(SHORT), "--iterations", "2",
                     "--num-env-runners", "1", "--envs-per-runner", "2", "--vectorize-mode", "sync",
                     "--train-batch-size", "200", "--minibatch-size", "100", "--num-epochs", "1",
                     "--torch-threads", "1", "--seed", "1", "--out", str(out)])

    out = tmp_path / "run"
    first = run(out)
    saved = json.loads((out / "run.json").read_text())
    assert saved["env_id"] == "stickslip/Paper-v0" and saved["env_config"]["episode_s"] == 10.0
    assert [it["iteration"] for it in saved["iterations"]] == [1, 2]
    assert saved["timesteps"] == saved["iterations"][-1]["env_steps_sampled_lifetime"] >= 400
    assert all(math.isfinite(it["total_loss"]) for it in saved["iterations"])
    assert saved["iterations"][-1]["episode_return_mean"] is not None  # 100-step episodes ended
    assert saved["torch_threads"] == {"learner": 1, "env_runners": [1]}
    assert saved["config"]["vectorize_mode"] == "sync" and saved["config"]["seed"] == 1
    assert (out / "checkpoint" / "rllib_checkpoint.json").is_file()
    assert first["checkpoint"] == saved["checkpoint"]
    assert ray.is_initialized()  # main leaves a Ray it did not start running
    # the same seed, the same numbers
    second = run(tmp_path / "again")
    keys = ("episode_return_mean", "total_loss", "policy_loss", "vf_loss", "env_steps_sampled")
    assert [[it[k] for k in keys] for it in second["iterations"]] == [[it[k] for k in keys] for it in first["iterations"]]


@pytest.mark.parametrize("argv, message", [
    (["--env", "stickslip/Nope-v0"], "invalid choice"),
    (["--iterations", "0"], "--iterations = 0 is invalid"),
    (["--env-kwargs", "[1]"], "must be a JSON object"),
    (["--minibatch-size", "9000", "--train-batch-size", "100"], "--minibatch-size = 9000 is invalid"),
])
def test_rllib_train_bad_arguments(argv, message, capsys, tmp_path):
    from stickslip.training.rllib_train import parse_args

    with pytest.raises(SystemExit):
        parse_args([*argv, "--out", str(tmp_path)])
    assert message in capsys.readouterr().err
