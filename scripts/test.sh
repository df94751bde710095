#!/usr/bin/env bash
# Set up, then lint, check the layering, and run the test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/ruff check src tests benchmarks
.venv/bin/lint-imports  # the layer contract in pyproject.toml (docs/architecture.md)
.venv/bin/python -m pytest -n 2 --dist loadfile "$@"  # two processes, a test file each (pytest-xdist)
