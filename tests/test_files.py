"""The files the tools write (issue 18): atomic, never through a planted symbolic link, a clear
``error: ...`` and exit 2 for an unusable ``--out``, and a damaged cache entry redone."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import stickslip as ss
from stickslip import _files
from stickslip import controllers as C
from stickslip import evaluation as E
from stickslip.training import benchmark, evaluate

from _helpers import ROOT

FAST = ss.EnvConfig(episode_s=20.0, metrics_start_s=5.0, warmup_s=10.0)


def run_module(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout)


def plant(tmp_path: Path, name: str) -> tuple[Path, Path]:
    """A symbolic link ``out/name`` to a file outside ``out`` holding "precious"."""
    out, target = tmp_path / "out", tmp_path / f"precious-{name}"
    out.mkdir(exist_ok=True)
    target.write_text("precious")
    (out / name).symlink_to(target)
    return out, target


def test_an_atomic_write_replaces_a_planted_link_and_leaves_its_target():
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        out, target = plant(Path(d), "x.json")
        _files.atomic_write_text(out / "x.json", "{}")
        assert target.read_text() == "precious"
        assert not (out / "x.json").is_symlink() and (out / "x.json").read_text() == "{}"
        assert sorted(p.name for p in out.iterdir()) == ["x.json"]  # no temporary file left
        (out / "sub").symlink_to(Path(d))
        with pytest.raises(_files.OutputError, match="symbolic link"):
            _files.sub_dir(out / "sub")
        (out / "runs").mkdir()
        (out / "runs" / "planted").symlink_to(Path(d))
        with pytest.raises(_files.OutputError, match="planted' is a symbolic link"):
            _files.sub_dir(out / "runs" / "planted" / "ppo_s0", root=out)
        assert _files.sub_dir(out / "runs" / "fresh" / "ppo_s0", root=out).is_dir()
        (out / "log").symlink_to(target)
        with pytest.raises(_files.OutputError, match="symbolic link"):
            _files.append_text(out / "log")
        assert target.read_text() == "precious"


def test_a_failed_write_keeps_the_old_file(tmp_path):
    p = tmp_path / "a.txt"
    p.write_text("old")
    with pytest.raises(RuntimeError), _files.atomic_writer(p, "w") as f:
        f.write("half")
        raise RuntimeError("interrupted")
    assert p.read_text() == "old" and [q.name for q in tmp_path.iterdir()] == ["a.txt"]


def test_the_report_writers_do_not_follow_planted_links(tmp_path):
    names = ["report.md", "results.csv", "results.json", "ssi_rop.png", "traces.png"]
    out = tmp_path / "out"
    targets = [plant(tmp_path, n)[1] for n in names]
    res = E.evaluate([C.baseline("fixed", FAST, speed_rad_s=8.0, wob_n=3.5e5)], FAST, 2)
    E.write_report(res, out, FAST)
    assert all(t.read_text() == "precious" for t in targets)
    assert all((out / n).is_file() and not (out / n).is_symlink() for n in names)


@pytest.mark.parametrize("kind", ["file", "dangling", "uncreatable"])
@pytest.mark.parametrize("tool", ["paper", "evaluate", "benchmark"])
def test_an_unusable_out_is_an_error_line_and_exit_2(tmp_path, tool, kind):
    out = tmp_path / "out"
    if kind == "file":
        out.write_text("a file")
    elif kind == "dangling":
        out.symlink_to(tmp_path / "nowhere")
    else:
        out = Path("/proc/stickslip-cannot-create-this")
    args = {"paper": ["stickslip.paper", "--samples", "8"],
            "evaluate": ["stickslip.training.evaluate", "fixed", "--episodes", "1", "--no-map"],
            "benchmark": ["stickslip.training.benchmark", "--serial", "--suite", "Paper", "--seeds", "1"]}[tool]
    r = run_module(*args, "--out", str(out))
    assert r.returncode == 2, r.stdout[-1000:] + r.stderr[-2000:]
    assert "Traceback" not in r.stderr and r.stderr.strip().splitlines()[-1].startswith("error: "), r.stderr[-2000:]
    assert str(out) in r.stderr
    if kind == "file":
        assert out.read_text() == "a file"


@pytest.mark.parametrize("content", ["[1, 2]", '"text"', "{\"env_id\": "])
def test_evaluate_says_what_is_wrong_with_a_run_json_that_is_not_an_object(tmp_path, content):
    (tmp_path / "run.json").write_text(content)
    with pytest.raises(ValueError, match=r"run\.json.*(JSON object|not valid JSON)"):
        evaluate.run_config(tmp_path / "model.zip")


def test_an_unreadable_cache_entry_is_missing_with_a_warning(tmp_path, capsys):
    good = tmp_path / "tuning.json"
    good.write_text(json.dumps({"families": {}}))
    assert benchmark._cached(good) == {"families": {}}
    full = json.dumps({"families": {"fixed": {"label": "x" * 100}}}, indent=1)
    truncated = tmp_path / "results.json"
    truncated.write_text(full[: len(full) // 2])  # a write cut off half-way
    assert benchmark._cached(truncated) is None
    err = capsys.readouterr().err
    assert "warning" in err and str(truncated) in err
    (tmp_path / "list.json").write_text("[]")
    assert benchmark._cached(tmp_path / "list.json") is None
    assert benchmark._cached(tmp_path / "missing.json") is None
