"""Train a PPO controller with Ray RLlib (new API stack) on a stickslip env.

    python -m stickslip.training.rllib_train --env stickslip/Paper-v0 --iterations 20 --num-env-runners 2
        --envs-per-runner 16 [--vectorize-mode vector_entry_point] [--address auto] [--num-cpus 2]
        [--torch-threads 1] [--seed 0] [--env-kwargs '{"episode_s": 120}'] [--pip dist/stickslip-*.whl]
        --out runs/rllib_paper_s0

The env is named by its Gymnasium id: ``import stickslip`` makes every stickslip id an
RLlib env name (:mod:`stickslip.rllib`), so the remote env runners build it
themselves. ``--address`` joins a running Ray cluster (``auto``: the local node's);
without it a local Ray with ``--num-cpus`` CPUs and no dashboard is started. On a
cluster the workers need stickslip installed: ``--pip`` ships a wheel or a
requirement (``stickslip[ray]``) to them through Ray's ``runtime_env``.

Each env runner steps its ``--envs-per-runner`` environments as one native vector env
(``--vectorize-mode vector_entry_point``, the default) or as RLlib's ``SyncVectorEnv``
of single envs (``sync``). torch runs ``--torch-threads`` threads (default 1) in this
process (which holds the learner) and in every env runner (``OMP_NUM_THREADS`` and
``MKL_NUM_THREADS`` in the job's ``runtime_env``, and ``torch.set_num_threads`` when
a runner builds its env); the thread counts actually seen are recorded.

The run folder gets ``run.json`` (the command, env id and options, the PPO settings,
per iteration the mean episode return, the env steps sampled, the losses and the
wall time in seconds, the torch threads of learner and runners, package versions)
and ``checkpoint/`` (``Algorithm.save_to_path``; restore with
``ray.rllib.algorithms.algorithm.Algorithm.from_checkpoint``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

import stickslip
from stickslip.rllib import VECTORIZE_MODE, env_ids
from stickslip.scenarios import env_config
from stickslip.training.paths import portable_command

__all__ = ["main", "build_config", "parse_args"]

VECTORIZE_MODES = ("vector_entry_point", "sync", "async")


def _positive_int(name: str, lo: int = 1, hi: int = 1_000_000):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} = {text!r} is invalid: must be an integer in [{lo}, {hi}]") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"{name} = {v} is invalid: must be an integer in [{lo}, {hi}]")
        return v
    return parse


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line (see the module docstring)."""
    p = argparse.ArgumentParser(prog="python -m stickslip.training.rllib_train", description=__doc__.split("\n")[0])
    p.add_argument("--env", default="stickslip/Paper-v0", choices=env_ids(), help="a registered stickslip id")
    p.add_argument("--env-kwargs", default="{}", help="JSON: EnvConfig fields to override (RLlib's env_config)")
    p.add_argument("--iterations", type=_positive_int("--iterations", 1, 100_000), default=10)
    p.add_argument("--num-env-runners", type=_positive_int("--num-env-runners", 0, 10_000), default=1,
                   help="remote env runners (0: sample in this process)")
    p.add_argument("--envs-per-runner", type=_positive_int("--envs-per-runner", 1, 100_000), default=16)
    p.add_argument("--vectorize-mode", default=VECTORIZE_MODE, choices=VECTORIZE_MODES,
                   help="RLlib's gym_env_vectorize_mode (vector_entry_point: the native vector env)")
    p.add_argument("--train-batch-size", type=_positive_int("--train-batch-size", 2), default=4096,
                   help="env steps per iteration")
    p.add_argument("--minibatch-size", type=_positive_int("--minibatch-size", 1), default=512)
    p.add_argument("--num-epochs", type=_positive_int("--num-epochs", 1, 1000), default=5)
    p.add_argument("--lr", type=float, default=3e-4, help="Adam learning rate")
    p.add_argument("--gamma", type=float, default=0.98, help="discount per control interval")
    p.add_argument("--address", default=None, help="a running Ray cluster's address ('auto': this node's)")
    p.add_argument("--num-cpus", type=_positive_int("--num-cpus", 1, 100_000), default=None,
                   help="CPUs of the local Ray (default: num-env-runners + 1); not with --address")
    p.add_argument("--pip", action="append", default=[],
                   help="a pip requirement or wheel path installed on the workers (runtime_env), repeatable")
    p.add_argument("--torch-threads", type=_positive_int("--torch-threads", 1, 1024), default=1)
    p.add_argument("--seed", type=_positive_int("--seed", 0, 2**31 - 1), default=0)
    p.add_argument("--out", type=Path, required=True, help="run folder (run.json, checkpoint/)")
    args = p.parse_args(argv)
    try:
        kw = json.loads(args.env_kwargs)
    except json.JSONDecodeError as err:
        p.error(f"--env-kwargs = {args.env_kwargs!r} is not JSON: {err}")
    if not isinstance(kw, dict):
        p.error(f"--env-kwargs = {args.env_kwargs!r} is invalid: must be a JSON object of EnvConfig fields")
    args.env_kwargs = kw
    if args.minibatch_size > args.train_batch_size:
        p.error(f"--minibatch-size = {args.minibatch_size} is invalid: must be <= --train-batch-size = {args.train_batch_size}")
    if not 0.0 < args.gamma <= 1.0:
        p.error(f"--gamma = {args.gamma} is invalid: must be in (0, 1]")
    if not 0.0 < args.lr < 1.0:
        p.error(f"--lr = {args.lr} is invalid: must be in (0, 1)")
    if args.address is not None and args.num_cpus is not None:
        p.error("--num-cpus is for a local Ray only: the cluster at --address has its own CPUs")
    return args


def _set_runner_threads(n: int):
    """An ``on_environment_created`` callback setting torch's threads in each env runner."""
    def callback(**_: Any) -> None:
        import torch

        torch.set_num_threads(n)
    return callback


def build_config(args: argparse.Namespace) -> Any:
    """The PPOConfig (new API stack) of the command line."""
    from ray.rllib.algorithms.ppo import PPOConfig

    return (
        PPOConfig()
        .environment(args.env, env_config=dict(args.env_kwargs))
        .env_runners(num_env_runners=args.num_env_runners, num_envs_per_env_runner=args.envs_per_runner,
                     gym_env_vectorize_mode=args.vectorize_mode)
        .training(train_batch_size_per_learner=args.train_batch_size, minibatch_size=args.minibatch_size,
                  num_epochs=args.num_epochs, lr=args.lr, gamma=args.gamma)
        .callbacks(on_environment_created=_set_runner_threads(args.torch_threads))
        .debugging(seed=args.seed)
    )


def _finite(x: Any) -> float | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _iteration_record(i: int, result: dict[str, Any], wall_s: float) -> dict[str, Any]:
    runners = result.get("env_runners", {})
    learner = result.get("learners", {}).get("default_policy", {})
    return {
        "iteration": i,
        "episode_return_mean": _finite(runners.get("episode_return_mean")),
        "episode_len_mean": _finite(runners.get("episode_len_mean")),
        "num_episodes": int(runners.get("num_episodes", 0) or 0),
        "env_steps_sampled": int(runners.get("num_env_steps_sampled", 0) or 0),
        "env_steps_sampled_lifetime": int(runners.get("num_env_steps_sampled_lifetime", 0) or 0),
        "total_loss": _finite(learner.get("total_loss")),
        "policy_loss": _finite(learner.get("policy_loss")),
        "vf_loss": _finite(learner.get("vf_loss")),
        "entropy": _finite(learner.get("entropy")),
        "wall_s": wall_s,
    }


def _versions() -> dict[str, str]:
    import gymnasium
    import ray
    import torch

    return {"stickslip": stickslip.__version__, "ray": ray.__version__, "torch": torch.__version__,
            "gymnasium": gymnasium.__version__, "python": platform.python_version()}


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Run the training of the command line ``argv``; returns what it writes to ``run.json``."""
    args = parse_args(argv)
    cfg = env_config(args.env, args.env_kwargs)  # bad options fail here, before Ray starts

    import ray
    import torch

    threads = str(args.torch_threads)
    os.environ["OMP_NUM_THREADS"] = os.environ["MKL_NUM_THREADS"] = threads
    torch.set_num_threads(args.torch_threads)
    runtime_env: dict[str, Any] = {"env_vars": {"OMP_NUM_THREADS": threads, "MKL_NUM_THREADS": threads}}
    if args.pip:
        runtime_env["pip"] = list(args.pip)
    started_ray = False
    if not ray.is_initialized():
        if args.address is not None:
            ray.init(address=args.address, runtime_env=runtime_env)
        else:
            ray.init(num_cpus=args.num_cpus or args.num_env_runners + 1, include_dashboard=False,
                     runtime_env=runtime_env)
        started_ray = True

    args.out.mkdir(parents=True, exist_ok=True)
    algo = build_config(args).build_algo()
    iterations: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    try:
        for i in range(1, args.iterations + 1):
            result = algo.train()
            rec = _iteration_record(i, result, time.perf_counter() - t0)
            iterations.append(rec)
            ret = rec["episode_return_mean"]
            print(f"iteration {i}/{args.iterations}: env steps {rec['env_steps_sampled_lifetime']}, "
                  f"episode return mean {'n/a' if ret is None else f'{ret:.3f}'}, "
                  f"total loss {rec['total_loss']}, {rec['wall_s']:.1f} s", flush=True)
        wall_s = time.perf_counter() - t0
        checkpoint = algo.save_to_path(str((args.out / "checkpoint").resolve()))
        runner_threads = algo.env_runner_group.foreach_env_runner(
            lambda runner: __import__("torch").get_num_threads(), local_env_runner=False)
    finally:
        algo.stop()
        if started_ray:
            ray.shutdown()

    run = {
        "algo": "ppo",
        "library": "ray.rllib (new API stack)",
        "env_id": args.env,
        "env_kwargs": args.env_kwargs,
        "env_config": dataclasses.asdict(cfg),
        "config": {k: v for k, v in vars(args).items() if k not in ("out", "env_kwargs")},
        "iterations": iterations,
        "timesteps": iterations[-1]["env_steps_sampled_lifetime"] if iterations else 0,
        "wall_s": wall_s,
        "torch_threads": {"learner": torch.get_num_threads(), "env_runners": list(runner_threads)},
        "checkpoint": Path(str(checkpoint)).relative_to(args.out.resolve()).as_posix(),  # relative to the run folder
        "command": portable_command(["", *(sys.argv[1:] if argv is None else argv)], "stickslip.training.rllib_train"),
        "versions": _versions(),
    }
    (args.out / "run.json").write_text(json.dumps(run, indent=2, default=str) + "\n")
    print(f"wrote {args.out / 'run.json'} and {checkpoint}")
    return run


if __name__ == "__main__":
    main()
