"""Scale-out on Ray: a Monte Carlo split into shards, and stick-slip maps and
sweeps over parameter grids, one Ray task per block of work.

Ray is an optional extra (``pip install stickslip[ray]``); nothing else in
stickslip imports it. With no ``address`` (and no Ray running), :func:`init`
starts a local Ray inside this process, so everything here works on one
machine with no server; ``address="auto"`` or ``"ray://host:10001"`` joins a
cluster.

**The same bits wherever it runs.** A Monte Carlo's samples are grouped into
chunks of :data:`CHUNK_SAMPLES`, the leaves of a fixed binary tree; a shard
runs a range of chunks and returns the tree's nodes that tile it (portable
bytes), and the driver combines the nodes in the tree's order. The order of
every addition is therefore the tree's, never the shards': the result equals
:func:`stickslip.monte_carlo` bit for bit, whatever the number of shards and
whichever nodes ran them. Every CPU computes the same bits too (the kernels
use only correctly rounded IEEE operations, on every SIMD path). A map's cell
is one episode that depends only on its config, seed and action, so blocks of
cells give the same map as one batch.

**Workers need stickslip.** On a cluster, install the same wheel on every node,
or ship it with the job: ``init(address, runtime_env={"pip": ["/path/to/stickslip-….whl"]})``
(one abi3 wheel for every CPython ≥ 3.10 and every x86-64 CPU: see the docs' "Running on a cluster").

    import stickslip as ss
    from stickslip import distributed

    r = distributed.monte_carlo(ss.Params(), n_samples=100_000, seed=2016, shards=16)
    maps = distributed.sweep({L: cfg_for(L) for L in (1000.0, 2000.0, 3000.0)}, n_speed=9, n_wob=9)
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _native
from .env import EnvConfig
from .model import MonteCarloResult, Params, PdfGrid, _mc_args, _mc_result, _McArgs
from .vector import StickSlipMap, assemble_map, map_grid, run_map_cells

#: Samples per chunk, the leaves of the reduction tree (a shard is a range of chunks).
CHUNK_SAMPLES: int = _native.MC_CHUNK_SAMPLES

__all__ = ["CHUNK_SAMPLES", "init", "monte_carlo", "shard_ranges", "stick_slip_map", "sweep"]


def _ray() -> Any:
    try:
        import ray
    except ImportError:  # pragma: no cover - exercised only without the extra
        raise ImportError("stickslip.distributed needs Ray: pip install 'stickslip[ray]'") from None
    return ray


def init(address: str | None = None, num_cpus: int | None = None, **kwargs: Any) -> None:
    """Connect to Ray once: ``address=None`` starts a local Ray in this process
    (``num_cpus`` of this machine's cores, all by default); ``"auto"`` or
    ``"ray://host:port"`` joins a cluster. Extra keyword arguments go to
    ``ray.init`` (e.g. ``runtime_env``). Does nothing if Ray is already up."""
    ray = _ray()
    if ray.is_initialized():
        return
    kwargs.setdefault("include_dashboard", False)
    kwargs.setdefault("log_to_driver", True)
    if address is None:
        ray.init(num_cpus=num_cpus, **kwargs)
    else:
        ray.init(address=address, **kwargs)


def shard_ranges(n_chunks: int, shards: int) -> list[tuple[int, int]]:
    """``shards`` contiguous chunk ranges ``[first, end)`` covering ``0 .. n_chunks``
    as evenly as possible (fewer if there are fewer chunks than shards)."""
    if isinstance(shards, bool) or not isinstance(shards, (int, np.integer)) or shards < 1:
        raise ValueError(f"shards = {shards!r} is invalid: must be an integer >= 1")
    k = min(int(shards), n_chunks)
    edges = [round(i * n_chunks / k) for i in range(k + 1)]
    return [(a, b) for a, b in zip(edges[:-1], edges[1:]) if b > a]


def _cluster_cpus() -> int:
    return max(1, int(_ray().cluster_resources().get("CPU", 1)))


def _wait_all(refs: list[Any], progress: bool, total: float, unit: str, desc: str,
              weight: Callable[[int], float]) -> list[Any]:
    """Wait for every task (one progress bar; results in submission order)."""
    ray = _ray()
    index = {r: i for i, r in enumerate(refs)}
    out: list[Any] = [None] * len(refs)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=total, unit=unit, desc=desc)
    pending = list(refs)
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for r in done:
                i = index[r]
                out[i] = ray.get(r)
                if bar is not None:
                    bar.update(weight(i))
    except BaseException:
        for r in pending:
            ray.cancel(r, force=True)
        raise
    finally:
        if bar is not None:
            bar.close()
    return out


def _mc_shard(params: Params, args: _McArgs, first: int, end: int) -> list[bytes]:
    """A Ray task: chunks ``[first, end)`` of the run, as the tree's nodes (bytes)."""
    return _native.monte_carlo_chunks(params, args, first, end)


def monte_carlo(
    params: Params | None = None,
    *,
    n_samples: int = 2000,
    seed: int = 0,
    record_every: int = 5,
    snapshot_times_s: Sequence[float] = (),
    pdf_grid: PdfGrid | None = None,
    path_window_s: tuple[float, float] | None = None,
    min_phase_s: float = 0.05,
    paper_stick_band_rad_s: float = 1.5,
    shards: int | None = None,
    cpus_per_shard: int = 1,
    address: str | None = None,
    progress: bool = False,
) -> MonteCarloResult:
    """:func:`stickslip.monte_carlo` split into ``shards`` Ray tasks (default: one
    per CPU of the cluster), each running its chunks on ``cpus_per_shard``
    threads; the nodes are merged on the driver in the fixed tree's order, so
    the result is bit-identical to the local run for the same arguments.
    Connects with :func:`init` (``address``) if Ray is not up. ``progress``
    shows one bar over the samples as shards finish."""
    p = params if params is not None else Params()
    args = _mc_args(p, n_samples, seed, record_every, snapshot_times_s, pdf_grid, path_window_s, min_phase_s,
                    paper_stick_band_rad_s)
    if isinstance(cpus_per_shard, bool) or not isinstance(cpus_per_shard, (int, np.integer)) or cpus_per_shard < 1:
        raise ValueError(f"cpus_per_shard = {cpus_per_shard!r} is invalid: must be an integer >= 1")
    # a cheap check of every argument before anything is sent to a cluster
    _native.check_params(p)
    init(address)
    ray = _ray()
    n_chunks = math.ceil(args[0] / CHUNK_SAMPLES)
    ranges = shard_ranges(n_chunks, shards if shards is not None else _cluster_cpus() // cpus_per_shard or 1)
    task = ray.remote(_mc_shard).options(
        num_cpus=cpus_per_shard, runtime_env={"env_vars": {"RAYON_NUM_THREADS": str(cpus_per_shard)}},
        max_retries=2,
    )
    put_p = ray.put(p)
    refs = [task.remote(put_p, args, a, b) for a, b in ranges]
    n = args[0]
    sizes = [min(b * CHUNK_SAMPLES, n) - a * CHUNK_SAMPLES for a, b in ranges]
    parts = _wait_all(refs, progress, n, "sample", f"Monte Carlo ω={p.rock_speed_rad_s:g} rad/s on Ray",
                      lambda i: sizes[i])
    d = _native.monte_carlo_merge(p, args, [b for shard in parts for b in shard])
    return _mc_result(d, p, args[1], pdf_grid)


def _map_task(cfg: EnvConfig, cells: NDArray[np.float64], seed: int, warm: bool) -> dict[str, NDArray[np.float64]]:
    """A Ray task: one episode per cell of a block."""
    return run_map_cells(cfg, cells, seed, warm)


def sweep(
    configs: Mapping[Any, EnvConfig],
    n_speed: int = 9,
    n_wob: int = 9,
    seed: int = 0,
    warm_from_setting: bool = True,
    cells_per_task: int = 16,
    address: str | None = None,
    progress: bool = True,
) -> dict[Any, StickSlipMap]:
    """The fixed-setting stick-slip map (:func:`stickslip.vector.stick_slip_map`)
    of every config of ``configs`` (e.g. a grid of string lengths × friction
    coefficients), with every map's ``n_speed × n_wob`` cells split into Ray
    tasks of ``cells_per_task`` episodes, all submitted at once, one progress bar
    over every cell. Each map equals the local :func:`~stickslip.vector.stick_slip_map`
    bit for bit. Returns the maps under the configs' keys."""
    for name, count in (("n_speed", n_speed), ("n_wob", n_wob), ("cells_per_task", cells_per_task)):
        if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or not 1 <= count <= 1_000_000:
            raise ValueError(f"{name} = {count!r} is invalid: must be an integer in [1, 1000000]")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed = {seed!r} is invalid: must be an integer >= 0")
    if not isinstance(configs, Mapping) or not configs:
        raise ValueError("configs must be a non-empty mapping of labels to stickslip.EnvConfig")
    for key, cfg in configs.items():
        if not isinstance(cfg, EnvConfig):
            raise ValueError(f"configs[{key!r}] = {cfg!r} is invalid: must be a stickslip.EnvConfig")
        _native.check_env_config(cfg)
    init(address)
    ray = _ray()
    grid = map_grid(n_speed, n_wob)
    task = ray.remote(_map_task).options(
        num_cpus=1, runtime_env={"env_vars": {"RAYON_NUM_THREADS": "1"}}, max_retries=2
    )
    jobs: list[tuple[Any, int, int]] = []
    refs = []
    for key, cfg in configs.items():
        cfg_ref = ray.put(cfg)
        for a in range(0, len(grid), cells_per_task):
            b = min(a + cells_per_task, len(grid))
            jobs.append((key, a, b))
            refs.append(task.remote(cfg_ref, grid[a:b], int(seed), bool(warm_from_setting)))
    results = _wait_all(refs, progress, len(jobs) and len(grid) * len(configs), "cell",
                        f"stick-slip maps ({len(configs)} configs) on Ray", lambda i: jobs[i][2] - jobs[i][1])
    maps = {}
    for key, cfg in configs.items():
        blocks = [(a, r) for (k, a, _), r in zip(jobs, results) if k == key]
        col = {name: np.concatenate([r[name] for _, r in sorted(blocks, key=lambda x: x[0])])
               for name in blocks[0][1]}
        maps[key] = assemble_map(cfg, n_speed, n_wob, warm_from_setting, col)
    return maps


def stick_slip_map(
    config: EnvConfig | None = None,
    n_speed: int = 9,
    n_wob: int = 9,
    seed: int = 0,
    warm_from_setting: bool = True,
    cells_per_task: int = 16,
    address: str | None = None,
    progress: bool = True,
) -> StickSlipMap:
    """:func:`stickslip.vector.stick_slip_map` on Ray: blocks of ``cells_per_task`` cells per task."""
    cfg = config if config is not None else EnvConfig()
    return sweep({0: cfg}, n_speed, n_wob, seed, warm_from_setting, cells_per_task, address, progress)[0]

