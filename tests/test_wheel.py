"""The portable wheel: builds with maturin, holds what it should, needs no CPU
feature beyond x86-64 outside the run-time-dispatched kernels, installs into a
fresh venv with no Rust toolchain, imports and runs, and computes the same bits
on every SIMD path as the project's own (editable) build.

A full release build in a separate target dir (the project's own build is left
alone) plus a venv with the wheel's dependencies from PyPI: a couple of minutes.
Skipped only if maturin (or the Rust toolchain it drives) cannot be found.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: (demangled) function names whose AVX/AVX-512 code runs only after a CPU check: our kernels'
#: dispatched copies, matrixmultiply's kernels and packing (it checks the CPU itself), the
#: `fma` of compiler_builtins' libm (picked at run time between FMA, FMA4 and software)
DISPATCHED = ("with_avx2", "with_avx512", "kernel_target_", "pack_avx", "fma_with_fma")


def _target_feature_fns() -> set[str]:
    """The names of the core's `#[target_feature]` functions (explicit-SIMD code such as
    `paper_law_avx2`), read from its sources: the compiler lets only code already compiled for
    those features call them, so they too run only after the CPU check."""
    pat = re.compile(r"#\[target_feature\([^)]*\)\]\s*(?:#\[[^\]]*\]\s*)*(?:pub(?:\([^)]*\))?\s+)?(?:unsafe\s+)?fn\s+(\w+)")
    return {m.group(1) for f in (ROOT / "crates" / "stickslip-core" / "src").rglob("*.rs")
            for m in pat.finditer(f.read_text())}

#: instructions beyond the x86-64 baseline (SSE2) we look for outside DISPATCHED, besides every
#: VEX/EVEX-encoded one (mnemonic `v…`), AVX-512 mask registers and ymm/zmm operands. `tzcnt` is not
#: here: LLVM emits `rep bsf` (same bytes) for a non-zero operand, which a baseline CPU runs as `bsf`.
BEYOND_BASELINE = frozenset(
    "andn bextr blsi blsr blsmsk bzhi mulx pdep pext rorx sarx shlx shrx lzcnt popcnt movbe crc32 "
    "roundsd roundss roundpd roundps ptest pshufb palignr pmaxsd pminsd pmaxud pminud pmulld pmuldq "
    "blendvpd blendvps blendpd blendps pblendw pblendvb insertps extractps pextrb pextrd pextrq pinsrb "
    "pinsrd pinsrq pcmpeqq pcmpgtq packusdw dppd dpps haddpd haddps hsubpd hsubps movddup movshdup "
    "movsldup lddqu addsubpd addsubps phaddw phaddd phsubw phsubd psignb psignw psignd pmaddubsw "
    "pmulhrsw pabsb pabsw pabsd mpsadbw phminposuw pcmpestri pcmpestrm pcmpistri pcmpistrm movntdqa".split()
)

#: shared libraries a manylinux extension may need (no libpython: an abi3 module links none)
ALLOWED_NEEDED = {"libc.so.6", "libm.so.6", "libgcc_s.so.1", "libpthread.so.0", "libdl.so.2", "librt.so.1",
                  "ld-linux-x86-64.so.2"}

#: run in a venv: the hash of a small Monte Carlo's mean displacement, and the SIMD path it ran on
HASH_SNIPPET = """
import hashlib, json, stickslip as ss
from stickslip import _native
r = ss.monte_carlo(ss.Params(duration_s=2.0), n_samples=300, seed=2016)
print(json.dumps({"active": _native.simd_path()[0],
                  "sha256": hashlib.sha256(r.mean_displacement_rad.tobytes()).hexdigest()}))
"""

#: run in the fresh venv: no toolchain on PATH, the package comes from the wheel, and it works
SMOKE_SNIPPET = """
import json, shutil, sys
import numpy as np
import gymnasium as gym
import stickslip as ss
from stickslip import _native
assert shutil.which("cargo") is None and shutil.which("rustc") is None, (shutil.which("cargo"), shutil.which("rustc"))
tr = ss.simulate(ss.Params(duration_s=1.0), seed=3)
mc = ss.monte_carlo(ss.Params(duration_s=1.0), n_samples=100, seed=3)
assert np.all(np.isfinite(mc.mean_displacement_rad)) and mc.mean_displacement_rad.size > 1
env = gym.make("stickslip/DrillString-v0")
obs, info = env.reset(seed=0)
env.action_space.seed(0)
obs2, reward, terminated, truncated, info = env.step(env.action_space.sample())
assert np.all(np.isfinite(obs2)) and np.isfinite(reward)
env.close()
import stickslip.training as training
print(json.dumps({"file": ss.__file__, "training": training.__file__, "simd": _native.simd_path(),
                  "obs_shape": list(np.shape(obs2)), "sim_type": type(tr).__name__}))
"""


def _maturin() -> list[str] | None:
    """The command that runs maturin here: on PATH, or as a module of this Python."""
    exe = shutil.which("maturin")
    if exe is not None and subprocess.run([exe, "--version"], capture_output=True).returncode == 0:
        return [exe]
    if subprocess.run([sys.executable, "-m", "maturin", "--version"], capture_output=True).returncode == 0:
        return [sys.executable, "-m", "maturin"]
    return None


def _run(cmd: list[str], **kw) -> subprocess.CompletedProcess[str]:
    p = subprocess.run(cmd, capture_output=True, text=True, **kw)
    assert p.returncode == 0, f"{cmd} failed ({p.returncode}):\n{p.stdout[-4000:]}\n{p.stderr[-4000:]}"
    return p


def _base_python() -> str:
    """The interpreter this venv was made from (a fresh venv must not inherit this one's packages)."""
    return getattr(sys, "_base_executable", None) or shutil.which("python3") or sys.executable


def _clean_env(path: str | None = None, **extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
    if path is not None:
        env["PATH"] = path
    env.update(extra)
    return env


@pytest.fixture(scope="module")
def work():
    with tempfile.TemporaryDirectory(prefix="stickslip-wheel-") as d:
        yield Path(d)


@pytest.fixture(scope="module")
def built(work):
    """(the wheel, the build's output): ``maturin build --release`` into ``work``."""
    maturin = _maturin()
    if maturin is None:
        # no maturin here: try it in a build venv of its own (never in the project's venv)
        bvenv = work / "build-venv"
        subprocess.run([_base_python(), "-m", "venv", str(bvenv)], check=True, capture_output=True)
        pip = subprocess.run([str(bvenv / "bin" / "python"), "-m", "pip", "install", "-q", "maturin>=1.7,<2"],
                             capture_output=True, text=True)
        if pip.returncode != 0:
            pytest.skip("maturin not found (not on PATH, not importable by this Python, and pip could not "
                        f"install it: {pip.stderr.strip()[-300:]})")
        maturin = [str(bvenv / "bin" / "maturin")]
    if shutil.which("cargo") is None:
        pytest.skip("maturin found but no Rust toolchain (cargo) on PATH to build the wheel with")
    # the repo's .cargo/config.toml decides the target CPU (x86-64 baseline), not the caller's RUSTFLAGS
    env = _clean_env(CARGO_TARGET_DIR=str(work / "target"))
    for k in ("RUSTFLAGS", "CARGO_ENCODED_RUSTFLAGS", "CARGO_BUILD_RUSTFLAGS"):
        env.pop(k, None)
    p = _run([*maturin, "build", "--release", "--out", str(work / "dist")], cwd=ROOT, env=env)
    shutil.rmtree(work / "target", ignore_errors=True)  # ~200 MB, not needed any more
    wheels = sorted((work / "dist").glob("*.whl"))
    assert len(wheels) == 1, wheels
    return wheels[0], p.stdout + p.stderr


def test_wheel_builds_installs_and_runs_the_same_bits(built, work):
    wheel, log = built
    version = re.search(r'^version = "([^"]+)"', (ROOT / "pyproject.toml").read_text(), re.M).group(1)
    # one abi3 wheel for every CPython >= 3.10, manylinux (maturin's compliance check passed, so any
    # Linux with at least that glibc installs it; a plain linux_x86_64 tag would mean it did not)
    m = re.fullmatch(rf"stickslip-{re.escape(version)}-cp3(\d+)-abi3-(\S+)\.whl", wheel.name)
    assert m, wheel.name
    assert int(m.group(1)) == 10, wheel.name
    platforms = m.group(2).split(".")
    assert all(re.fullmatch(r"manylinux_\d+_\d+_x86_64|manylinux\d+_x86_64", t) for t in platforms), wheel.name

    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        for need in ("stickslip/_native.abi3.so", "stickslip/py.typed", "stickslip/_native.pyi",
                     "stickslip/__init__.py", "stickslip/distributed.py", "stickslip/training/__init__.py",
                     "stickslip/training/train.py", "stickslip/training/configs/ppo.yaml"):
            assert need in names, f"{need} missing from {wheel.name}: {sorted(names)}"
        assert not any(n.startswith(("tests/", "crates/", "benchmarks/", "training/")) for n in names), sorted(names)
        wheel_meta = next(n for n in names if n.endswith(".dist-info/WHEEL"))
        tags = [ln.split(":", 1)[1].strip() for ln in z.read(wheel_meta).decode().splitlines() if ln.startswith("Tag:")]
        assert tags and all(t.startswith("cp310-abi3-") for t in tags), tags
        so = work / "_native.abi3.so"
        so.write_bytes(z.read("stickslip/_native.abi3.so"))

    objdump = shutil.which("objdump")
    if objdump is not None:
        needed = re.findall(r"NEEDED\s+(\S+)", _run([objdump, "-p", str(so)]).stdout)
        assert needed and set(needed) <= ALLOWED_NEEDED, needed
        _check_baseline_only(objdump, so)

    # a fresh venv with the wheel (dependencies from PyPI), run with no Rust toolchain on PATH
    venv = work / "venv"
    _run([_base_python(), "-m", "venv", str(venv)])
    vpy = str(venv / "bin" / "python")
    _run([vpy, "-m", "pip", "install", "-q", "--disable-pip-version-check", str(wheel)], env=_clean_env())
    bare = _clean_env(path=f"{venv / 'bin'}:/usr/bin:/bin")
    for k in ("CARGO_HOME", "RUSTUP_HOME", "STICKSLIP_SIMD"):
        bare.pop(k, None)
    out = json.loads(_run([vpy, "-c", SMOKE_SNIPPET], cwd=work, env=bare).stdout.strip().splitlines()[-1])
    site = Path(_run([vpy, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], env=bare).stdout.strip())
    assert Path(out["file"]).resolve().is_relative_to(site.resolve()), out  # the wheel's copy, not the tree's
    assert Path(out["training"]).resolve().is_relative_to(site.resolve()), out
    active, supported = out["simd"]
    assert "scalar" in supported and active in supported, out

    # every SIMD path of the wheel, and the project's own build, give the same bits
    hashes = {}
    for path in supported:
        r = json.loads(_run([vpy, "-c", HASH_SNIPPET], cwd=work, env={**bare, "STICKSLIP_SIMD": path}).stdout)
        assert r["active"] == path, r
        hashes[f"wheel/{path}"] = r["sha256"]
    own = json.loads(_run([sys.executable, "-c", HASH_SNIPPET], cwd=ROOT, env=_clean_env()).stdout)
    hashes[f"project/{own['active']}"] = own["sha256"]
    assert len(set(hashes.values())) == 1, hashes


def _check_baseline_only(objdump: str, so: Path) -> None:
    """No instruction beyond the x86-64 baseline outside functions that run only after a CPU check."""
    dis = _run([objdump, "-d", "-C", "--no-show-raw-insn", str(so)]).stdout
    header = re.compile(r"^[0-9a-f]+ <(.*)>:$")
    insn = re.compile(r"^\s+[0-9a-f]+:\t(\S+)\s*(.*)$")
    wide = re.compile(r"%[yz]mm\d|%k[0-7]\b")
    offending: dict[str, set[str]] = {}
    dispatched_seen: set[str] = set()
    fn = ""
    tf_fns = _target_feature_fns()
    assert {"paper_law_avx2", "back_avx512"} <= tf_fns, tf_fns  # the scan finds them
    for line in dis.splitlines():
        h = header.match(line)
        if h:
            fn = h.group(1)
            continue
        i = insn.match(line)
        if i is None:
            continue
        mnemonic, operands = i.groups()
        beyond = ((mnemonic.startswith("v") and mnemonic not in ("verr", "verw"))
                  or re.match(r"k(mov|and|or|xor|not|shift|test|add|unpck|xnor)", mnemonic) is not None
                  or mnemonic in BEYOND_BASELINE or mnemonic.startswith(("pmovzx", "pmovsx"))
                  or wide.search(operands) is not None)
        if not beyond:
            continue
        if any(d in fn for d in DISPATCHED) or re.sub(r"::h[0-9a-f]{16}$", "", fn).rsplit("::", 1)[-1] in tf_fns:
            dispatched_seen.add(fn)
        else:
            offending.setdefault(fn, set()).add(mnemonic)
    assert not offending, "instructions beyond x86-64 outside dispatched code:\n" + "\n".join(
        f"  {f[:160]}: {sorted(ms)}" for f, ms in sorted(offending.items()))
    # and the dispatched kernels are really there (else the check above proves nothing)
    assert any("with_avx2" in f for f in dispatched_seen) and any("with_avx512" in f for f in dispatched_seen), \
        sorted(dispatched_seen)
