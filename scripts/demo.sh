#!/usr/bin/env bash
# The main job: set up, sample a river world, draw its map and one camera frame with its grounding boxes
# (out/world.json, out/world.png, out/frame.png).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/rivervln world sample --seed 0 --out out/world.json
.venv/bin/rivervln world show out/world.json --out out/world.png
.venv/bin/rivervln render out/world.json --boxes --size 1280x720 --out out/frame.png
