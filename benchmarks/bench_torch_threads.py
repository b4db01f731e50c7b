"""PPO's speed with torch's default thread count against one thread, alone and two processes side by side.

    .venv/bin/python benchmarks/bench_torch_threads.py [--env stickslip/RealisticSensing-v0] [--steps 40960]

Prints env steps per second of each process; asserts nothing. On a 2-core machine two
processes with torch's default threads oversubscribe the cores.
"""

from __future__ import annotations

import argparse
import subprocess
import sys

CHILD = """
import sys, time, torch
torch.set_num_threads(int(sys.argv[1]))
import stickslip
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecMonitor
from stickslip.scenarios import env_config
from stickslip.sb3 import DrillStringVecEnv
env = VecMonitor(DrillStringVecEnv(16, config=env_config(sys.argv[2])))
m = PPO("MlpPolicy", env, n_steps=256, batch_size=512, n_epochs=5, seed=0,
        policy_kwargs=dict(net_arch=dict(pi=[64, 64], vf=[64, 64])))
n = int(sys.argv[3])
t = time.perf_counter(); m.learn(n); print(f"{n / (time.perf_counter() - t):.0f}")
"""


def run(threads: int, copies: int, env: str, steps: int) -> list[float]:
    ps = [subprocess.Popen([sys.executable, "-c", CHILD, str(threads), env, str(steps)], stdout=subprocess.PIPE, text=True)
          for _ in range(copies)]
    return [float(p.communicate()[0].strip().splitlines()[-1]) for p in ps]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="stickslip/RealisticSensing-v0")
    ap.add_argument("--steps", type=int, default=40960)
    a = ap.parse_args()
    import torch

    default = torch.get_num_threads()
    print(f"PPO, 16 native envs, {a.env}: env steps/s of each process")
    for copies in (2, 1):
        for threads in (default, 1):
            rates = run(threads, copies, a.env, a.steps)
            print(f"{copies} process(es), {threads} torch thread(s): " + ", ".join(f"{r:,.0f}" for r in rates))


if __name__ == "__main__":
    main()
