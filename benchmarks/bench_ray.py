"""Benchmark of stickslip.distributed on a local Ray: the cost of Ray against a
local run, and an estimate of the time on a cluster of N nodes.

    .venv/bin/python benchmarks/bench_ray.py [--quick] [--samples N] [--duration-s S] [--shards 2,4,8,16]

Prints, measured in one run on this machine:

(a) a local :func:`stickslip.monte_carlo` (paper Params, a shorter ``duration_s``
    so it finishes in reasonable time: the cost per sample-step does not depend
    on it) against :func:`stickslip.distributed.monte_carlo` with 2, 4, 8, 16
    shards on a local Ray of this machine's cores: wall times, the ratio to
    local, and whether every result is bit-identical to the local one;
    local runs with ``RAYON_NUM_THREADS`` = 1 and = the cores (subprocesses,
    fewer samples);
(b) Ray's overheads: ``ray.init``, the first call (worker start and import), a
    no-op task's round trip, and the overhead per shard
    ``(Ray wall − local wall) / shards``;
(c) an estimate of the Monte Carlo's time on N nodes of C cores (C = this
    machine's cores) from the measured time per chunk and overheads (the model
    is printed with the numbers); and a sweep of 3 configs × 5×5 stick-slip map
    cells, local (the sum of :func:`stickslip.vector.stick_slip_map`) against
    :func:`stickslip.distributed.sweep`, with its bit-identity.

It is a benchmark, not a test: it asserts nothing. The machine may be shared;
the load average is printed before and after.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import math
import os
import statistics
import subprocess
import sys
import time

import numpy as np

import stickslip as ss
from stickslip import _native, distributed, vector


def digest(obj: object) -> str:
    """sha256 of every array (bytes, dtype, shape) and scalar of a (nested) result dataclass."""
    h = hashlib.sha256()

    def feed(x: object) -> None:
        if isinstance(x, np.ndarray):
            h.update(f"{x.dtype}{x.shape}".encode())
            h.update(np.ascontiguousarray(x).tobytes())
        elif dataclasses.is_dataclass(x) and not isinstance(x, type):
            for f in dataclasses.fields(x):
                feed(getattr(x, f.name))
        elif isinstance(x, (list, tuple)):
            for y in x:
                feed(y)
        else:
            h.update(repr(x).encode())

    feed(obj)
    return h.hexdigest()


def timed(fn):
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


LOCAL_THREADS_SNIPPET = """
import sys, time, stickslip as ss
p = ss.Params(duration_s=float(sys.argv[1]))
ss.monte_carlo(p, n_samples=256, seed=1)  # warm-up (thread pool, page faults)
t = time.perf_counter(); ss.monte_carlo(p, n_samples=int(sys.argv[2]), seed=2016); print(time.perf_counter() - t)
"""


def local_threads(threads: int, duration_s: float, n_samples: int) -> float:
    env = {**os.environ, "RAYON_NUM_THREADS": str(threads)}
    out = subprocess.run([sys.executable, "-c", LOCAL_THREADS_SNIPPET, str(duration_s), str(n_samples)],
                         env=env, capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="a smoke run: 10^4 samples of 5 s, shards 2 and 4")
    ap.add_argument("--samples", type=int, default=None, help="Monte Carlo samples (default 100000)")
    ap.add_argument("--duration-s", type=float, default=None, help="simulated time per sample, s (default 20)")
    ap.add_argument("--shards", default=None, help="comma-separated shard counts (default 2,4,8,16)")
    a = ap.parse_args(argv)
    n = a.samples or (10_000 if a.quick else 100_000)
    duration_s = a.duration_s or (5.0 if a.quick else 20.0)
    shard_counts = [int(s) for s in (a.shards or ("2,4" if a.quick else "2,4,8,16")).split(",")]
    cores = os.cpu_count() or 1
    p = ss.Params(duration_s=duration_s)
    seed = 2016
    n_chunks = math.ceil(n / distributed.CHUNK_SAMPLES)
    steps = n * p.n_steps

    print(f"stickslip {_native.__version__}, Ray {__import__('ray').__version__}, python {sys.version.split()[0]}")
    print(f"SIMD path {_native.simd_path()[0]} (supported {_native.simd_path()[1]}), {cores} cores, "
          f"load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f}")
    print(f"Monte Carlo: paper Params with duration_s = {duration_s:g} s (dt = {p.dt_s:g} s, {p.n_steps} steps), "
          f"{n} samples = {n_chunks} chunks of {distributed.CHUNK_SAMPLES}, seed {seed}")

    # (a) local, before Ray is up
    ss.monte_carlo(p, n_samples=256, seed=1)  # warm-up
    t_local, r_local = timed(lambda: ss.monte_carlo(p, n_samples=n, seed=seed))
    ref = digest(r_local)
    print(f"\n(a) local stickslip.monte_carlo ({cores} rayon threads): {t_local:.2f} s "
          f"({steps / t_local / 1e6:.1f} M sample-steps/s)")

    n_thr = max(2 * distributed.CHUNK_SAMPLES, n // 5)
    thr = {k: local_threads(k, duration_s, n_thr) for k in sorted({1, cores})}
    print(f"    local, subprocess, {n_thr} samples: " + ", ".join(
        f"RAYON_NUM_THREADS={k}: {v:.2f} s" for k, v in thr.items())
        + (f" (speed-up {thr[1] / thr[cores]:.2f}x on {cores} threads)" if cores > 1 else ""))

    # (b) Ray start and overheads
    import ray

    t_init, _ = timed(lambda: distributed.init(num_cpus=cores, object_store_memory=256 * 1024**2))
    print(f"\n(b) ray.init (local, num_cpus={cores}): {t_init:.2f} s")
    t_first, _ = timed(lambda: distributed.monte_carlo(p, n_samples=cores * distributed.CHUNK_SAMPLES, seed=1,
                                                       shards=cores))
    print(f"    first distributed call ({cores} shards of one chunk: worker start + import + run): {t_first:.2f} s")

    @ray.remote(num_cpus=1)
    def noop() -> None:
        return None

    ray.get([noop.remote() for _ in range(cores)])  # warm
    rtts = [timed(lambda: ray.get(noop.remote()))[0] for _ in range(50)]
    t_batch, _ = timed(lambda: ray.get([noop.remote() for _ in range(200)]))
    print(f"    no-op task round trip: median {statistics.median(rtts) * 1e3:.2f} ms "
          f"(min {min(rtts) * 1e3:.2f}, max {max(rtts) * 1e3:.2f}); 200 at once: "
          f"{t_batch / 200 * 1e3:.2f} ms per task")

    print(f"\n    {'shards':>6} {'wall s':>8} {'/ local':>8} {'(Ray-local)/shards s':>21}  bit-identical")
    per_shard, ray_s = {}, {}
    for s in shard_counts:
        t_ray, r_ray = timed(lambda s=s: distributed.monte_carlo(p, n_samples=n, seed=seed, shards=s))
        same = digest(r_ray) == ref
        per_shard[s] = (t_ray - t_local) / s
        ray_s[s] = t_ray
        print(f"    {s:>6} {t_ray:>8.2f} {t_ray / t_local:>8.3f} {per_shard[s]:>21.3f}  {same}")

    # (c) the model
    # Ray's fixed cost per shard, without the compute: S shards of one chunk of a 0.1 s run (the
    # compute is a few ms), Ray wall time minus the local run of the same samples, / S
    p_tiny = ss.Params(duration_s=0.1)
    s_tiny = 32
    n_tiny = s_tiny * distributed.CHUNK_SAMPLES
    distributed.monte_carlo(p_tiny, n_samples=n_tiny, seed=3, shards=s_tiny)  # warm
    fixed = []
    for _ in range(3):
        t_l, _ = timed(lambda: ss.monte_carlo(p_tiny, n_samples=n_tiny, seed=3))
        t_r, _ = timed(lambda: distributed.monte_carlo(p_tiny, n_samples=n_tiny, seed=3, shards=s_tiny))
        fixed.append((t_r - t_l) / s_tiny)
    o_shard = statistics.median(fixed)
    # time per chunk on one core: the RAYON_NUM_THREADS=1 run (the local run on `cores` threads, × cores, too)
    t_chunk = thr[1] / math.ceil(n_thr / distributed.CHUNK_SAMPLES)
    t_chunk_all = t_local * cores / n_chunks
    # bytes a shard sends back (the tree nodes tiling its chunks), measured on one shard of the largest count
    s_big = max(shard_counts)
    first, end = distributed.shard_ranges(n_chunks, s_big)[0]
    from stickslip.model import _MC, _mc_args

    args = _mc_args(p, n, seed, _MC["record_every"], (), None, None, _MC["min_phase_s"], _MC["paper_stick_band_rad_s"])
    t_one, nodes = timed(lambda: _native.monte_carlo_chunks(p, args, first, end))
    shard_bytes = sum(len(b) for b in nodes)
    print(f"\n(c) time per chunk of {distributed.CHUNK_SAMPLES} samples on one core: {t_chunk * 1e3:.1f} ms "
          f"(RAYON_NUM_THREADS=1 run; the local run on {cores} threads gives {t_chunk_all * 1e3:.1f} ms × core)")
    print(f"    Ray's fixed cost per shard ({s_tiny} shards of one chunk of a {p_tiny.duration_s:g} s run, "
          f"Ray − local, / shards; 3 runs): {', '.join(f'{x * 1e3:.1f}' for x in fixed)} ms -> o_shard = "
          f"{o_shard * 1e3:.1f} ms")
    print(f"    one shard of {s_big} ({end - first} chunks) returns {shard_bytes / 1e3:.0f} kB "
          f"({len(nodes)} tree nodes) for a {duration_s:g} s run, computed locally in {t_one:.2f} s")
    bw = 1e9 / 8  # an ASSUMED 1 Gbit/s into the driver (not measured here)
    print("    model: T(N) ≈ t_chunk · ceil(chunks/S) · ceil(S/(N·C))   [compute: S = N·C shards of one core each]\n"
          "                + S · o_shard                                [fixed cost per shard, counted serially on the driver]\n"
          "                + S · bytes_shard / (1 Gbit/s)               [results into the driver; the bandwidth is ASSUMED]\n"
          f"    with t_chunk = {t_chunk * 1e3:.1f} ms, o_shard = {o_shard * 1e3:.1f} ms, bytes_shard ≈ "
          f"{shard_bytes / 1e3:.0f} kB (measured at S = {s_big}), C = {cores}, chunks = {n_chunks}; "
          "ray.init / connecting and worker start (b) not included")
    print(f"    {'nodes':>5} {'cores':>6} {'compute s':>10} {'overhead s':>11} {'network s':>10} {'T s':>8} "
          f"{'T(1)/T(N)':>10}")
    t1 = None
    for nodes_n in (1, 2, 4, 8, 16, 32):
        shards = min(nodes_n * cores, n_chunks)
        compute = t_chunk * math.ceil(n_chunks / shards) * math.ceil(shards / (nodes_n * cores))
        ov = shards * o_shard
        net = shards * shard_bytes / bw
        total = compute + ov + net
        t1 = t1 or total
        print(f"    {nodes_n:>5} {nodes_n * cores:>6} {compute:>10.2f} {ov:>11.3f} {net:>10.3f} {total:>8.2f} "
              f"{t1 / total:>10.1f}")

    # the sweep: 3 configs × 5×5 cells
    base = ss.EnvConfig()
    configs = {f"S={x:g}": dataclasses.replace(base, bit=dataclasses.replace(base.bit, noise_intensity=x))
               for x in (0.0, 15.0, 30.0)}
    vector.stick_slip_map(base, 2, 2)  # warm-up
    t_maps_local, maps_local = timed(lambda: {k: vector.stick_slip_map(c, 5, 5) for k, c in configs.items()})
    t_maps_ray, maps_ray = timed(lambda: distributed.sweep(configs, 5, 5, progress=False))
    same_maps = all(digest(maps_local[k]) == digest(maps_ray[k]) for k in configs)
    print(f"\n    sweep of {len(configs)} configs (bit noise intensity {', '.join(configs)} (N·m)²·s/rad) × 5×5 cells, "
          f"episode {base.episode_s:g} s: local (sum of stick_slip_map) {t_maps_local:.2f} s, "
          f"Ray (distributed.sweep, 16 cells per task) {t_maps_ray:.2f} s, ratio {t_maps_ray / t_maps_local:.2f}, "
          f"bit-identical {same_maps}")

    ray.shutdown()
    print(f"\nload average at the end {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f}")
    print(json.dumps({"local_s": round(t_local, 3), "ray_s_by_shards": {s: round(v, 3) for s, v in ray_s.items()},
                      "maps_local_s": round(t_maps_local, 3), "maps_ray_s": round(t_maps_ray, 3)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
