#!/usr/bin/env bash
# After the suite's rerun (docs/suite.md, "Rerunning the suite"): publish its leaderboard into
# docs/benchmark as measured, and regenerate everything that quotes it. Runs nothing but copies
# and text: the model cards (python -m stickslip.training.cards) and the README's generated
# blocks (docs/hooks.py --readme; tests/test_docs.py fails when they are stale).
#   bash scripts/publish_suite.sh [SUITE]      # SUITE: the benchmark's --out (default out/suite)
set -euo pipefail
cd "$(dirname "$0")/.."
SUITE=${1:-out/suite}
.venv/bin/python -m stickslip.training.report --publish "$SUITE" --out docs/benchmark
.venv/bin/python -m stickslip.training.cards
.venv/bin/python docs/hooks.py --readme
echo "published $SUITE; now: .venv/bin/python -m pytest tests/test_docs.py tests/test_artifacts.py -q && .venv/bin/mkdocs build --strict"
