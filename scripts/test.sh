#!/usr/bin/env bash
# All set-up, then every test: the Rust tests (cargo test) and the Python tests (pytest).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
echo "== cargo test"
cargo test --workspace --exclude stickslip-py
echo "== pytest"
.venv/bin/python -m pytest tests "$@"
