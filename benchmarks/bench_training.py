"""Where a PPO and a SAC training step spend their time, and which settings train fastest on this machine.

    .venv/bin/python benchmarks/bench_training.py profile [--algos ppo,sac] [--threads 1,2] [--env ID] [--quick]
    .venv/bin/python benchmarks/bench_training.py sweep   [--algos ppo,sac] [--threads 1] [--quick]
    .venv/bin/python benchmarks/bench_training.py learn   --algo ppo --settings n_envs=32,n_steps=128 [--seeds 0,1,2]
        [--timesteps 200000]
    (common: [--env stickslip/DrillString-v0] [--rayon-threads N] [--out DIR] [--json])

``profile``: the suite's settings (``envs/stickslip/training/configs/<algo>.yaml`` for ``--env``,
the native vector env ``stickslip.sb3.DrillStringVecEnv`` under ``VecMonitor``, as
``stickslip.training.train`` builds them) run for a few rollouts in a fresh process per torch
thread count, and the wall time is split into

* ``env``: the VecEnv's ``step_wait`` (of which ``native`` is the Rust batch step; the rest is
  the adapter's Python: the per-env info dicts, copies);
* ``policy``: the policy's forward pass while collecting (``policy.forward`` for PPO,
  ``policy.predict`` for SAC);
* ``rollout other``: the rest of ``collect_rollouts`` (SB3's buffers, callbacks, VecMonitor);
* ``learner``: ``model.train`` (the gradient steps);

with env steps per second overall. Each timing excludes a first warm-up rollout (SAC: the
random-action phase ``learning_starts`` is cut to one ``train_freq`` so the measured steps train).

``sweep``: the same timing for alternative settings that keep what is learned per sample about
the same (PPO: ``n_envs × n_steps`` and ``n_epochs`` fixed, so the samples per update and the
gradient steps per sample stay; SAC: the gradient steps per transition
``gradient_steps / (train_freq × n_envs)`` fixed), plus batch-size variants, which do change the
optimisation and need the ``learn`` check.

``learn``: trains the suite's settings and the given ``--settings`` over ``--seeds`` for
``--timesteps`` and prints each run's validation score (mean episode return of the deterministic
policy on the suite's validation episodes, as ``EvalCallback`` scores it) with the mean and
standard deviation over seeds: a setting "learns the same" when its mean is within the seed
spread of the suite's settings.

Asserts nothing. Figures are only meaningful on an otherwise idle machine (the load average is
printed with every table).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from typing import Any

#: The child: one (algo, torch threads, settings) run; prints one JSON line.
CHILD = r"""
import json, os, sys, time
spec = json.loads(sys.argv[1])
import torch
torch.set_num_threads(spec["threads"])
import numpy as np
from pathlib import Path
from stable_baselines3.common.vec_env import VecMonitor
import stickslip
from stickslip.scenarios import env_config
from stickslip.sb3 import DrillStringVecEnv
from stickslip.training.train import CONFIGS, load_hyperparams, make_model

algo, env_id = spec["algo"], spec["env"]
hp = load_hyperparams(CONFIGS / f"{algo}.yaml", env_id)
hp.update(spec["settings"])
n_envs = int(hp.get("n_envs", 1))
cfg = env_config(env_id, dict(hp.get("env_kwargs") or {}))
mode = spec["mode"]
if mode == "profile" and algo == "sac":
    hp["learning_starts"] = int(hp.get("train_freq", 1)) * n_envs  # train from the first rollout on
vec = DrillStringVecEnv(n_envs, config=cfg)
env = VecMonitor(vec)
model = make_model(algo, hp, env, spec["seed"], None)
env.seed(spec["seed"] * 1000)

T = {"env": 0.0, "native": 0.0, "policy": 0.0, "rollout": 0.0, "learner": 0.0}
on = [False]  # timing switched on after the warm-up


def timed(key, f):
    def g(*a, **k):
        if not on[0]:
            return f(*a, **k)
        t = time.perf_counter()
        try:
            return f(*a, **k)
        finally:
            T[key] += time.perf_counter() - t
    return g


vec.step_wait = timed("env", vec.step_wait)
vec._b.step_checked = timed("native", vec._b.step_checked)  # the adapter's Rust batch step (step_wait calls it)
if algo == "ppo":
    model.policy.forward = timed("policy", model.policy.forward)
else:
    model.policy.predict = timed("policy", model.policy.predict)
model.train = timed("learner", model.train)
model.collect_rollouts = timed("rollout", model.collect_rollouts)

if mode in ("profile", "sweep"):
    if algo == "ppo":
        per = n_envs * int(hp["n_steps"])
        warm, steps = per, per * spec["rollouts"]
    else:
        warm = max(int(hp["learning_starts"]) + 64 * n_envs, 256)
        steps = spec["sac_steps"]
    model.learn(warm)  # the first rollout and update: allocations, torch's first calls
    on[0] = True
    s0 = model.num_timesteps
    t = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    wall = time.perf_counter() - t
    done = model.num_timesteps - s0
    out = {k: v for k, v in T.items()}
    out.update(wall=wall, steps=done, steps_per_s=done / wall, threads=torch.get_num_threads(),
               hp={k: hp[k] for k in ("n_envs", "n_steps", "batch_size", "n_epochs", "train_freq", "gradient_steps",
                                      "learning_starts") if k in hp})
else:  # learn: train, then score on the validation episodes
    from stable_baselines3.common.evaluation import evaluate_policy
    from stickslip.evaluation import validation_seeds
    t = time.perf_counter()
    model.learn(spec["timesteps"])
    wall = time.perf_counter() - t
    n_val = spec["n_val"]
    ev = VecMonitor(DrillStringVecEnv(n_val, config=cfg, reset_seed=validation_seeds(1)[0]))
    mean, std = evaluate_policy(model, ev, n_eval_episodes=n_val, deterministic=True)
    out = {"score": float(mean), "score_std": float(std), "wall": wall, "steps": int(model.num_timesteps),
           "steps_per_s": model.num_timesteps / wall, "threads": torch.get_num_threads()}
print(json.dumps(out))
"""


def child(spec: dict[str, Any], rayon_threads: int | None) -> dict[str, Any]:
    env = dict(os.environ)
    if rayon_threads:
        env["RAYON_NUM_THREADS"] = str(rayon_threads)
    r = subprocess.run([sys.executable, "-c", CHILD, json.dumps(spec)], env=env, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{spec}: failed\n{r.stderr.strip()[-3000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def parse_settings(text: str) -> dict[str, Any]:
    """``n_envs=32,n_steps=128`` -> {"n_envs": 32, "n_steps": 128}."""
    out: dict[str, Any] = {}
    for part in filter(None, text.split(",")):
        k, sep, v = part.partition("=")
        if not sep:
            raise ValueError(f"--settings entry {part!r} is invalid: must be key=value")
        out[k.strip()] = int(v) if v.strip().lstrip("-").isdigit() else float(v)
    return out


def sweep_settings(algo: str, base: dict[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    """Alternatives to the suite's settings: first those that keep what is learned per sample
    (see the module docstring), then batch-size variants (marked: they need the ``learn`` check)."""
    rows: list[tuple[str, dict[str, Any]]] = [("suite", {})]
    if algo == "ppo":
        per = int(base["n_envs"]) * int(base["n_steps"])
        for n in (8, 32, 64, 128):
            if n != base["n_envs"] and per % n == 0:
                rows.append(("same per sample", {"n_envs": n, "n_steps": per // n}))
        for bs in (256, 1024, 2048):
            if bs != base["batch_size"] and per % bs == 0:
                rows.append(("changes optimisation", {"batch_size": bs}))
    else:
        ratio = int(base["gradient_steps"]) / (int(base["train_freq"]) * int(base["n_envs"]))
        for n in (1, 2, 8, 16):
            for gs in (1, 2, 4, 8):
                tf = gs / (ratio * n)
                if n != base["n_envs"] and tf >= 1 and abs(tf - round(tf)) < 1e-9:
                    rows.append(("same per transition", {"n_envs": n, "train_freq": int(round(tf)), "gradient_steps": gs}))
                    break
        for bs in (128, 512):
            rows.append(("changes optimisation", {"batch_size": bs}))
    return rows


_SHORT = {"n_envs": "envs", "n_steps": "steps", "batch_size": "batch", "n_epochs": "epochs", "train_freq": "freq",
          "gradient_steps": "grad", "learning_starts": None}


def hp_label(hp: dict[str, Any]) -> str:
    """``envs=16 steps=256 batch=512 epochs=5``: the settings that matter for speed."""
    return " ".join(f"{_SHORT[k]}={v}" for k, v in hp.items() if _SHORT.get(k))


def print_profile(rows: list[tuple[str, str, dict[str, Any]]]) -> None:
    print(f"{'algo':4s} {'threads':>7s} {'settings':42s} {'steps/s':>8s}  {'env':>6s} {'(native)':>8s} {'policy':>7s} "
          f"{'roll.other':>10s} {'learner':>7s} {'other':>6s}  (share of wall time)")
    for algo, label, d in rows:
        w = d["wall"]
        other_roll = d["rollout"] - d["env"] - d["policy"]
        other = w - d["rollout"] - d["learner"]
        print(f"{algo:4s} {d['threads']:7d} {label:42s} {d['steps_per_s']:8.0f}  {d['env'] / w:6.1%} {d['native'] / w:8.1%} "
              f"{d['policy'] / w:7.1%} {other_roll / w:10.1%} {d['learner'] / w:7.1%} {other / w:6.1%}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mode", choices=("profile", "sweep", "learn"))
    ap.add_argument("--algos", default="ppo,sac")
    ap.add_argument("--algo", default=None, help="learn: the algorithm")
    ap.add_argument("--threads", default="1,2", help="torch thread counts (default 1,2; sweep and learn use the first)")
    ap.add_argument("--env", default="stickslip/DrillString-v0")
    ap.add_argument("--quick", action="store_true", help="one PPO rollout, 512 SAC steps: a smoke run")
    ap.add_argument("--rollouts", type=int, default=3, help="PPO rollouts (+ updates) timed (default 3)")
    ap.add_argument("--sac-steps", type=int, default=4096, help="SAC env steps timed (default 4096)")
    ap.add_argument("--rayon-threads", type=int, default=None, help="RAYON_NUM_THREADS of the children (default unset)")
    ap.add_argument("--settings", default="", help="learn: the alternative settings, key=value,...")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--timesteps", type=int, default=None, help="learn: timesteps per run (default the config's)")
    ap.add_argument("--n-val", type=int, default=16, help="learn: validation episodes")
    ap.add_argument("--json", type=str, default=None, help="also write the results to this JSON file")
    a = ap.parse_args(argv)
    threads = [int(t) for t in a.threads.split(",") if t]
    if not threads or min(threads) < 1:
        ap.error(f"--threads = {a.threads!r} is invalid: positive integers")
    algos = [x for x in a.algos.split(",") if x]
    if any(x not in ("ppo", "sac") for x in algos):
        ap.error(f"--algos = {a.algos!r} is invalid: a subset of ppo,sac")
    rollouts = 1 if a.quick else a.rollouts
    sac_steps = 512 if a.quick else a.sac_steps
    print(f"{a.env}; cores {os.cpu_count()}; load average {load()} at the start", flush=True)
    results: list[dict[str, Any]] = []

    def spec(algo: str, th: int, settings: dict[str, Any], mode: str) -> dict[str, Any]:
        return {"algo": algo, "env": a.env, "threads": th, "settings": settings, "mode": mode, "seed": 0,
                "rollouts": rollouts, "sac_steps": sac_steps}

    if a.mode == "profile":
        rows = []
        for algo in algos:
            for th in threads:
                d = child(spec(algo, th, {}, "profile"), a.rayon_threads)
                rows.append((algo, "suite: " + hp_label(d["hp"]), d))
                results.append({"algo": algo, "settings": "suite", **d})
        print_profile(rows)
    elif a.mode == "sweep":
        from stickslip.training.train import CONFIGS, load_hyperparams

        rows = []
        for algo in algos:
            base = load_hyperparams(CONFIGS / f"{algo}.yaml", a.env)
            for kind, s in sweep_settings(algo, base):
                d = child(spec(algo, threads[0], s, "sweep"), a.rayon_threads)
                label = ("suite: " if not s else "") + hp_label(d["hp"]) + (" *" if kind.startswith("changes") else "")
                rows.append((algo, label, d))
                results.append({"algo": algo, "kind": kind, "settings": s, **d})
        print_profile(rows)
        print("* changes the optimisation (batch size): check with `learn` before adopting")
    else:
        algo = a.algo or algos[0]
        seeds = [int(s) for s in a.seeds.split(",") if s]
        alt = parse_settings(a.settings)
        for label, s in (("suite", {}), (a.settings or "suite", alt)) if alt else (("suite", {}),):
            scores = []
            for seed in seeds:
                sp = spec(algo, threads[0], s, "learn")
                sp.update(seed=seed, timesteps=a.timesteps if a.timesteps else _config_timesteps(algo, a.env),
                          n_val=a.n_val)
                d = child(sp, a.rayon_threads)
                scores.append(d["score"])
                results.append({"algo": algo, "settings": s, "seed": seed, **d})
                print(f"{algo} {label:30s} seed {seed}: validation score {d['score']:.3f}, {d['steps_per_s']:.0f} steps/s",
                      flush=True)
            sd = statistics.stdev(scores) if len(scores) > 1 else float("nan")
            print(f"{algo} {label:30s} mean {statistics.mean(scores):.3f} ± {sd:.3f} (std over {len(scores)} seeds)")
    print(f"load average {load()} at the end")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"mode": a.mode, "env": a.env, "load_end": os.getloadavg(), "time": time.strftime("%Y-%m-%d %H:%M:%S"),
                       "results": results}, f, indent=1)
    return 0


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def _config_timesteps(algo: str, env: str) -> int:
    from stickslip.training.train import CONFIGS, load_hyperparams

    return int(load_hyperparams(CONFIGS / f"{algo}.yaml", env).get("n_timesteps", 100_000))


if __name__ == "__main__":
    raise SystemExit(main())
