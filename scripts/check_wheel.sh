#!/usr/bin/env bash
# Build rivervln's sdist and wheel, install the wheel into a fresh venv (no source tree on its path) and
# run `rivervln demo` from another folder: the install a user gets from `pip install rivervln`.
# Run after scripts/setup.sh (it uses .venv's `build`). CI runs it after the tests.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

.venv/bin/python -m build --outdir "$work/dist" . > "$work/build.log" 2>&1 || { tail -40 "$work/build.log"; exit 1; }
wheel=$(ls "$work"/dist/rivervln-*.whl)
ls "$work"/dist/rivervln-*.tar.gz > /dev/null
echo "check_wheel: built $(basename "$wheel") ($(du -h "$wheel" | cut -f1)) and the sdist"

"$PY" -m venv "$work/venv"
"$work/venv/bin/python" -m pip install -q --upgrade pip
"$work/venv/bin/python" -m pip install -q torch==2.13.0  # the CPU build first, as scripts/setup.sh does
"$work/venv/bin/python" -m pip install -q "$wheel"

mkdir "$work/elsewhere" && cd "$work/elsewhere"
# Without the text encoder's weights the demo stops with one error that names the command.
if "$work/venv/bin/rivervln" demo --out "$work/no-weights" > "$work/no-weights.log" 2>&1; then
  echo "check_wheel: the demo ran without the text encoder's weights"; exit 1
fi
grep -q "rivervln install-text-encoder" "$work/no-weights.log" || { cat "$work/no-weights.log"; exit 1; }
test ! -e "$work/no-weights" || { echo "check_wheel: the failed demo left $work/no-weights"; exit 1; }
"$work/venv/bin/rivervln" install-text-encoder > /dev/null 2>&1
"$work/venv/bin/rivervln" demo --out demo | tail -3
for f in episode.gif map.png metrics.json episode.json; do
  test -s "demo/$f" || { echo "check_wheel: the demo did not write $f"; exit 1; }
done
"$work/venv/bin/python" - <<'PY'
import json, rivervln
meta = json.load(open("demo/metrics.json"))
assert "site-packages" in rivervln.__file__, rivervln.__file__
assert "site-packages" in json.load(open("demo/episode.json"))["checkpoint"], "the wheel's own checkpoint"
print(f"check_wheel: ok (rivervln from {rivervln.__file__.rsplit('/', 2)[0]}; demo {meta['outcome']['reason']})")
PY
