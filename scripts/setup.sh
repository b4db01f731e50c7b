#!/usr/bin/env bash
# Set up everything from the package registries: a virtualenv in .venv with the
# project's Python dependencies and the Rust extension built in release mode.
# Safe to run again: it only rebuilds what changed.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
# -e: editable install; maturin builds the Rust crate (release profile, see pyproject.toml)
.venv/bin/python -m pip install --quiet -e ".[test]"
.venv/bin/python -c "import stickslip; print('stickslip', stickslip.__version__, 'ready in .venv')"
