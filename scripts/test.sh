#!/usr/bin/env bash
# All set-up, the lint checks, then every test: the Rust tests (cargo test) and the Python tests (pytest).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# lint first (each step fails the script): Rust formatting and clippy, ruff, mypy, the stub check
echo "== lint"
cargo fmt --all --check
cargo clippy --all-targets --release -- -D warnings
.venv/bin/ruff check envs tests benchmarks docs/hooks.py
.venv/bin/python -m mypy
.venv/bin/python -m mypy.stubtest stickslip._native
echo "== cargo test"
cargo test --workspace --exclude stickslip-py
echo "== pytest"
.venv/bin/python -m pytest tests "$@"
# the documentation site must build without a warning (quiet: prints nothing on success)
NO_MKDOCS_2_WARNING=1 .venv/bin/python -m mkdocs build --strict -q
