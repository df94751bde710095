#!/usr/bin/env bash
# The main job: set up, then one closed-loop PGT-NAV episode on the shipped checkpoint (a three-opening
# bridge, a gate, a turn and a stop), writing demo/episode.gif, demo/map.png and demo/metrics.json.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/rivervln demo --out demo
