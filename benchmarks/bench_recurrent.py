"""Training speed of the recurrent agent (RecurrentPPO) against PPO, env steps per second.

    .venv/bin/python benchmarks/bench_recurrent.py [--env stickslip/DrillString-v0] [--timesteps 4096] [--rounds 2]
        [--threads 1] [--json]

Settings, each trained in a fresh process with ``--threads`` torch threads (default 1, as
``stickslip.training.train`` runs) on the native vector env under ``VecMonitor``, as the
training CLI builds it (``stickslip.training.train.make_model``), for ``--timesteps`` steps:

* ``ppo``: ``configs/ppo.yaml`` (the suite's PPO);
* ``ppo_lstm (ppo.yaml)``: RecurrentPPO with PPO's hyperparameters and sb3-contrib's default
  ``MlpLstmPolicy`` (an LSTM of 256 for the actor and another for the critic);
* ``ppo_lstm``: ``configs/ppo_lstm.yaml`` (the suite's RecurrentPPO settings);
* ``ppo (history 4)``: PPO with ``observation_history=4`` (the stacked-history alternative).

The settings alternate within each round, so that a change in the machine's load hits them all
alike; the table gives every round's figure. Asserts nothing; the load average is printed.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

CHILD = r"""
import json, sys, time
spec = json.loads(sys.argv[1])
import torch
torch.set_num_threads(spec["threads"])
from pathlib import Path
from stable_baselines3.common.vec_env import VecMonitor
from stickslip.scenarios import env_config
from stickslip.sb3 import DrillStringVecEnv
from stickslip.training import train as tr

hp = tr.load_hyperparams(tr.CONFIGS / (spec["config"] + ".yaml"), spec["env"])
hp.update(spec["override"])
kw = dict(hp.get("env_kwargs") or {}, **spec["env_kwargs"])
env = VecMonitor(DrillStringVecEnv(int(hp.get("n_envs", 1)), config=env_config(spec["env"], kw)))
model = tr.make_model(spec["algo"], hp, env, seed=0, tb=None)
t0 = time.perf_counter()
model.learn(total_timesteps=spec["timesteps"])
dt = time.perf_counter() - t0
print(json.dumps({"steps": int(model.num_timesteps), "seconds": dt}))
"""

SETTINGS = [
    ("ppo", "ppo", "ppo", {}, {}),
    ("ppo_lstm (ppo.yaml)", "ppo_lstm", "ppo", {"policy": "MlpLstmPolicy", "policy_kwargs": None}, {}),
    ("ppo_lstm", "ppo_lstm", "ppo_lstm", {}, {}),
    ("ppo (history 4)", "ppo", "ppo", {}, {"observation_history": 4}),
]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="stickslip/DrillString-v0")
    ap.add_argument("--timesteps", type=int, default=4096)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    rows: dict[str, list[float]] = {name: [] for name, *_ in SETTINGS}
    for _ in range(a.rounds):
        for name, algo, config, override, env_kwargs in SETTINGS:
            spec = {"algo": algo, "config": config, "override": override, "env_kwargs": env_kwargs, "env": a.env,
                    "timesteps": a.timesteps, "threads": a.threads}
            r = subprocess.run([sys.executable, "-c", CHILD, json.dumps(spec)], capture_output=True, text=True,
                               check=False)
            if r.returncode != 0:
                print(r.stderr[-3000:], file=sys.stderr)
                return 1
            out = json.loads(r.stdout.strip().splitlines()[-1])
            rows[name].append(out["steps"] / out["seconds"])
    load = " ".join(f"{x:.1f}" for x in os.getloadavg())
    if a.json:
        print(json.dumps({"env": a.env, "timesteps": a.timesteps, "threads": a.threads, "load": load, "steps_per_s": rows}))
        return 0
    print(f"{a.env}, {a.timesteps} steps per run, {a.threads} torch thread(s), load average {load} ({os.cpu_count()} CPUs)")
    print("| setting | env steps/s, each round |")
    print("|---|---|")
    for name, v in rows.items():
        print(f"| {name} | {', '.join(f'{x:.0f}' for x in v)} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
