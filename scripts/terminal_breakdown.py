"""Success by terminal kind, and the motion after a terminal stop, from an ``eval closed-loop`` folder.

    python scripts/terminal_breakdown.py OUT [OUT ...]

For every method under OUT/episodes/: of the episodes whose route ends in a bare stop, a stop-near-target
or a stop-before-target, how many succeed (with a 95 % Wilson interval), how many of those that failed
had every stage done and no contact (the terminal condition alone was missed), and the largest
movement (m) after a terminal stop became final (the record's held decisions).
"""

from __future__ import annotations

import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from rivervln.evaluation.intervals import wilson_interval


def main(folders: list[str]) -> None:
    from rivervln.closed_loop.record import CONTACT

    for folder in folders:
        rows = defaultdict(lambda: defaultdict(list))
        moved = defaultdict(list)
        for path in sorted(Path(folder).glob("episodes/*/*.json")):
            rec = json.loads(path.read_text())
            method, kind = path.parent.name, rec["true_plan"]["phases"][-1]["phase"]
            stages = all(s["status"] == "done" for s in rec["outcome"]["stages"])
            rows[method][kind].append((rec["row"]["success"], stages and rec["outcome"]["reason"] not in CONTACT))
            held = [d for d in rec["decisions"] if d.get("final")]
            if held:
                hold = np.array(held[0]["hold"])
                track = np.array(rec["trajectory"])
                after = track[track[:, 6] >= held[0]["t"]]
                moved[method].append(float(np.hypot(*(after[:, :2] - hold).T).max()) if len(after) else 0.0)
        print(f"## {folder}")
        print("| method | terminal | episodes | success | 95 % interval | failed with every stage done, no contact |")
        print("| --- | --- | ---: | ---: | --- | ---: |")
        for method, kinds in sorted(rows.items()):
            for kind, vals in sorted(kinds.items()):
                k, n = sum(s for s, _ in vals), len(vals)
                lo, hi = wilson_interval(k, n)
                miss = sum(ok and not s for s, ok in vals)
                print(f"| {method} | {kind} | {n} | {k}/{n} = {k / n:.2f} | {lo:.2f}–{hi:.2f} | {miss} |")
        for method, m in sorted(moved.items()):
            print(f"{method}: {len(m)} final stops, largest movement after one {max(m):.2f} m")


if __name__ == "__main__":
    main(sys.argv[1:])
