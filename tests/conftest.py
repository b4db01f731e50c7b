"""Fixtures shared by the test files; the shared plain helpers are in ``_helpers.py``."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

# ``from _helpers import ...`` in the test files: pytest's default (prepend) import mode puts
# tests/ on sys.path already; this keeps it so under --import-mode=append/importlib too.
_TESTS = str(Path(__file__).resolve().parent)
if _TESTS not in sys.path:
    sys.path.insert(0, _TESTS)


@pytest.fixture
def torch_threads():
    import torch

    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)
