"""Scale-out: Monte Carlo shards on a local Ray equal the local run bit for bit,
maps and sweeps on Ray equal the local ones, and every SIMD path (forced by
STICKSLIP_SIMD) gives the same bits."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import stickslip as ss
from stickslip import _native
from stickslip.vector import stick_slip_map

ray = pytest.importorskip("ray")
from stickslip import distributed  # noqa: E402

MC_FIELDS = (
    "t_s", "mean_displacement_rad", "std_displacement_rad", "mean_relative_velocity_rad_s",
    "std_relative_velocity_rad_s", "stuck_fraction", "snapshot_t_s", "snapshot_displacement_rad",
    "snapshot_relative_velocity_rad_s", "snapshot_stuck", "pdf_slip", "pdf_stick", "path_t_s",
    "path_displacement_rad", "path_relative_velocity_rad_s",
)


@pytest.fixture(scope="module")
def local_ray():
    started = not ray.is_initialized()
    distributed.init(num_cpus=2)
    yield
    if started:
        ray.shutdown()


def _same_bits(a: ss.MonteCarloResult, b: ss.MonteCarloResult) -> None:
    for f in MC_FIELDS:
        x, y = np.asarray(getattr(a, f)), np.asarray(getattr(b, f))
        assert x.shape == y.shape and x.dtype == y.dtype, f
        assert x.tobytes() == y.tobytes(), f"{f} differs"
    for f in ("sample", "entering", "time_s", "displacement_rad"):
        assert np.asarray(getattr(a.events, f)).tobytes() == np.asarray(getattr(b.events, f)).tobytes(), f


MC_KW = dict(
    n_samples=5 * 64 + 17, seed=2016, snapshot_times_s=[1.0, 3.0], path_window_s=(2.0, 3.0),
    pdf_grid=ss.PdfGrid(q_min_rad=-5.0, q_max_rad=50.0, n_q=20, u_min_rad_s=-5.0, u_max_rad_s=25.0, n_u=10),
)


@pytest.mark.parametrize("shards", [1, 2, 3])
def test_monte_carlo_on_ray_equals_local_bit_for_bit(local_ray, shards):
    p = ss.Params(duration_s=4.0)
    local = ss.monte_carlo(p, **MC_KW)
    assert local.events.time_s.size > 0 and local.stuck_fraction.max() > 0  # a run with stick-slip in it
    remote = distributed.monte_carlo(p, shards=shards, **MC_KW)
    _same_bits(local, remote)
    assert remote.n_samples == MC_KW["n_samples"] and remote.seed == 2016


def test_shards_in_any_order_and_from_any_split_merge_to_the_same_bits():
    # without Ray: the native shard API itself, nodes shuffled
    p = ss.Params(duration_s=2.0)
    args = (200, 7, 5, [1.0], None, None, 0.05, 1.5)
    want = _native.monte_carlo(p, args)
    rng = np.random.default_rng(0)
    for ranges in ([(0, 4)], [(0, 1), (1, 4)], [(0, 3), (3, 4)], [(0, 1), (1, 2), (2, 3), (3, 4)]):
        parts = [b for a, e in ranges for b in _native.monte_carlo_chunks(p, args, a, e)]
        parts = [parts[i] for i in rng.permutation(len(parts))]
        got = _native.monte_carlo_merge(p, args, parts)
        for k in ("mean_displacement_rad", "std_relative_velocity_rad_s", "stuck_fraction", "snapshot_displacement_rad"):
            assert got[k].tobytes() == want[k].tobytes(), (ranges, k)


def test_bad_shards_and_parts_are_clear_errors():
    p = ss.Params(duration_s=1.0)
    args = (128, 1, 5, [], None, None, 0.05, 1.5)
    parts = _native.monte_carlo_chunks(p, args, 0, 2)
    with pytest.raises(ss.InvalidParameterError, match="chunk 1 .* is missing"):
        _native.monte_carlo_merge(p, args, _native.monte_carlo_chunks(p, args, 0, 1))
    with pytest.raises(ss.InvalidParameterError, match="not a Monte Carlo partial result"):
        _native.monte_carlo_merge(p, args, [b"not a partial"])
    with pytest.raises(ss.InvalidParameterError, match="not a Monte Carlo partial result"):
        _native.monte_carlo_merge(p, args, [parts[0][: len(parts[0]) // 2]])
    with pytest.raises(ss.InvalidParameterError, match="fingerprint differs"):
        _native.monte_carlo_merge(p, (128, 2, *args[2:]), parts)  # another seed
    with pytest.raises(ss.InvalidParameterError, match="chunks"):
        _native.monte_carlo_chunks(p, args, 1, 5)
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="shards"):
            distributed.shard_ranges(10, bad)
    with pytest.raises(ValueError, match="cpus_per_shard"):
        distributed.monte_carlo(p, n_samples=10, cpus_per_shard=0)


@pytest.mark.parametrize("n,k", [(1, 1), (7, 3), (7, 7), (3, 8), (100, 16)])
def test_shard_ranges_tile_the_chunks(n, k):
    r = distributed.shard_ranges(n, k)
    assert r[0][0] == 0 and r[-1][1] == n and len(r) == min(n, k)
    assert all(a < b for a, b in r) and all(r[i][1] == r[i + 1][0] for i in range(len(r) - 1))


def test_maps_and_sweeps_on_ray_equal_the_local_maps(local_ray):
    short = ss.EnvConfig(episode_s=4.0, metrics_start_s=1.0)
    configs = {"paper": short, "soft": ss.EnvConfig(episode_s=4.0, metrics_start_s=1.0, drive=ss.TopDrive(mode="soft_speed"))}
    maps = distributed.sweep(configs, n_speed=3, n_wob=2, cells_per_task=4, progress=False)
    assert set(maps) == {"paper", "soft"}
    for key, cfg in configs.items():
        local = stick_slip_map(cfg, 3, 2)
        for f in ("speed_rad_s", "wob_n", "stick_fraction", "severity_index", "mean_rop_m_s"):
            assert getattr(maps[key], f).tobytes() == getattr(local, f).tobytes(), (key, f)
        assert maps[key].drive_mode == local.drive_mode
    one = distributed.stick_slip_map(short, 3, 2, cells_per_task=5, progress=False)
    assert one.severity_index.tobytes() == maps["paper"].severity_index.tobytes()
    with pytest.raises(ValueError, match="cells_per_task"):
        distributed.sweep(configs, cells_per_task=0)
    with pytest.raises(ValueError, match="configs"):
        distributed.sweep({})


SIMD_SNIPPET = textwrap.dedent(
    """
    import hashlib, numpy as np, gymnasium as gym, stickslip as ss
    from stickslip import _native
    h = hashlib.sha256()
    r = ss.monte_carlo(ss.Params(duration_s=2.0), n_samples=3 * 64 + 7, seed=3, snapshot_times_s=[1.0])  # 4 chunks
    for a in (r.mean_displacement_rad, r.std_relative_velocity_rad_s, r.snapshot_displacement_rad, r.events.time_s):
        h.update(np.ascontiguousarray(a).tobytes())
    tr = ss.simulate(ss.Params(duration_s=3.0), seed=5)
    h.update(tr.bit_relative_velocity_rad_s.tobytes())
    env = gym.make("stickslip/RealisticSensing-v0")
    obs, _ = env.reset(seed=11)
    for i in range(20):
        obs, rew, *_ = env.step(np.array([np.sin(i), 0.3], dtype=np.float32))
        h.update(obs.tobytes()); h.update(np.float64(rew).tobytes())
    venv = gym.make_vec("stickslip/DrillString-v0", num_envs=20, vectorization_mode="vector_entry_point")
    o, _ = venv.reset(seed=4)
    for i in range(10):
        o, rw, *_ = venv.step(np.full((20, 2), 0.1 * i - 0.5, dtype=np.float32))
        h.update(o.tobytes()); h.update(rw.tobytes())
    print(_native.simd_path()[0], h.hexdigest())
    """
)


def _run_with_simd(path: str | None) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    env.pop("STICKSLIP_SIMD", None)
    if path is not None:
        env["STICKSLIP_SIMD"] = path
    return subprocess.run([sys.executable, "-c", SIMD_SNIPPET], env=env, capture_output=True, text=True, timeout=600)


def test_every_simd_path_gives_the_same_bits():
    paths = _native.simd_path()[1]
    assert "scalar" in paths
    out = {}
    for path in paths:
        r = _run_with_simd(path)
        assert r.returncode == 0, r.stderr
        used, digest = r.stdout.split()
        assert used == path
        out[path] = digest
    auto = _run_with_simd(None).stdout.split()
    assert auto[0] == paths[-1]  # the fastest path is the default
    assert len(set(out.values()) | {auto[1]}) == 1, out


def test_an_unknown_or_unsupported_simd_path_is_a_clear_error():
    r = _run_with_simd("sse9")
    assert r.returncode != 0
    assert "STICKSLIP_SIMD" in r.stderr and "auto, scalar, avx2, avx512" in r.stderr
    unsupported = [p for p in ("avx2", "avx512") if p not in _native.simd_path()[1]]
    for p in unsupported:  # only on CPUs without the path
        r = _run_with_simd(p)
        assert r.returncode != 0 and "cannot run" in r.stderr


def test_the_digest_snippet_is_sensitive():
    # the bit-identity test above could fail: another seed gives another digest
    a = hashlib.sha256(ss.monte_carlo(ss.Params(duration_s=1.0), n_samples=8, seed=1).mean_displacement_rad.tobytes())
    b = hashlib.sha256(ss.monte_carlo(ss.Params(duration_s=1.0), n_samples=8, seed=2).mean_displacement_rad.tobytes())
    assert a.hexdigest() != b.hexdigest()
