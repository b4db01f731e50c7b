"""Paths in a run's ``run.json`` are relative to the repository, never absolute machine paths.

A path is recorded as the file's path in the stickslip repository: a file of the
package (``envs/stickslip/...``, wherever the package is installed: a checkout or
site-packages), else a file inside the checkout the package runs from (its path from
the repository root), else its file name alone (a file elsewhere on the machine: its
content is recorded anyway, e.g. a config file's hyperparameters). :func:`resolve`
finds a recorded path again on this machine, in this checkout or installed package.
A command line is recorded as ``python -m <module> ARGS`` with every absolute path
among the arguments recorded the same way.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

#: The installed package (``envs/stickslip`` in a checkout).
PACKAGE = Path(__file__).resolve().parents[1]
#: The package's path inside the repository.
PACKAGE_IN_REPO = "envs/stickslip"
#: Paths recorded before a file moved, and where it is now (``training/`` moved under the package).
MOVED = {"training/": "envs/stickslip/training/"}


def repo_root() -> Path | None:
    """The root of the checkout the package runs from (an editable install), or None (installed elsewhere)."""
    root = PACKAGE.parents[1]
    return root if (root / "pyproject.toml").is_file() and (root / PACKAGE_IN_REPO).is_dir() else None


def portable(path: str | os.PathLike[str]) -> str:
    """``path`` as recorded in a ``run.json``: repository-relative (POSIX), or the file name alone
    for a file outside the repository and the package. A relative path is kept as given."""
    p = Path(path)
    if not p.is_absolute():
        return p.as_posix()
    p = p.resolve()
    if p.is_relative_to(PACKAGE):
        return f"{PACKAGE_IN_REPO}/{p.relative_to(PACKAGE).as_posix()}"
    root = repo_root()
    if root is not None and p.is_relative_to(root):
        return p.relative_to(root).as_posix()
    return p.name


def _module_of(path: Path) -> str | None:
    """The module name of a ``.py`` file of the package, e.g. ``stickslip.training.benchmark``."""
    p = path.resolve()
    if p.suffix != ".py" or not p.is_relative_to(PACKAGE):
        return None
    parts = ("stickslip", *p.relative_to(PACKAGE).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__main__" else parts)


def portable_arg(arg: str) -> str:
    """One command-line argument as recorded: an absolute path (or ``--opt=/abs/path``) made portable."""
    if arg.startswith("--") and "=" in arg:
        opt, val = arg.split("=", 1)
        return f"{opt}={portable(val)}" if os.path.isabs(val) else arg
    return portable(arg) if os.path.isabs(arg) else arg


def portable_command(argv: Sequence[str], module: str | None = None) -> list[str]:
    """A command line as recorded: ``python -m <module> ARGS`` where ``argv[0]`` is a module of the
    package (or ``module`` is given: the job that ran, whatever launched it), else the launcher's
    portable path; absolute paths among the arguments made portable (:func:`portable`)."""
    if not argv:
        return ["python", "-m", module] if module else []
    head = Path(argv[0])
    mod = module or _module_of(head)
    first = ["python", "-m", mod] if mod else [portable(head) if head.suffix == ".py" else head.name]
    return first + [portable_arg(str(a)) for a in argv[1:]]


def resolve(recorded: str | None) -> Path | None:
    """The file a recorded path names, on this machine (the installed package, then this checkout,
    then a moved file's new place), or None where it is not here (a file-name-only record, or a file
    since deleted). An absolute path (written before paths were recorded relative) resolves through
    its path after the last ``/training/`` or ``/envs/stickslip/``."""
    if not recorded:
        return None
    rel = recorded
    if os.path.isabs(rel):
        for marker in (f"/{PACKAGE_IN_REPO}/", "/training/"):
            if marker in rel:
                rel = marker[1:] + rel.rsplit(marker, 1)[1]
                break
    cands: list[Path] = []
    if rel.startswith(PACKAGE_IN_REPO + "/"):
        cands.append(PACKAGE / rel[len(PACKAGE_IN_REPO) + 1:])
    root = repo_root()
    if root is not None and not os.path.isabs(rel):
        cands.append(root / rel)
    for old, new in MOVED.items():
        if rel.startswith(old):
            cands.append(PACKAGE / new[len(PACKAGE_IN_REPO) + 1:] / rel[len(old):])
    return next((c for c in cands if c.exists()), None)
