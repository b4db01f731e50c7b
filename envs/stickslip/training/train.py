"""Train a PPO, SAC or recurrent PPO (sb3-contrib's RecurrentPPO, ``ppo_lstm``) controller on the native vector env.

    python -m stickslip.training.train --algo ppo|sac|ppo_lstm [--env stickslip/RealisticSensing-v0] [--config envs/stickslip/training/configs/ppo.yaml]
        [--env-kwargs '{"episode_s": 120}'] [--seed 0] [--timesteps N] [--torch-threads 1] [--out runs/ppo_s0]

Hyperparameters come from a YAML file in rl_zoo3's format: a mapping from the env
id to ``n_envs``, ``n_timesteps``, ``policy``, ``policy_kwargs``, ``env_kwargs``
(the scenario's options: any :class:`stickslip.EnvConfig` field) and the
algorithm's own arguments. ``--env-kwargs`` (JSON) adds to the YAML's. rl_zoo3's
``frame_stack: k`` is read as ``observation_history: k`` (the env stacks the last ``k``
intervals' observations itself, in Rust, newest first: not ``VecFrameStack``'s oldest-first
order); ``normalize`` is refused (the observations are already normalised in the env, and a
``VecNormalize`` statistic would not be saved with the model), and so are ``env_wrapper`` and
``callback`` (not part of a run this module can record and rebuild). The algorithms are
rl_zoo3's names: ``ppo``, ``sac`` and ``ppo_lstm`` (``sb3_contrib.RecurrentPPO`` with
``MlpLstmPolicy``). The run
folder gets: ``model.zip`` (final), ``best_model.zip`` (best on the validation
episodes of the evaluation callback, a separate env with seeds disjoint from
training and from the held-out test seeds), ``checkpoints/``, tensorboard logs in
``tb/``, and ``run.json`` with the env id and options, the full env configuration, the reward
function's name (``env_kwargs`` may name a registered one: ``{"reward_fn": "default"}``),
the hyperparameters, torch's thread count, the command line and the package
versions (paths in it relative to the repository, :mod:`stickslip.training.paths`) (``stickslip.training.evaluate`` rebuilds exactly that env from it). A progress bar
shows the training; Ctrl-C saves ``model.zip`` before exiting.

torch runs with ``--torch-threads`` threads (default 1): with other work beside it
(another run, the env's own threads) the default thread count made PPO several
times slower than 1 thread on the 2-core machines here.
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

import stickslip
from stickslip._files import atomic_write_text, out_dir
from stickslip.env import REWARD_FNS, EnvConfig
from stickslip.env import reward_fn_named as reward_named
from stickslip.evaluation import TRAIN_SEED_MAX, validation_seeds
from stickslip.scenarios import env_config
from stickslip.training.paths import portable, portable_command

ALGOS = ("ppo", "sac", "ppo_lstm")
#: Each algorithm's SB3 class name (the label of its agents in reports).
ALGO_CLASSES = {"ppo": "PPO", "sac": "SAC", "ppo_lstm": "RecurrentPPO"}
CONFIGS = Path(__file__).parent / "configs"
#: rl_zoo3 keys that are not constructor arguments of the algorithm.
_ZOO_KEYS = {"n_envs", "n_timesteps", "policy", "policy_kwargs", "normalize", "env_wrapper", "frame_stack", "callback",
             "env_kwargs"}


def load_hyperparams(path: Path, env_id: str = stickslip.ENV_ID) -> dict[str, Any]:
    """The hyperparameters of ``env_id`` from an rl_zoo3-format YAML file."""
    if not path.is_file():
        raise FileNotFoundError(f"config file {path} does not exist")
    doc = yaml.safe_load(path.read_text())
    if not isinstance(doc, dict) or env_id not in doc:
        keys = sorted(doc) if isinstance(doc, dict) else []
        raise ValueError(f"{path} has no entry for {env_id!r} (it has {keys}; rl_zoo3 format: env id -> hyperparameters)")
    hp = dict(doc[env_id])
    why = {
        "normalize": "the env's observations are already normalised (OBS_BOUND) and a VecNormalize statistic "
                     "would not be saved with the model",
        "env_wrapper": "a run records only the env's configuration, so a wrapper could not be rebuilt for evaluation",
        "callback": "a run records only the env's configuration and hyperparameters",
    }
    for k, reason in why.items():
        if hp.get(k):
            raise ValueError(f"{path}: {k!r} is not supported by stickslip.training.train ({reason})")
    if not isinstance(hp.get("env_kwargs", {}), dict):
        raise ValueError(f"{path}: env_kwargs of {env_id} must be a mapping of EnvConfig fields")
    fs = hp.pop("frame_stack", None)
    if fs is not None and fs is not False:
        if isinstance(fs, bool) or not isinstance(fs, int) or fs < 1:
            raise ValueError(f"{path}: frame_stack = {fs!r} is invalid: must be an integer >= 1 (read as "
                             "observation_history)")
        kw = dict(hp.get("env_kwargs") or {})
        if kw.get("observation_history", fs) != fs:
            raise ValueError(f"{path}: frame_stack = {fs} and env_kwargs' observation_history = "
                             f"{kw['observation_history']} disagree (frame_stack is read as observation_history)")
        kw["observation_history"] = fs
        hp["env_kwargs"] = kw
    return hp


def policy_kwargs(text: Any) -> dict[str, Any]:
    """rl_zoo3 writes policy_kwargs as a Python expression such as ``dict(net_arch=[64, 64])``."""
    if text is None:
        return {}
    if isinstance(text, dict):
        return text
    import torch.nn as nn

    try:
        v = eval(str(text), {"__builtins__": {}}, {"dict": dict, "nn": nn, "list": list})  # noqa: S307 (config file)
    except Exception as e:  # noqa: BLE001
        raise ValueError(f"policy_kwargs = {text!r} could not be read: {e}") from None
    if not isinstance(v, dict):
        raise ValueError(f"policy_kwargs = {text!r} must evaluate to a dict")
    return v


def versions() -> dict[str, str]:
    import gymnasium
    import sb3_contrib
    import stable_baselines3
    import torch

    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=False,
                                cwd=Path(__file__).parent).stdout.strip()
    except OSError:
        commit = ""
    return {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "torch": torch.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "sb3_contrib": sb3_contrib.__version__,
        "gymnasium": gymnasium.__version__,
        "stickslip": stickslip.__version__,
        "git_commit": commit,
    }


def make_model(algo: str, hp: dict[str, Any], env: Any, seed: int, tb: str | None, verbose: int = 0) -> Any:
    from sb3_contrib import RecurrentPPO
    from stable_baselines3 import PPO, SAC

    cls = {"ppo": PPO, "sac": SAC, "ppo_lstm": RecurrentPPO}[algo]
    kwargs = {k: v for k, v in hp.items() if k not in _ZOO_KEYS}
    default_policy = "MlpLstmPolicy" if algo == "ppo_lstm" else "MlpPolicy"
    return cls(hp.get("policy", default_policy), env, seed=seed, tensorboard_log=tb, verbose=verbose,
               policy_kwargs=policy_kwargs(hp.get("policy_kwargs")), **kwargs)


def set_torch_threads(n: int) -> int:
    """Set torch's intra-op thread count for this process; returns what torch reports."""
    import torch

    if not isinstance(n, int) or n < 1:
        raise ValueError(f"torch threads = {n!r} is invalid: must be an integer >= 1")
    torch.set_num_threads(n)
    return int(torch.get_num_threads())


def train(
    algo: str,
    config_path: Path,
    out: Path,
    seed: int = 0,
    timesteps: int | None = None,
    env_config_override: EnvConfig | None = None,
    eval_freq: int = 10_000,
    n_eval_episodes: int = 16,
    progress_bar: bool = True,
    checkpoint_freq: int = 50_000,
    env_id: str = stickslip.ENV_ID,
    env_kwargs: dict[str, Any] | None = None,
    torch_threads: int = 1,
    command: list[str] | None = None,
) -> Path:
    """Train and save; returns the path of the final model. The env is ``env_id`` with
    the YAML's ``env_kwargs`` and then ``env_kwargs`` applied (``env_config_override``
    replaces the whole configuration, for tests). ``run.json`` records ``command`` (default:
    this process's command line), and every path in it relative to the repository
    (:mod:`stickslip.training.paths`)."""
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback, EvalCallback
    from stable_baselines3.common.vec_env import VecMonitor

    from stickslip.sb3 import DrillStringVecEnv

    if algo not in ALGOS:
        raise ValueError(f"algo = {algo!r} is invalid: must be one of {ALGOS}")
    if not 0 <= seed < TRAIN_SEED_MAX // 1000:
        raise ValueError(f"seed = {seed} is invalid: must be in [0, {TRAIN_SEED_MAX // 1000})")
    hp = load_hyperparams(Path(config_path), env_id)
    n_envs = int(hp.get("n_envs", 1))
    if not 1 <= n_envs <= 1000:
        raise ValueError(f"n_envs = {n_envs} is invalid: must be in [1, 1000]")
    total = int(timesteps if timesteps is not None else hp.get("n_timesteps", 1e5))
    if total < 1:
        raise ValueError(f"timesteps = {total} is invalid: must be >= 1")
    kwargs = dict(hp.get("env_kwargs") or {})
    kwargs.update(env_kwargs or {})
    cfg = env_config_override if env_config_override is not None else env_config(env_id, kwargs)
    reward_name = kwargs.get("reward_fn", "default")
    if not isinstance(reward_name, str):
        raise ValueError(f"env_kwargs['reward_fn'] = {reward_name!r} must be the name of a registered reward function "
                         f"({sorted(REWARD_FNS)}): a run records its reward by name")
    reward_named(reward_name)  # an unknown name fails here
    threads = set_torch_threads(torch_threads)
    out = out_dir(out)

    env = VecMonitor(DrillStringVecEnv(n_envs, config=cfg, reward_fn=reward_name))
    # the same validation episodes at every evaluation, so that "best" is not picked on noise
    eval_env = VecMonitor(DrillStringVecEnv(n_eval_episodes, config=cfg, reset_seed=validation_seeds(1)[0],
                                            reward_fn=reward_name))
    model = make_model(algo, hp, env, seed, str(out / "tb"))
    # after the model: SB3 seeds the env with `seed` while it is built; training sub-env i
    # must use seed*1000 + i, below the evaluation and validation seeds
    env.seed(seed * 1000)
    run = {
        "algo": algo,
        "seed": seed,
        "timesteps": total,
        "env_id": env_id,
        "env_kwargs": kwargs if env_config_override is None else None,
        "env_config": cfg.to_dict(),
        "reward_fn": reward_name,
        "torch_threads": threads,
        "hyperparams": hp,
        "config_file": portable(config_path),
        "command": command if command is not None else portable_command(sys.argv),
        "versions": versions(),
        "started": time.strftime("%Y-%m-%d %H:%M:%S"),
    }
    atomic_write_text(out / "config.yaml", yaml.safe_dump({env_id: hp}))
    evalcb = EvalCallback(eval_env, n_eval_episodes=n_eval_episodes, eval_freq=max(eval_freq // n_envs, 1),
                          best_model_save_path=str(out), log_path=str(out / "eval"), deterministic=True, verbose=0)
    callbacks = CallbackList([
        CheckpointCallback(max(checkpoint_freq // n_envs, 1), str(out / "checkpoints"), name_prefix=algo), evalcb])
    final = out / "model.zip"
    t0 = time.perf_counter()
    try:
        atomic_write_text(out / "run.json", json.dumps(run, indent=1, default=str))
        model.learn(total_timesteps=total, callback=callbacks, progress_bar=progress_bar, tb_log_name=algo)
        run["validation"] = final_against_best(model, evalcb, eval_env, n_eval_episodes)
    except KeyboardInterrupt:
        model.save(final)
        print(f"\ninterrupted: saved {final} after {model.num_timesteps} steps", file=sys.stderr)
        raise SystemExit(130) from None
    finally:
        env.close()
        eval_env.close()
    model.save(final)
    run["finished"] = time.strftime("%Y-%m-%d %H:%M:%S")
    run["train_seconds"] = time.perf_counter() - t0
    run["num_timesteps"] = int(model.num_timesteps)
    atomic_write_text(out / "run.json", json.dumps(run, indent=1, default=str))
    return final


def final_against_best(model: Any, evalcb: Any, eval_env: Any, n_episodes: int) -> dict[str, Any]:
    """The final model against the best validation checkpoint (``best_model.zip``, which the
    evaluation and the suite use), on the same validation episodes: the best mean return and its
    step, the final model's mean return (evaluated now), and whether the final one is worse
    (``final_worse_than_best``; it "collapsed" when it is worse by more than the best's spread over
    the validation episodes, ``final_collapsed``). Recorded in ``run.json`` as ``validation``."""
    from stable_baselines3.common.evaluation import evaluate_policy

    out = evaluate_policy(model, eval_env, n_eval_episodes=n_episodes, deterministic=True)
    final_mean = float(np.mean(out[0]))
    res = [np.asarray(r, dtype=float) for r in evalcb.evaluations_results]
    steps = [int(t) for t in evalcb.evaluations_timesteps]
    if not res:
        return {"evaluations": 0, "final_mean_reward": float(final_mean)}
    means = [float(r.mean()) for r in res]
    b = int(np.argmax(means))
    return {"evaluations": len(res), "best_mean_reward": means[b], "best_std_reward": float(res[b].std()),
            "best_at_timestep": steps[b], "final_mean_reward": float(final_mean),
            "final_worse_than_best": bool(final_mean < means[b]),
            "final_collapsed": bool(final_mean < means[b] - float(res[b].std()))}


def collapse_summary(run_files: list[Path]) -> dict[str, Any]:
    """How often the final model is worse than the best validation checkpoint, over the ``run.json``
    files given: the runs that record it (``validation``, written since issue 14), how many of them
    end worse than their best and how many collapse (:func:`final_against_best`), and the runs
    that do not record it."""
    rec: list[tuple[str, Any]] = []
    missing: list[tuple[str, Any]] = []
    for f in run_files:
        v = json.loads(Path(f).read_text()).get("validation")
        (rec if v and "best_mean_reward" in v else missing).append((portable(f), v))
    return {"recorded": len(rec), "final_worse_than_best": sum(v["final_worse_than_best"] for _, v in rec),
            "final_collapsed": sum(v["final_collapsed"] for _, v in rec), "not_recorded": [f for f, _ in missing],
            "runs": {f: v for f, v in rec}}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m stickslip.training.train", description=__doc__.splitlines()[0])
    ap.add_argument("--algo", required=True, choices=ALGOS)
    ap.add_argument("--env", default=stickslip.ENV_ID, help="registered env id, e.g. stickslip/DeepWell-v0")
    ap.add_argument("--config", type=Path, default=None, help="rl_zoo3-format YAML (default envs/stickslip/training/configs/<algo>.yaml)")
    ap.add_argument("--env-kwargs", default=None, help="JSON object of EnvConfig fields, added to the YAML's env_kwargs")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--timesteps", type=int, default=None, help="override n_timesteps of the config")
    ap.add_argument("--torch-threads", type=int, default=1, help="torch threads of this process (default 1)")
    ap.add_argument("--out", type=Path, default=None, help="run folder (default runs/<algo>_s<seed>)")
    ap.add_argument("--eval-freq", type=int, default=10_000, help="env steps between validation evaluations")
    ap.add_argument("--no-progress", action="store_true")
    a = ap.parse_args(argv)
    cfg_path = a.config or CONFIGS / f"{a.algo}.yaml"
    out = a.out or Path("runs") / f"{a.algo}_s{a.seed}"
    try:
        kw = json.loads(a.env_kwargs) if a.env_kwargs else {}
        if not isinstance(kw, dict):
            raise ValueError(f"--env-kwargs = {a.env_kwargs!r} must be a JSON object")
        final = train(a.algo, cfg_path, out, a.seed, a.timesteps, eval_freq=a.eval_freq, progress_bar=not a.no_progress,
                      env_id=a.env, env_kwargs=kw, torch_threads=a.torch_threads,
                      command=portable_command(["", *(sys.argv[1:] if argv is None else argv)], "stickslip.training.train"))
    except (ValueError, TypeError, FileNotFoundError, json.JSONDecodeError) as e:
        ap.error(str(e))
    print(f"saved {final} (best on validation: {out / 'best_model.zip'})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
