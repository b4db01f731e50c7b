#!/usr/bin/env bash
# All set-up, then every test: the Rust tests (cargo test) and the Python tests (pytest).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
echo "== cargo test"
cargo test --workspace --exclude stickslip-py
echo "== pytest"
.venv/bin/python -m pytest tests "$@"
# the documentation site must build without a warning (quiet: prints nothing on success)
NO_MKDOCS_2_WARNING=1 .venv/bin/python -m mkdocs build --strict -q
