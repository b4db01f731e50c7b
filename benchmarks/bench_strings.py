"""The Randomised scenario in the native vector env, today against a baseline package, alternately.

    .venv/bin/python benchmarks/bench_strings.py --baseline DIR [--envs 16 64] [--rounds 3] [--steps 300]
        [--what randomised|default|single]

``DIR`` holds a ``stickslip`` package (its Python files and its built ``_native``), e.g. a copy
of ``envs/stickslip`` made after building an earlier commit. Each measurement runs in its own
process (``PYTHONPATH=DIR`` for the baseline), baseline and today alternating, so that both see
the same machine load. A measurement: ``DrillStringVectorEnv(n)`` of the Randomised scenario
(the registered id's configuration, whatever its version), reset with seed 0 (not timed), then
``--steps`` steps of fixed random actions (timed; no episode ends within them). Prints env-steps/s
per round and the median ratio. ``--what default`` steps ``EnvConfig()`` instead (the per-call
cost of small batches), ``--what single`` the single env through ``gymnasium.make`` (``--envs``
ignored: one env). It asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time


def child(n: int, steps: int, what: str) -> None:
    import gymnasium as gym
    import numpy as np

    import stickslip as ss
    from stickslip import scenarios
    from stickslip.vector import DrillStringVectorEnv

    name = scenarios.scenario("Randomised").id if what == "randomised" else ss.ENV_ID
    cfg = scenarios.config("Randomised") if what == "randomised" else ss.EnvConfig(episode_s=1e4)
    acts = np.random.default_rng(0).uniform(-1, 1, (steps, n, 2)).astype(np.float32)
    per_env = False
    if what == "single":
        e = gym.make(ss.ENV_ID, config=cfg, max_episode_steps=10**6)
        e.reset(seed=0)
        n = 1
        t = time.perf_counter()
        for a in acts:
            e.step(a[0])
    else:
        v = DrillStringVectorEnv(n, config=cfg)
        v.reset(seed=0)
        per_env = bool(getattr(v._b, "per_env", False))
        t = time.perf_counter()
        for a in acts:
            v.step(a)
    dt = time.perf_counter() - t
    print(json.dumps({"id": name, "rate": n * steps / dt, "per_env": per_env}))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", required=True, help="a directory holding a baseline stickslip package")
    ap.add_argument("--envs", type=int, nargs="+", default=[16, 64])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--what", choices=["randomised", "default", "single"], default="randomised")
    ap.add_argument("--child", type=int, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child:
        child(a.child, a.steps, a.what)
        return 0
    with open("/proc/cpuinfo") as f:
        cpu = next((ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")), "?")
    from stickslip import _native

    print(f"CPU: {cpu}; SIMD path {_native.simd_path()[0]} (today's build); load average {os.getloadavg()[0]:.1f}")
    for n in [1] if a.what == "single" else a.envs:
        got: dict[str, list[float]] = {"baseline": [], "today": []}
        for r in range(a.rounds):
            for which in ("baseline", "today"):
                env = dict(os.environ)
                if which == "baseline":
                    env["PYTHONPATH"] = a.baseline
                out = subprocess.run([sys.executable, __file__, "--baseline", a.baseline, "--child", str(n),
                                      "--steps", str(a.steps), "--what", a.what], env=env, capture_output=True, text=True, check=True)
                d = json.loads(out.stdout.strip().splitlines()[-1])
                got[which].append(d["rate"])
                print(f"{n:3d} envs round {r}: {which:8s} {d['id']:26s} {'engine per env' if d['per_env'] else a.what:14s}"
                      f" {d['rate']:9.0f} env-steps/s")
        ratios = [t / b for t, b in zip(got["today"], got["baseline"])]
        print(f"{n:3d} envs: baseline {statistics.median(got['baseline']):.0f}, today {statistics.median(got['today']):.0f} "
              f"env-steps/s (medians); today/baseline per round {', '.join(f'{x:.2f}' for x in ratios)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
