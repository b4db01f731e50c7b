"""Today's build against a baseline build of another commit, alternating runs on this machine.

    .venv/bin/python benchmarks/compare_builds.py [--baseline 8c6bc23] [--current HEAD|installed]
        [--rounds 5] [--quick] [--out target/compare/report] [--figures mc,batch,single[,cpu]]
        [--baseline-rustflags "-C target-cpu=x86-64-v3"] [--simd avx2] [--baseline-simd same|none|PATH] [--build-only]

The baseline (default 8c6bc23, the last ``target-cpu=native`` build) is exported with
``git archive`` into ``target/compare/<sha>/src``, built into a wheel there with its own
``.cargo/config.toml`` (so an old native build is built native, for this CPU) and installed
with ``pip install --no-deps --target target/compare/<sha>/site``; a build is reused while
its ``build.json`` exists. ``--baseline-rustflags`` builds the baseline with those
``RUSTFLAGS`` instead (in a directory of its own): ``-C target-cpu=x86-64-v3`` is what an old
native build gives on an AVX2-only CPU; ``--simd`` sets ``STICKSLIP_SIMD`` for today's build
(``avx2`` for its AVX2 path on an AVX-512 CPU) and ``--baseline-simd`` for the baseline's:
``same`` (the default) sets it to ``--simd`` too, so a baseline that dispatches at run time
(one with ``_native.simd_path()``, 097799e and later) runs the same path as today's build and
the AVX2 path of both is compared on an AVX-512 CPU; ``none`` leaves the baseline to its own
choice; a path name forces that one. A build compiled for fixed target features (8c6bc23) has
no run-time choice and ignores the variable (its path is then set by ``--baseline-rustflags``);
a dispatching build that reports another path than the one asked for stops the run. Each measurement is a fresh ``.venv/bin/python`` subprocess with
that ``site`` directory first on ``PYTHONPATH``, so both builds share this venv's
third-party packages and only ``stickslip`` differs. ``--current installed`` (the default)
is the ``stickslip`` this venv imports (the editable build of this worktree); ``--current
REF`` builds REF the same way as the baseline.

The figures, each measured in every subprocess:

* ``mc``: ``monte_carlo(Params(duration_s=200), n_samples=2000, seed=2016)``, wall time
  (all cores; ``--quick``: 20 s);
* ``batch``: the native vector env (``stickslip.vector.DrillStringVectorEnv``) at 1, 16, 64
  and 256 envs, env steps/s;
* ``single``: one env through ``gymnasium.make``, env steps/s;
* ``cpu``: the engine's CPU time per env step, ns: ``_native.EnvBatch.step`` into preallocated
  buffers (the binding and the core, no Python layer) at 1, 16, 64 and 256 envs, on one
  thread (its own subprocess with ``RAYON_NUM_THREADS=1``), timed with ``time.process_time``
  (the best of three): CPU time moves far less with the machine's load than wall time, so this
  compares the kernels' code on a shared machine (not the pool's wake-ups: ``batch`` has those).

Rounds run the builds alternately (A B A B ..., the order swapped every other round, so
neither build always runs first); every figure is printed per build as median and range
over the rounds, with the ratio of medians today/baseline. Also printed: the CPU model,
the SIMD path each build runs (``_native.simd_path()`` where it exists; otherwise the
``target_feature`` set the build was compiled with), the API each workload used, and the
load average before and after. Writes ``compare.json`` and ``compare.md`` into ``--out``.
Asserts nothing; a loaded machine gives noisy figures (the load is printed: judge it).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_BASELINE = "8c6bc23"

#: The workload run in each subprocess; it prints one JSON line. It adapts to the API of
#: the build it imports and says which names it used.
CHILD = r"""
import json, os, sys, time
quick = sys.argv[1] == "1"
figures = sys.argv[2].split(",")
out = {"api": {}}
import numpy as np
import gymnasium as gym
import stickslip as ss
from stickslip import _native
out["file"] = ss.__file__
out["version"] = getattr(ss, "__version__", "?")
if hasattr(_native, "simd_path"):
    sel, avail = _native.simd_path()
    out["simd"] = {"path": sel, "available": list(avail), "how": "_native.simd_path()"}
    want = os.environ.get("STICKSLIP_SIMD", "")
    if want and sel != want:
        sys.exit(f"STICKSLIP_SIMD={want} asked for, but the build runs {sel} (of {list(avail)})")
else:
    out["simd"] = {"path": None, "available": [], "how": "no _native.simd_path (compile-time target features)"}
    if os.environ.get("STICKSLIP_SIMD"):
        out["simd"]["how"] += "; STICKSLIP_SIMD ignored"
env_id = getattr(ss, "ENV_ID", "stickslip/DrillString-v0")
out["api"]["env_id"] = env_id


def timed(f):
    t = time.perf_counter(); f(); return time.perf_counter() - t


def env_config():
    # long episodes: no reset inside the timed loops
    try:
        return ss.EnvConfig(episode_s=1e4), "EnvConfig(episode_s=1e4)"
    except Exception:  # an API without episode_s
        return ss.EnvConfig(), "EnvConfig()"


if "mc" in figures:
    dur = 20.0 if quick else 200.0
    try:
        p = ss.Params(duration_s=dur); api = "stickslip.monte_carlo(Params(duration_s=%g), n_samples=2000, seed=2016)" % dur
    except TypeError:
        p = ss.Params(t_end=dur); api = "stickslip.monte_carlo(Params(t_end=%g), n_samples=2000, seed=2016)" % dur
    ss.monte_carlo(p, n_samples=50, seed=2016)  # warm-up: the pool, the pages
    out["mc_s"] = timed(lambda: ss.monte_carlo(p, n_samples=2000, seed=2016))
    out["mc_duration_s"] = dur
    out["api"]["mc"] = api

cfg, cfg_api = env_config()
act = np.array([0.2, 0.3], np.float32)
if "batch" in figures:
    try:
        from stickslip.vector import DrillStringVectorEnv
        make = lambda n: DrillStringVectorEnv(n, config=cfg); api = "stickslip.vector.DrillStringVectorEnv(n, config=%s)" % cfg_api
    except ImportError:
        make = lambda n: gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", config=cfg)
        api = "gymnasium.make_vec(%r, n, 'vector_entry_point', config=%s)" % (env_id, cfg_api)
    out["api"]["batch"] = api
    out["batch"] = {}
    budget = 4_000 if quick else 40_000  # env steps per timing
    for n in (1, 16, 64, 256):
        v = make(n)
        v.reset(seed=0)
        an = np.tile(act, (n, 1))
        calls = max(10, budget // n)
        for _ in range(min(calls, 20)):
            v.step(an)  # warm-up
        def run():
            for _ in range(calls):
                v.step(an)
        out["batch"][str(n)] = n * calls / min(timed(run) for _ in range(2))
        v.close()
if "cpu" in figures:
    from stickslip.vector import DrillStringVectorEnv
    out["cpu"] = {}
    for n in (1, 16, 64, 256):
        v = DrillStringVectorEnv(n, config=cfg)
        v.reset(seed=0)
        b = v._b
        raw = b.engine
        a64 = np.ascontiguousarray(np.tile(act, (n, 1)), dtype=np.float64)
        calls = max(10, (2_000 if quick else 20_000) // n)
        for _ in range(10):
            raw.step(a64, b.obs, b.reward, b.info, b.clipped)
        def cpu():
            t = time.process_time()
            for _ in range(calls):
                raw.step(a64, b.obs, b.reward, b.info, b.clipped)
            return time.process_time() - t
        out["cpu"][str(n)] = min(cpu() for _ in range(3)) / (calls * n) * 1e9
        v.close()
    out["api"]["cpu"] = "DrillStringVectorEnv(n)._b.engine.step(actions, obs, reward, info, clipped), RAYON_NUM_THREADS=1"
if "single" in figures:
    env = gym.make(env_id, config=cfg, max_episode_steps=10**6)
    env.reset(seed=0)
    calls = 2_000 if quick else 20_000
    for _ in range(100):
        env.step(act)
    def run():
        for _ in range(calls):
            env.step(act)
    out["single"] = calls / min(timed(run) for _ in range(2))
    out["api"]["single"] = "gymnasium.make(%r, config=%s, max_episode_steps=10**6)" % (env_id, cfg_api)
print(json.dumps(out))
"""


def sh(cmd: list[str], cwd: Path | None = None, env: dict[str, str] | None = None, log: Path | None = None) -> str:
    """Run ``cmd``; on failure raise with the tail of its output (and keep it in ``log``)."""
    r = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    if log is not None:
        log.write_text(r.stdout + r.stderr)
    if r.returncode != 0:
        tail = "\n".join((r.stdout + r.stderr).strip().splitlines()[-25:])
        raise RuntimeError(f"{' '.join(cmd)} failed ({r.returncode}):\n{tail}")
    return r.stdout


def resolve(ref: str) -> str:
    return sh(["git", "rev-parse", "--verify", f"{ref}^{{commit}}"], cwd=ROOT).strip()


def rustflags(cargo_config: Path) -> list[str]:
    """The uncommented ``rustflags`` lines of a ``.cargo/config.toml`` (empty when it has none)."""
    text = cargo_config.read_text() if cargo_config.is_file() else ""
    return [ln.strip() for ln in text.splitlines() if "rustflags" in ln and not ln.lstrip().startswith("#")]


def target_features(flags: list[str], cwd: Path) -> list[str]:
    """The ``target_feature`` set rustc compiles for with ``flags`` (rustc arguments such as ``-C target-cpu=native``)."""
    out = sh(["rustc", "--print", "cfg", *flags], cwd=cwd)
    return sorted(line.split('"')[1] for line in out.splitlines() if line.startswith("target_feature="))


def config_flags(lines: list[str]) -> list[str]:
    """The rustc arguments of a config's ``rustflags = [...]`` line (only ``-C target-cpu=...`` matters here)."""
    for ln in lines:
        m = re.search(r"target-cpu=([\w.-]+)", ln)
        if m:
            return ["-C", f"target-cpu={m.group(1)}"]
    return []


def build(ref: str, cache: Path, python: str, flags: str = "") -> dict:
    """Export, build and install ``ref`` under ``cache/<sha>[-<flags>]``; returns its build record.
    ``flags`` (e.g. ``-C target-cpu=x86-64-v3``) is passed as ``RUSTFLAGS``, which replaces the
    commit's own ``build.rustflags``."""
    sha = resolve(ref)
    slug = re.sub(r"[^A-Za-z0-9.=-]+", "_", flags.strip()).strip("_")
    d = cache / (sha[:12] + (f"-{slug}" if slug else ""))
    rec_path = d / "build.json"
    if rec_path.is_file():
        return json.loads(rec_path.read_text())
    src, site, wheels = d / "src", d / "site", d / "wheel"
    for p in (site, wheels):
        shutil.rmtree(p, ignore_errors=True)
    if not (src / "pyproject.toml").is_file():
        src.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile() as f:  # git archive: no worktree registered in the shared repository
            subprocess.run(["git", "archive", "--format=tar", sha], cwd=ROOT, stdout=f, check=True)
            f.seek(0)
            with tarfile.open(fileobj=f) as t:
                t.extractall(src, filter="data") if sys.version_info >= (3, 12) else t.extractall(src)  # noqa: S202 (our repository)
    rustflags_lines = rustflags(src / ".cargo" / "config.toml")
    benv = dict(os.environ)
    if flags.strip():
        benv["RUSTFLAGS"] = flags.strip()
        rustflags_lines = [f"RUSTFLAGS={flags.strip()} (replaces {rustflags_lines or 'no rustflags'})"]
        rflags = flags.split()
    else:
        benv.pop("RUSTFLAGS", None)
        rflags = config_flags(rustflags_lines)
    print(f"building {ref} ({sha[:12]}) in {d} (rustflags: {rustflags_lines or 'none'}); this takes minutes", flush=True)
    t0 = time.perf_counter()
    # pip builds the wheel in-tree with maturin (its cargo target/ stays in src/ for a rebuild)
    sh([python, "-m", "pip", "wheel", "--no-deps", "-w", str(wheels), str(src)], cwd=src, env=benv, log=d / "build.log")
    whl = sorted(wheels.glob("stickslip-*.whl"))
    if not whl:
        raise RuntimeError(f"no stickslip wheel in {wheels}")
    sh([python, "-m", "pip", "install", "--no-deps", "--target", str(site), str(whl[-1])], log=d / "install.log")
    rec = {
        "ref": ref, "commit": sha, "site": str(site), "wheel": whl[-1].name,
        "rustflags": rustflags_lines, "target_features": target_features(rflags, src),
        "rustc": sh(["rustc", "--version"]).strip(), "build_s": round(time.perf_counter() - t0, 1),
        "built": time.strftime("%Y-%m-%d %H:%M:%S"),
    }
    rec_path.write_text(json.dumps(rec, indent=1))
    return rec


def current_record() -> dict:
    """The build this venv imports (the worktree's editable install)."""
    try:
        sha = resolve("HEAD")
        dirty = bool(sh(["git", "status", "--porcelain", "--untracked-files=no", "--", "crates", "envs"], cwd=ROOT).strip())
    except RuntimeError:
        sha, dirty = "?", False
    rf = rustflags(ROOT / ".cargo" / "config.toml")
    return {"ref": "installed", "commit": sha + ("+dirty" if dirty else ""), "site": None, "rustflags": rf,
            "target_features": target_features(config_flags(rf), ROOT), "rustc": sh(["rustc", "--version"]).strip()}


def measure(rec: dict, python: str, quick: bool, figures: str, simd: str = "") -> dict:
    """One subprocess of ``rec``'s build for ``figures``; ``cpu`` runs in a second one of its own (one rayon thread)."""
    figs = figures.split(",")
    rest = ",".join(f for f in figs if f != "cpu")
    d = measure_one(rec, python, quick, rest, simd) if rest else {"api": {}}
    if "cpu" in figs:
        c = measure_one(rec, python, quick, "cpu", simd, {"RAYON_NUM_THREADS": "1"})
        d["cpu"] = c["cpu"]
        d["api"]["cpu"] = c["api"]["cpu"]
        d.setdefault("simd", c["simd"])
    return d


def measure_one(rec: dict, python: str, quick: bool, figures: str, simd: str = "", extra: dict | None = None) -> dict:
    env = dict(os.environ)
    env.update(extra or {})
    env.pop("STICKSLIP_SIMD", None)  # each build runs the path it selects, unless told
    if simd:
        env["STICKSLIP_SIMD"] = simd
    if rec["site"]:
        env["PYTHONPATH"] = rec["site"] + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    r = subprocess.run([python, "-c", CHILD, "1" if quick else "0", figures], env=env, capture_output=True, text=True,
                       cwd=tempfile.gettempdir())  # not the repository: `envs/` must not shadow the build
    if r.returncode != 0:
        raise RuntimeError(f"workload of {rec['ref']} failed:\n{r.stderr.strip()[-3000:]}")
    d = json.loads(r.stdout.strip().splitlines()[-1])
    if rec["site"] and not d["file"].startswith(rec["site"]):
        raise RuntimeError(f"{rec['ref']}: imported {d['file']}, not the build in {rec['site']}")
    return d


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    except OSError:
        return "load average {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())


def simd_label(rec: dict, run: dict, forced: str = "") -> str:
    """The SIMD path a build ran: its own report where it has ``_native.simd_path()``, else the target
    features it was compiled for (and its flags); ``forced``: the ``STICKSLIP_SIMD`` it was given."""
    s = run["simd"]
    how = f"STICKSLIP_SIMD={forced}" if forced else "its own choice"
    if s["path"]:
        return f"{s['path']} (of {', '.join(s['available'])}; _native.simd_path(), {how})"
    feats = rec.get("target_features", [])
    top = [f for f in ("avx512f", "avx2", "fma") if f in feats]
    flags = rec.get("rustflags", [])
    replaced = next((x.split(" (replaces")[0] for x in flags if x.startswith("RUSTFLAGS=")), None)
    cpu = replaced or ("target-cpu=native" if any("native" in x for x in flags) else "no CPU flags")
    ignored = f"; {how} ignored: no run-time choice" if forced else ""
    return f"compiled for {'+'.join(top) or 'x86-64 baseline'} ({cpu}){ignored}"


def figure_rows(runs: dict[str, list[dict]], names: list[str]) -> list[dict]:
    """One row per figure: per build median, min, max over the rounds; ratio of medians (higher is better)."""
    a, b = names  # a = today, b = baseline
    rows = []

    def values(build: str, get) -> list[float]:
        return [v for v in (get(r) for r in runs[build]) if v is not None]

    specs = [("mc", "Monte Carlo 2000 × {dur:g} s", "s", lambda r: r.get("mc_s"), False)]
    for n in (1, 16, 64, 256):
        specs.append((f"batch{n}", f"native vector env, {n} env{'s' if n > 1 else ''}", "env steps/s",
                      lambda r, n=n: r.get("batch", {}).get(str(n)), True))
    specs.append(("single", "single env (gymnasium.make)", "env steps/s", lambda r: r.get("single"), True))
    for n in (1, 16, 64, 256):
        specs.append((f"cpu{n}", f"engine CPU time per env step, {n} env{'s' if n > 1 else ''}, one thread", "ns",
                      lambda r, n=n: r.get("cpu", {}).get(str(n)), False))
    dur = next((r["mc_duration_s"] for r in runs[a] if "mc_duration_s" in r), 200.0)
    for key, label, unit, get, higher in specs:
        va, vb = values(a, get), values(b, get)
        if not va or not vb:
            continue
        ma, mb = statistics.median(va), statistics.median(vb)
        rows.append({"figure": key, "label": label.format(dur=dur), "unit": unit, "higher_is_better": higher,
                     a: {"median": ma, "min": min(va), "max": max(va), "values": va},
                     b: {"median": mb, "min": min(vb), "max": max(vb), "values": vb},
                     "speedup": (ma / mb) if higher else (mb / ma)})
    return rows


def baseline_simd(simd: str, baseline: str) -> str:
    """The ``STICKSLIP_SIMD`` the baseline runs with: ``simd`` (today's) for ``same``, none for ``none``
    (or an empty value), else the path named."""
    if baseline == "same":
        return simd
    return "" if baseline in ("none", "") else baseline


def fmt(v: float, unit: str) -> str:
    return f"{v:.3f}" if unit == "s" else f"{v:.0f}" if unit == "ns" else f"{v / 1000:.1f} k"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", default=DEFAULT_BASELINE, help=f"the baseline ref (default {DEFAULT_BASELINE})")
    ap.add_argument("--current", default="installed", help="'installed' (this venv's stickslip) or a ref to build")
    ap.add_argument("--rounds", type=int, default=5, help="rounds of A/B subprocess pairs (default 5)")
    ap.add_argument("--quick", action="store_true", help="20 s Monte Carlo, short env loops, 2 rounds unless --rounds")
    ap.add_argument("--figures", default="mc,batch,single", help="comma-separated subset of mc,batch,single,cpu")
    ap.add_argument("--cache", type=Path, default=ROOT / "target" / "compare", help="where builds live")
    ap.add_argument("--out", type=Path, default=None, help="where compare.json/compare.md go (default CACHE/report)")
    ap.add_argument("--python", default=sys.executable, help="the interpreter of the venv to use")
    ap.add_argument("--baseline-rustflags", default="",
                    help="RUSTFLAGS for the baseline build, e.g. '-C target-cpu=x86-64-v3' for an AVX2 native build "
                         "(replaces the commit's own rustflags; built in its own directory)")
    ap.add_argument("--simd", default="", help="STICKSLIP_SIMD for today's build (e.g. avx2; default: its own choice)")
    ap.add_argument("--baseline-simd", default="same",
                    help="STICKSLIP_SIMD for the baseline: 'same' (default: --simd's value, honoured by a baseline that "
                         "dispatches at run time), 'none' (its own choice) or a path name")
    ap.add_argument("--build-only", action="store_true", help="build (or reuse) the builds and stop")
    a = ap.parse_args(argv)
    rounds = a.rounds if (a.rounds != 5 or not a.quick) else 2
    if rounds < 1:
        ap.error(f"--rounds = {rounds} is invalid: must be >= 1")
    figs = [f for f in a.figures.split(",") if f]
    bad = [f for f in figs if f not in ("mc", "batch", "single", "cpu")]
    if bad or not figs:
        ap.error(f"--figures = {a.figures!r} is invalid: a comma-separated subset of mc,batch,single,cpu")
    out = a.out or a.cache / "report"
    cache = a.cache.resolve()
    cache.mkdir(parents=True, exist_ok=True)

    base = build(a.baseline, cache, a.python, a.baseline_rustflags)
    cur = current_record() if a.current == "installed" else build(a.current, cache, a.python)
    if a.build_only:
        print(json.dumps({"baseline": base, "current": cur}, indent=1))
        return 0
    names = ["today", "baseline"]
    recs = {"today": cur, "baseline": base}
    simd_env = {"today": a.simd, "baseline": baseline_simd(a.simd, a.baseline_simd)}
    load_before = uptime()
    print(f"CPU: {cpu_model()}, {os.cpu_count()} cores; {load_before}")
    print(f"today = {cur['ref']} {cur['commit'][:12]}, baseline = {base['ref']} {base['commit'][:12]}; "
          f"{rounds} rounds{' (quick)' if a.quick else ''}", flush=True)
    runs: dict[str, list[dict]] = {n: [] for n in names}
    loads: list[float] = []
    for i in range(rounds):
        order = names if i % 2 == 0 else names[::-1]
        for n in order:
            runs[n].append(measure(recs[n], a.python, a.quick, ",".join(figs), simd_env[n]))
            loads.append(os.getloadavg()[0])
        print(f"round {i + 1}/{rounds} done, load {os.getloadavg()[0]:.2f}", flush=True)
    load_after = uptime()
    rows = figure_rows(runs, names)
    simd = {n: simd_label(recs[n], runs[n][0], simd_env[n]) for n in names}
    api = {n: runs[n][0]["api"] for n in names}

    lines = [
        f"CPU: {cpu_model()} ({os.cpu_count()} cores); measured {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}",
        f"load: before `{load_before}`, after `{load_after}`; 1-min load during the runs "
        f"{min(loads):.2f}–{max(loads):.2f}",
        f"today: {cur['ref']} `{cur['commit'][:12]}`, SIMD: {simd['today']}",
        f"baseline: {base['ref']} `{base['commit'][:12]}`, SIMD: {simd['baseline']}",
        f"{rounds} rounds, builds alternating in fresh subprocesses{'; --quick (20 s Monte Carlo, short loops)' if a.quick else ''}",
        "",
        "| figure | baseline (median, range) | today (median, range) | today / baseline |",
        "|---|---|---|---|",
    ]
    for r in rows:
        u = r["unit"]
        cell = lambda s, u=u: f"{fmt(s['median'], u)} ({fmt(s['min'], u)}–{fmt(s['max'], u)})"  # noqa: E731
        lines.append(f"| {r['label']} [{u}] | {cell(r['baseline'])} | {cell(r['today'])} | {r['speedup']:.2f}× |")
    lines += ["", "today / baseline: the speed-up (a time ratio inverted for the Monte Carlo and the CPU times); > 1 means today is faster.",
              "", "APIs used:"]
    for n in names:
        for k, v in api[n].items():
            lines.append(f"- {n} {k}: `{v}`")
    text = "\n".join(lines)
    print()
    print(text)
    out.mkdir(parents=True, exist_ok=True)
    (out / "compare.md").write_text(text + "\n")
    doc = {"cpu": cpu_model(), "cores": os.cpu_count(), "load_before": load_before, "load_after": load_after,
           "load_during": loads, "rounds": rounds, "quick": a.quick, "builds": recs, "simd": simd, "api": api,
           "figures": rows, "runs": runs, "python": platform.python_version()}
    (out / "compare.json").write_text(json.dumps(doc, indent=1))
    print(f"\nwrote {out / 'compare.md'} and {out / 'compare.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
