#!/usr/bin/env bash
# All set-up, then the main job: reproduce the paper's figures and key numbers.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
OUT=${1:-out/paper}
.venv/bin/python -m stickslip.paper --out "$OUT"
echo "Figures and summary.json are in $OUT"
