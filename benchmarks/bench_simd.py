"""Speed of the kernels on every SIMD path this CPU has, measured in one run.

    .venv/bin/python benchmarks/bench_simd.py [--quick] [--paths avx512,avx2,scalar]

For each path (a fresh process with ``STICKSLIP_SIMD=<path>``) prints the time of the
paper's Monte Carlo (2000 samples × 200 s, default Params, seed 2016, all cores) and the
raw env batch's env steps per second (the native batch called directly with preallocated
buffers) for 1, 16 and 64 envs. ``--quick`` runs 20 s of the Monte Carlo. The baseline
(``scalar``) path runs a 20 s Monte Carlo and says so. It asserts nothing.

Run it with another build's package first on ``PYTHONPATH`` to compare builds in one run.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

CHILD = r"""
import json, os, sys, time
import numpy as np
import stickslip as ss
from stickslip import _native
from stickslip.env import Friction, Reset

def best(f, n):
    b = 1e9
    for _ in range(n):
        t = time.perf_counter(); f(); b = min(b, time.perf_counter() - t)
    return b

dur = float(sys.argv[1])
mc = best(lambda: ss.monte_carlo(ss.Params(duration_s=dur), n_samples=2000, seed=2016), 2)
cfg = ss.EnvConfig()
keys = _native.INFO_KEYS
raw = {}
for n in (1, 16, 64):
    b = _native.EnvBatch(cfg, n)
    obs = np.zeros((n, cfg.obs_dim), np.float32)
    info = np.zeros((n, len(keys)))
    b.reset(np.arange(n), [Reset(i, np.zeros(2), Friction(0.3, 0.3, 0.21, 0.9), None, "stiff_pi", 1.0, (), "stick_slip")
                           for i in range(n)], obs, info)
    r, c = np.zeros(n), np.zeros(n, np.uint8)
    a = np.tile([0.4, 0.2], (n, 1))
    steps = max(20, 8000 // n)

    def run():
        for _ in range(steps):
            b.step(a, obs, r, info, c)

    raw[n] = n * steps / best(run, 3)
path = _native.simd_path()[0] if hasattr(_native, "simd_path") else "native build"
print(json.dumps({"path": path, "mc_s": mc, "duration_s": dur, "raw": raw}))
"""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a 20 s Monte Carlo")
    ap.add_argument("--paths", default=None, help="comma-separated SIMD paths (default: every one this CPU has)")
    a = ap.parse_args(argv)
    from stickslip import _native

    paths = a.paths.split(",") if a.paths else list(reversed(_native.simd_path()[1]))
    print(f"cores: {os.cpu_count()}, load average {os.getloadavg()[0]:.2f}; Monte Carlo 2000 samples, seed 2016")
    print(f"{'path':12s} {'MC s':>8s} {'MC length':>10s} {'raw 1 env':>11s} {'raw 16':>11s} {'raw 64':>11s}  (env steps/s)")
    for p in paths:
        dur = 20.0 if (a.quick or p == "scalar") else 200.0
        env = dict(os.environ, STICKSLIP_SIMD=p)
        r = subprocess.run([sys.executable, "-c", CHILD, str(dur)], env=env, capture_output=True, text=True)
        if r.returncode != 0:
            print(f"{p:12s} failed: {r.stderr.strip().splitlines()[-1] if r.stderr.strip() else r.returncode}")
            continue
        d = json.loads(r.stdout.strip().splitlines()[-1])
        raw = d["raw"]
        print(f"{d['path']:12s} {d['mc_s']:8.3f} {d['duration_s']:9.0f}s {raw['1']:11.0f} {raw['16']:11.0f} {raw['64']:11.0f}")
    print(f"load average at the end {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
