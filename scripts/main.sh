#!/usr/bin/env bash
# All set-up, then the main job: train PPO with the default config (a short budget,
# about a minute on 2 cores), evaluate it on 100 held-out friction seeds against the
# fixed-setting baseline and the industrial drives, and write the report.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
OUT=${1:-out}
.venv/bin/python -m stickslip.training.train --algo ppo --seed 0 --out "$OUT/runs/ppo_s0"
.venv/bin/python -m stickslip.training.evaluate "$OUT/runs/ppo_s0/best_model.zip" all --episodes 100 --out "$OUT/report"
echo "The report is $OUT/report/report.md (plots, results.csv and results.json beside it)."
