"""Benchmark of the paper model: Rust core against a plain NumPy implementation.

    .venv/bin/python benchmarks/bench_core.py [--quick]

Prints, for the default (paper) model, measured in one run:
FE steps per second for one sample, sample-steps per second for Monte Carlo
runs of 200 and 2000 samples over 200 s, the same for the NumPy version of the
same step (``numpy_reference.py``, vectorised over samples), and the ratios.
The NumPy figures for long runs are measured on a shorter run of the same
batch size (its speed per step does not depend on the run length).
It is a benchmark, not a test: it asserts nothing about speed.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy_reference as npref  # noqa: E402

import stickslip as ss  # noqa: E402


def best_of(n: int, fn) -> float:
    """The shortest of ``n`` timings of ``fn()``, s."""
    best = float("inf")
    for _ in range(n):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter runs (for a smoke test)")
    a = ap.parse_args()
    reps = 1 if a.quick else 3
    dur = 20.0 if a.quick else 200.0
    p = dataclasses.replace(ss.Params(), duration_s=dur)
    steps = p.n_steps
    threads = os.environ.get("RAYON_NUM_THREADS", str(os.cpu_count()))
    print(f"paper model: {p.string.n_elements} elements, dt = {p.dt_s} s, {dur:g} s = {steps} steps; "
          f"{threads} threads; lanes/chunk = {ss._native.layout()}")

    rows: list[tuple[str, float, float]] = []

    # --- one sample
    t_rs1 = best_of(reps, lambda: ss.simulate(p, seed=0, record_every=10))
    rs1 = steps / t_rs1
    model = npref.build()
    np_steps = 2000 if a.quick else 6000
    t_np1 = best_of(reps, lambda: npref.simulate_batch(model, 1, np_steps, seed=0, law="paper", record_every=10))
    np1 = np_steps / t_np1
    rows.append(("1 sample, FE steps/s", rs1, np1))

    # --- Monte Carlo
    for n in (200, 2000):
        # functools.partial binds this iteration's n and k (best_of calls it right away)
        mc = functools.partial(ss.monte_carlo, p, n_samples=n, seed=0, record_every=5)
        t_rs = best_of(1 if n == 2000 else reps, mc)
        rs = n * steps / t_rs
        k = 300 if a.quick else 1000
        t_np = best_of(1, functools.partial(npref.simulate_batch, model, n, k, seed=0, law="paper", record_every=5))
        nps = n * k / t_np
        rows.append((f"{n} samples, sample-steps/s", rs, nps))
        print(f"  Monte Carlo {n} x {dur:g} s: Rust {t_rs:.2f} s; NumPy would take {n * steps / nps:.1f} s")

    print(f"\n{'case':32s} {'Rust':>14s} {'NumPy':>14s} {'ratio':>8s}")
    for name, r, q in rows:
        print(f"{name:32s} {r:14.4g} {q:14.4g} {r / q:8.1f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
