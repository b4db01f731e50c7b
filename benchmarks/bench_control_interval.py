"""What a shorter control interval costs: native vector env steps/s at 0.1 s and 0.01 s.

    .venv/bin/python benchmarks/bench_control_interval.py [--rounds 5] [--seconds 0.5]

The native vector env (``DrillStringVectorEnv``) with 1 and 64 envs, at ``control_interval_s``
0.1 s (50 FE steps per env step) and 0.01 s (5), under the ``set_point``, ``gains`` and
``residual`` action interfaces, measured in alternating rounds in one run (so a loaded machine
slows every case alike): per case the median and best env steps/s over the rounds, and the
simulated seconds per wall-clock second. It asserts nothing.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from stickslip.vector import DrillStringVectorEnv

INTERFACES = {
    "set_point": {},
    "gains": {"action_interface": "gains", "drive": {"mode": "torque_feedback"}},
    "residual": {"action_interface": "residual", "drive": {"mode": "torque_feedback"}},
}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=0.5, help="wall time per case and round")
    a = ap.parse_args()
    cases = [(iface, n, iv) for iface in INTERFACES for n in (1, 64) for iv in (0.1, 0.01)]
    envs = {}
    for iface, n, iv in cases:
        v = DrillStringVectorEnv(n, episode_s=1e4, warmup_s=1.0, control_interval_s=iv, **INTERFACES[iface])
        v.reset(seed=0)
        act = np.random.default_rng(0).uniform(-1, 1, v.action_space.shape)
        envs[(iface, n, iv)] = (v, act)
    rates: dict[tuple[str, int, float], list[float]] = {c: [] for c in cases}
    for _ in range(a.rounds):
        for c in cases:
            v, act = envs[c]
            k, t0 = 0, time.perf_counter()
            while (t := time.perf_counter() - t0) < a.seconds:
                for _ in range(10):
                    v.step(act)
                k += 10
            rates[c].append(k * c[1] / t)
    print(f"{'interface':10} {'envs':>4} {'interval s':>10} {'median steps/s':>15} {'best steps/s':>13} "
          f"{'sim s / wall s':>15} {'vs 0.1 s':>9}")
    for iface, n, iv in cases:
        r = rates[(iface, n, iv)]
        med = statistics.median(r)
        base = statistics.median(rates[(iface, n, 0.1)])
        print(f"{iface:10} {n:4d} {iv:10.2f} {med:15.0f} {max(r):13.0f} {med * iv:15.1f} {med / base:8.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
