"""Rewrite the committed agents' run.json files so that they record no absolute machine path.

    python scripts/relative_run_paths.py [models]        # run once; a second run changes nothing

The runs of models/ were trained before run.json recorded paths relative to the
repository: ``config_file`` and the launcher in ``command`` hold the absolute paths of
the checkout that trained them. Each becomes the file's path in the repository at the
commit the run records (``versions.git_commit``): the longest tail of the absolute path
that is a file of that commit (``git ls-tree``), else the file name alone. Nothing else
changes (not retrained; the key order and the JSON layout are kept).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from functools import cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@cache
def files_at(commit: str) -> frozenset[str]:
    """Every file path of the repository at ``commit`` (empty if the commit is not here)."""
    r = subprocess.run(["git", "ls-tree", "-r", "--name-only", commit], cwd=ROOT, capture_output=True, text=True,
                       check=False)
    return frozenset(r.stdout.split()) if r.returncode == 0 else frozenset()


def relative(path: str, commit: str) -> str:
    """An absolute path of the checkout that trained a run, as a path in the repository at ``commit``."""
    if not os.path.isabs(path):
        return path
    parts = Path(path).parts[1:]
    files = files_at(commit)
    for i in range(len(parts)):
        tail = "/".join(parts[i:])
        if tail in files:
            return tail
    return parts[-1] if parts else path


def rewrite(run: dict, commit: str) -> dict:
    out = dict(run)
    if isinstance(run.get("config_file"), str):
        out["config_file"] = relative(run["config_file"], commit)
    if isinstance(run.get("command"), list):
        out["command"] = [relative(a, commit) if isinstance(a, str) else a for a in run["command"]]
    return out


def main(argv: list[str]) -> int:
    models = Path(argv[0]) if argv else ROOT / "models"
    changed = 0
    for path in sorted(models.glob("*/*/run.json")):
        run = json.loads(path.read_text())
        new = rewrite(run, run.get("versions", {}).get("git_commit", "HEAD") or "HEAD")
        if new != run:
            path.write_text(json.dumps(new, indent=1, default=str))
            changed += 1
    print(f"rewrote {changed} run.json files under {models}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
