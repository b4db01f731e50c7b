"""What a shorter control interval costs: native vector env steps/s at 0.1 s and 0.01 s.

    .venv/bin/python benchmarks/bench_control_interval.py [--rounds 5] [--seconds 0.5]

The native vector env (``DrillStringVectorEnv``) with 1 and 64 envs, at ``control_interval_s``
0.1 s (50 FE steps per env step) and 0.01 s (5), under the ``set_point``, ``gains`` and
``residual`` action interfaces, measured in alternating rounds in one run (so a loaded machine
slows every case alike): per case the median and best env steps/s over the rounds, and the
simulated seconds per wall-clock second. It asserts nothing.

    .venv/bin/python benchmarks/bench_control_interval.py --callgrind [--steps 200]

counts instructions per env step instead (valgrind's callgrind, the AVX2 path, 1 env; valid on a
loaded machine): the raw engine call (``_native.EnvBatch.step``, preallocated buffers) at 0.1 s
and 0.01 s under each interface (``set_point`` under the stiff PI and under torque feedback, the
drive the others run), and the native vector env's ``step`` at both intervals.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from stickslip.vector import DrillStringVectorEnv

INTERFACES = {
    "set_point": {},
    "gains": {"action_interface": "gains", "drive": {"mode": "torque_feedback"}},
    "residual": {"action_interface": "residual", "drive": {"mode": "torque_feedback"}},
}


#: The callgrind workload: one env of ``iface`` at interval ``iv``, 20 warm-up steps, then ``steps``
#: steps inside ``itertools.starmap`` (callgrind collects only inside ``starmap_next``).
CHILD = r"""
import collections, itertools, sys
import numpy as np
from stickslip import _native
from stickslip.env import INFO_KEYS, Friction, Reset, make_config
from stickslip.vector import DrillStringVectorEnv
iface, iv, layer, steps = sys.argv[1], float(sys.argv[2]), sys.argv[3], int(sys.argv[4])
kw = {"stiff_pi": {}, "torque_feedback": {"drive": {"mode": "torque_feedback"}}}.get(iface)
if kw is None:
    kw = {"action_interface": iface, "drive": {"mode": "torque_feedback"}}
cfg = make_config(None, episode_s=1e4, warmup_s=1.0, control_interval_s=iv, **kw)
act = np.full((1, cfg.action_dim), 0.2)
if layer == "raw":
    b = _native.EnvBatch(cfg, 1)
    obs, info = np.zeros((1, cfg.obs_dim), np.float32), np.zeros((1, len(INFO_KEYS)))
    b.reset(np.arange(1), [Reset(0, np.zeros(2), Friction(0.3, 0.3, 0.21, 0.9), None, "stiff_pi", 1.0, (), "stick_slip")],
            obs, info)
    r, c = np.zeros(1), np.zeros(1, np.uint8)
    f = lambda: b.step(act, obs, r, info, c)
else:
    v = DrillStringVectorEnv(1, config=cfg)
    v.reset(seed=0)
    a32 = act.astype(np.float32)
    f = lambda: v.step(a32)
for _ in range(20):
    f()
collections.deque(itertools.starmap(f, itertools.repeat((), steps)), maxlen=0)
"""


def callgrind(steps: int) -> int:
    cases = [(i, iv, "raw") for i in ("stiff_pi", "torque_feedback", "gains", "residual") for iv in (0.1, 0.01)]
    cases += [("stiff_pi", iv, "vector") for iv in (0.1, 0.01)]
    print(f"{'set_point drive / interface':28} {'interval s':>10} {'layer':>7} {'instructions/step':>18}")
    per: dict[tuple[str, float, str], float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        child = Path(tmp) / "child.py"
        child.write_text(CHILD)
        for iface, iv, layer in cases:
            out = subprocess.run(
                ["valgrind", "--tool=callgrind", "--collect-atstart=no", "--toggle-collect=starmap_next",
                 f"--callgrind-out-file={tmp}/cg.out", sys.executable, str(child), iface, str(iv), layer, str(steps)],
                capture_output=True, text=True, env=dict(os.environ, STICKSLIP_SIMD="avx2"), check=True)
            m = re.search(r"Collected : (\d+)", out.stderr)
            if m is None:
                raise SystemExit(f"no callgrind count for {iface} {iv} {layer}:\n{out.stderr[-2000:]}")
            per[(iface, iv, layer)] = int(m.group(1)) / steps
            print(f"{iface:28} {iv:10.2f} {layer:>7} {per[(iface, iv, layer)]:18,.0f}")
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=0.5, help="wall time per case and round")
    ap.add_argument("--callgrind", action="store_true", help="instructions per step under callgrind instead of times")
    ap.add_argument("--steps", type=int, default=200, help="--callgrind: steps counted per case")
    a = ap.parse_args()
    if a.callgrind:
        return callgrind(a.steps)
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
