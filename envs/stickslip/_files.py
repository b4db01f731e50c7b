"""Writing the tools' output files: one rule for every writer.

* Every file is written atomically: into a temporary file in the same folder, then
  ``os.replace``d over the name. A reader (or a resumed run) sees the old file or the whole new
  one, never half a file; and a symbolic link planted at the name is replaced, never followed
  (the file it points to stays untouched).
* A folder the tools create inside the output folder must not be a symbolic link
  (:func:`sub_dir`); the output folder itself (``--out``) may be a link to a folder, not a
  dangling one, not a file, and must be writable (:func:`out_dir`).

Every failure is an :class:`OutputError` (an ``OSError``) whose message names the path; the
command-line tools print it as ``error: ...`` and exit with status 2.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

__all__ = ["OutputError", "append_text", "atomic_write_bytes", "atomic_write_text", "atomic_writer", "out_dir", "save_figure",
           "sub_dir"]


class OutputError(OSError):
    """An output path that cannot or must not be written (the message names it)."""


def out_dir(path: str | os.PathLike[str]) -> Path:
    """The output folder ``path``, created with its parents if missing: an error if it is a file,
    a dangling symbolic link, or not writable."""
    p = Path(path)
    if p.is_symlink() and not p.exists():
        raise OutputError(f"the output folder {str(p)!r} is a dangling symbolic link")
    if p.exists() and not p.is_dir():
        raise OutputError(f"the output folder {str(p)!r} exists and is not a folder")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(f"cannot create the output folder {str(p)!r}: {e.strerror or e}") from e
    if not os.access(p, os.W_OK | os.X_OK):
        raise OutputError(f"the output folder {str(p)!r} is not writable")
    return p


def sub_dir(path: str | os.PathLike[str], root: str | os.PathLike[str] | None = None) -> Path:
    """A folder inside an output folder, created if missing; never a symbolic link, nor is any
    folder between it and ``root`` (the output folder; default: its parent only is trusted)."""
    p = Path(path)
    chain = [p]
    if root is not None:
        r = Path(root)
        if r not in p.parents:
            raise OutputError(f"{str(p)!r} is not inside {str(r)!r}")
        chain = [q for q in [p, *p.parents] if q != r and r in q.parents]
    for q in chain:
        if q.is_symlink():
            raise OutputError(f"{str(q)!r} is a symbolic link: refusing to write through it")
    if p.exists() and not p.is_dir():
        raise OutputError(f"{str(p)!r} exists and is not a folder")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(f"cannot create the folder {str(p)!r}: {e.strerror or e}") from e
    return p


@contextlib.contextmanager
def atomic_writer(path: str | os.PathLike[str], mode: str = "wb", **kwargs: Any) -> Iterator[IO[Any]]:
    """A file object writing ``path`` atomically (see the module's rule); ``mode`` "w" or "wb"
    and ``kwargs`` (encoding, newline) as for ``open``. On an error the old file stays."""
    p = Path(path)
    if p.is_dir() and not p.is_symlink():
        raise OutputError(f"{str(p)!r} is a folder, not a file")
    try:
        fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
    except OSError as e:
        raise OutputError(f"cannot write {str(p)!r}: {e.strerror or e}") from e
    try:
        with open(fd, mode, **kwargs) as f:
            yield f
        os.chmod(tmp, 0o644)
        os.replace(tmp, p)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_writer(path, "w", encoding="utf-8") as f:
        f.write(text)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_writer(path, "wb") as f:
        f.write(data)


def append_text(path: str | os.PathLike[str]) -> IO[str]:
    """``path`` opened for appending (a log), refusing a symbolic link there (``O_NOFOLLOW``)."""
    flags = os.O_WRONLY | os.O_APPEND | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0)
    try:
        fd = os.open(path, flags, 0o644)
    except OSError as e:
        raise OutputError(f"cannot append to {str(path)!r}: {e.strerror or e}"
                          + (" (a symbolic link: refusing to write through it)" if Path(path).is_symlink() else "")) from e
    return open(fd, "a", encoding="utf-8")


def save_figure(fig: Any, path: str | os.PathLike[str], dpi: float) -> None:
    """``fig.savefig`` to ``path`` atomically (the format from the suffix)."""
    fmt = Path(path).suffix.lstrip(".").lower() or "png"
    with atomic_writer(path, "wb") as f:
        fig.savefig(f, format=fmt, dpi=dpi)
