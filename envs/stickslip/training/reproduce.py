"""A leaderboard the code reproduces: provenance, source fingerprints and ``--verify``.

:func:`provenance` is what ``leaderboard.json`` records about how it was measured: the commit
(and whether the sources had uncommitted changes), the versions of stickslip and its
dependencies, a fingerprint of the core's and the package's sources and of the built
extension (:func:`fingerprint`), the exact command, and the machine (CPU model, core count,
the SIMD path the kernels ran on).

:func:`verify` (``python -m stickslip.training.benchmark --verify DIR``) reruns a sample of a
saved suite's rows — by default the best tuned baseline of every scenario, and one training
run of every agent whose model is found — on the first episodes of their held-out seeds, and
compares every per-episode metric bit for bit with the saved values. It names every row that
differs; the benchmark then exits with status 1.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import json
import os
import platform
import subprocess
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from stickslip.training.paths import PACKAGE, repo_root

#: The distributions whose versions a leaderboard records (those not installed: null).
DEPENDENCIES = ("stickslip", "numpy", "scipy", "gymnasium", "stable-baselines3", "sb3-contrib", "torch", "ray",
                "rliable", "matplotlib")
#: The package's source files that a fingerprint covers (by suffix); the built extension is hashed on its own.
PACKAGE_SUFFIXES = (".py", ".pyi", ".yaml")
#: The core's source files (by suffix, under ``crates/`` of the checkout) and the workspace's files.
CORE_SUFFIXES = (".rs", ".toml")
WORKSPACE_FILES = ("Cargo.toml", "Cargo.lock", "pyproject.toml")


def _hash_files(files: Iterable[tuple[str, Path]]) -> str:
    h = hashlib.sha256()
    for rel, p in sorted(files):
        h.update(rel.encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()


def fingerprint() -> dict[str, str | None]:
    """SHA-256 fingerprints of the sources that produce the figures: ``package`` (the Python
    package's sources, wherever it is installed), ``core`` (the Rust crates and the workspace's
    manifests and lock file: null when the package does not run from a checkout) and ``native``
    (the built extension module)."""
    pkg = [(p.relative_to(PACKAGE).as_posix(), p) for p in PACKAGE.rglob("*")
           if p.is_file() and p.suffix in PACKAGE_SUFFIXES and "__pycache__" not in p.parts]
    root = repo_root()
    core: str | None = None
    if root is not None and (root / "crates").is_dir():
        files = [(p.relative_to(root).as_posix(), p) for p in (root / "crates").rglob("*")
                 if p.is_file() and p.suffix in CORE_SUFFIXES and "target" not in p.parts]
        files += [(f, root / f) for f in WORKSPACE_FILES if (root / f).is_file()]
        core = _hash_files(files)
    from stickslip import _native

    native = Path(_native.__file__)
    return {"package": _hash_files(pkg), "core": core,
            "native": hashlib.sha256(native.read_bytes()).hexdigest() if native.is_file() else None}


def _git(*args: str) -> str:
    try:
        return subprocess.run(["git", *args], capture_output=True, text=True, check=False,
                              cwd=PACKAGE).stdout.strip()
    except OSError:
        return ""


def commit() -> dict[str, Any]:
    """The checkout's commit (full hash; empty when not a checkout) and whether its sources
    (``crates/``, ``envs/``, the manifests) have uncommitted changes."""
    full = _git("rev-parse", "HEAD")
    dirty = bool(_git("status", "--porcelain", "--", "crates", "envs", *WORKSPACE_FILES)) if full else None
    return {"commit": full, "dirty": dirty}


def versions() -> dict[str, str | None]:
    """The installed versions of :data:`DEPENDENCIES` and Python's."""
    out: dict[str, str | None] = {"python": platform.python_version()}
    for d in DEPENDENCIES:
        try:
            out[d] = importlib.metadata.version(d)
        except importlib.metadata.PackageNotFoundError:
            out[d] = None
    return out


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo`` on Linux, else what :mod:`platform` says)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine() -> dict[str, Any]:
    """The machine: CPU model, logical CPUs, the SIMD path the kernels run on (and those available), OS."""
    from stickslip import _native

    path, avail = _native.simd_path()
    return {"cpu": cpu_model(), "logical_cpus": os.cpu_count(), "simd": path, "simd_available": list(avail),
            "system": platform.platform(), "architecture": platform.machine()}


def provenance(command: list[str]) -> dict[str, Any]:
    """Everything ``leaderboard.json`` records about how it was measured (see the module's docstring);
    ``measured_at`` is the short commit, as the leaderboard's sentence quotes it."""
    c = commit()
    return {"measured_at": c["commit"][:7] or "unknown", **c, "command": " ".join(command), "versions": versions(),
            "fingerprint": fingerprint(), "machine": machine()}


# -- verify --


@dataclass
class Difference:
    """One saved per-episode value that the rerun did not reproduce bit for bit."""

    scenario: str
    controller: str
    run: str
    seed: int
    metric: str
    saved: Any
    now: Any

    def __str__(self) -> str:
        who = f"{self.controller}" + (f" ({self.run})" if self.run else "")
        return f"{self.scenario} / {who} / seed {self.seed} / {self.metric}: saved {self.saved!r}, now {self.now!r}"


def _same(a: Any, b: Any) -> bool:
    """Bit for bit, as JSON stores a value: None (a non-finite value) only equals None."""
    if a is None or b is None:
        return a is None and b is None
    return float(a) == float(b) and np.signbit(float(a)) == np.signbit(float(b))


def sample(evals: dict[str, dict[str, Any]], with_agents: bool = True) -> list[tuple[str, dict[str, Any]]]:
    """The rows :func:`verify` reruns by default: per scenario the best tuned baseline (the first
    classical row of the leaderboard's order, :func:`stickslip.training.report.best_of`) and, with ``with_agents``, the first run of every agent."""
    from stickslip.training.report import best_of, rows_of

    out = []
    for name, ev in evals.items():
        agents = {c["name"] for c in ev["controllers"] if c.get("run")}  # an agent's row names its training run
        ranked = rows_of(ev)
        rows = [r["controller"] for r in ranked]
        picks = [best_of(ranked)[0]["controller"]] + ([r for r in rows if r in agents] if with_agents else [])
        for p in picks:
            c = next(c for c in ev["controllers"] if c["name"] == p)
            out.append((name, c))
    return out


def verify(folder: Path, n_episodes: int = 10, models: Path | None = None, log: Callable[[str], None] = print,
           rows: list[tuple[str, dict[str, Any]]] | None = None, names: list[str] | None = None) -> list[Difference]:
    """Rerun a sample of the saved suite in ``folder`` (the benchmark's ``--out``, or the committed
    ``docs/benchmark/suite``) and compare every per-episode metric of its first ``n_episodes``
    episodes bit for bit with the saved values. ``rows`` (scenario, saved controller) default to
    :func:`sample`; an agent is rerun from ``models/<scenario trained on>/<run>/`` (best_model.zip,
    else model.zip) and skipped, with a message, when that is not there. ``names``: only these
    scenarios. Returns the differences
    (empty: everything reproduced)."""
    from stickslip import controllers as ctl
    from stickslip import evaluation as E
    from stickslip import scenarios
    from stickslip.env import make_config
    from stickslip.training.benchmark import GENERALIST, MODEL_FILES, _json_safe
    from stickslip.training.report import load_results

    evals, tunings = load_results(Path(folder))
    if names is not None:
        evals = {n: ev for n, ev in evals.items() if n in names}
    todo = rows if rows is not None else sample(evals, with_agents=models is not None)
    diffs: list[Difference] = []
    checked = 0
    for name, c in todo:
        ev = evals[name]
        cfg = make_config(ev["config"]) if "config" in ev else scenarios.config(name)
        seeds = [int(s) for s in c["seeds"][:n_episodes]]
        label = c["name"]
        if c.get("run"):  # an agent: its training run's model
            from stickslip.training.evaluate import load_agent

            trained_on = GENERALIST if label == "generalist PPO" else name
            found = [models / trained_on / c["run"] / f for f in MODEL_FILES] if models is not None else []
            path = next((p for p in found if p.exists()), None)
            if path is None:
                log(f"skip {name} / {label} ({c['run']}): no model under {models}")
                continue
            _, policy = load_agent(path)
            from stickslip.training.benchmark import agent_eval_config
            from stickslip.training.evaluate import load_run

            acfg = agent_eval_config(cfg, label, load_run(path))
            controller = ctl.Controller(label, policy, acfg.drive.mode)
            run_cfg = acfg
        else:
            fam = label.split(":", 1)[0]
            controller = E.tuned_controller(tunings[name]["families"][fam], cfg, label)
            run_cfg = cfg
        r = E.evaluate([controller], run_cfg, seeds=seeds)[0]
        now = _json_safe(r.metrics)
        before = len(diffs)
        for key, saved in c["metrics"].items():
            got = now.get(key)
            for i, seed in enumerate(seeds):
                s_v = saved[i]
                n_v = got[i] if got is not None else "missing"
                if n_v == "missing" or not _same(s_v, n_v):
                    diffs.append(Difference(name, label, c.get("run", ""), seed, key, s_v, n_v))
        checked += 1
        what = f"{name} / {label}" + (f" ({c['run']})" if c.get("run") else "")
        n_bad = len(diffs) - before
        log(f"{'ok     ' if n_bad == 0 else 'DIFFERS'} {what}: {len(seeds)} episodes × {len(c['metrics'])} metrics"
            + ("" if n_bad == 0 else f", {n_bad} values differ"))
    if checked == 0:
        raise ValueError(f"nothing to verify in {folder}")
    return diffs


def verify_main(folder: Path, n_episodes: int, models: Path | None, names: list[str] | None = None) -> int:
    """``--verify``: run :func:`verify`, print the differing values (at most 50), return the exit status
    (0: every value reproduced, 1: some differ)."""
    lb = Path(folder).parent / "leaderboard.json" if not (Path(folder) / "leaderboard.json").exists() else \
        Path(folder) / "leaderboard.json"
    if lb.is_file():
        saved = json.loads(lb.read_text()).get("provenance", {})
        fp = saved.get("fingerprint")
        if fp is not None and fp != fingerprint():
            print(f"note: the sources' fingerprint differs from the one {lb} records (measured at "
                  f"{saved.get('measured_at', 'unknown')}): the figures may not reproduce")
    diffs = verify(folder, n_episodes, models, names=names)
    for d in diffs[:50]:
        print(f"  {d}")
    if len(diffs) > 50:
        print(f"  ... and {len(diffs) - 50} more")
    rows = sorted({(d.scenario, d.controller, d.run) for d in diffs})
    if diffs:
        print(f"verify: FAILED: {len(diffs)} values of {len(rows)} rows differ: "
              + "; ".join(f"{s} / {c}" + (f" ({r})" if r else "") for s, c, r in rows))
        return 1
    print("verify: every value reproduced bit for bit")
    return 0
