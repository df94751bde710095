#!/usr/bin/env bash
# Set up, then lint, check the layering, and run the test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/ruff check src tests benchmarks
if [ -f ../shared/tools/layers.py ]; then .venv/bin/python ../shared/tools/layers.py .; fi
.venv/bin/python -m pytest "$@"
