#!/usr/bin/env bash
# All set-up, then reproduce the paper (Qiu, Yang & Butt 2016): figures and summary.json.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
OUT=${1:-out/paper}
.venv/bin/python -m stickslip.paper --out "$OUT"
echo "Figures and summary.json are in $OUT"
