#!/usr/bin/env bash
# The main job: set up, then sample a river world and draw its map (out/world.json, out/world.png).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/rivervln world sample --seed 0 --out out/world.json
.venv/bin/rivervln world show out/world.json --out out/world.png
