"""docs/results.md's tables, and the issue-32 targets measured, from one `scripts/make_tables.sh` folder.

    python scripts/collect_tables.py OUT          # writes OUT/tables.md and prints it

OUT is what make_tables.sh writes (any part may be missing; a missing part is named, not guessed):

- ``OUT/seed<S>/val/``: ``eval closed-loop --tasks all`` of the floors, PGT-NAV (and its learned-stop
  variant) and the expert on dataset seed S: Table II per seed and the bench;
- ``OUT/seed<S>/table3/``: ``eval closed-loop --tasks left,right`` of the baselines and ablations: Table III
  is their rows with the Left and Right rows of the seed's Val run (the same trials);
- ``OUT/table1.json``: ``eval offline`` (Table I); ``OUT/sensitivity_<split>.json``: ``eval sensitivity``.

Every SR is printed with its trials and Wilson 95 % interval (rivervln.evaluation.intervals).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from rivervln.evaluation.closed_loop_metrics import aggregate
from rivervln.evaluation.closed_loop_tables import (
    METHOD_LABELS,
    PAPER_TABLE3,
    PHASE_AWARE,
    TASK_LABELS,
    left_right,
    sr_interval,
    task_sr_markdown,
)
from rivervln.evaluation.offline import table_markdown
from rivervln.evaluation.sensitivity import sensitivity_markdown
from rivervln.tasks.splits import TEST_UNSEEN
from rivervln.utils.atomic import atomic_write

TASKS = ("long", "bridge", "left", "right", "l-turn", "r-turn")
BASELINES = ("gnm-style", "vint-style")
ABLATIONS = ("no-phase", "no-temporal", "no-grounding")
LEAD = 0.3  # issue 32: PGT-NAV leads each baseline by at least this SR on left/right
SHUFFLE_RATIO = 2.0  # issue 32: vision shuffled raises PGT-NAV's lateral W6 error at least this much


def _read(path: Path):
    return json.loads(path.read_text()) if path.is_file() else None


def seed_infos(out: Path, part: str) -> dict[int, dict]:
    """Dataset seed -> the ``eval_info.json`` of ``OUT/seed<S>/<part>/`` (seeds in numeric order)."""
    found = {}
    for folder in out.glob("seed*"):
        if folder.name[4:].isdigit() and (info := _read(folder / part / "eval_info.json")) is not None:
            found[int(folder.name[4:])] = info
    return dict(sorted(found.items()))


def pooled_seeds(*parts: dict[int, dict]) -> dict[int, dict]:
    """Per seed, one evaluation of every method found in any of ``parts`` (seed -> eval_info): their
    episode rows together, a method's rows from the first part that has it."""
    pooled: dict[int, dict] = {}
    for part in parts:
        for s, info in part.items():
            into = pooled.setdefault(s, {"per_episode": [], "aggregated": {}})
            new = [m for m in info["aggregated"] if m not in into["aggregated"]]
            into["per_episode"] += [r for r in info["per_episode"] if r["method"] in new]
            into["aggregated"] |= {m: info["aggregated"][m] for m in new}
    return dict(sorted(pooled.items()))


def sr_cell(a: dict | None, digits: int = 3) -> str:
    """``SR (low–high, n)`` of an aggregate; "–" without trials."""
    if not a or not a.get("trials"):
        return "–"
    low, high = sr_interval(a)
    return f"{a['sr']:.{digits}f} ({low:.2f}–{high:.2f}, {a['trials']})"


def table2_by_seed(infos: dict[int, dict], method: str) -> str | None:
    """One row per dataset seed: SR per task, the Val average and Test-Unseen with intervals, contact."""
    rows = [(s, info["aggregated"][method]) for s, info in infos.items() if method in info["aggregated"]]
    if not rows:
        return None
    head = ("| Dataset seed | " + " | ".join(TASK_LABELS[t] for t in TASKS)
            + " | Val avg. SR (95 %, trials) | Test-Unseen SR (95 %, trials) | Coll. Val / Test-Unseen |")
    lines = [head, "| --- |" + " ---: |" * (len(TASKS) + 2) + " --- |"]
    for s, agg in rows:
        tasks = " | ".join(f"{agg[t]['sr']:.2f}" if agg.get(t, {}).get("trials") else "–" for t in TASKS)
        coll = " / ".join(f"{agg[g]['coll']:.3f}" if agg.get(g, {}).get("trials") else "–"
                          for g in ("average", TEST_UNSEEN))
        lines.append(f"| {s} | {tasks} | {sr_cell(agg.get('average'))} | {sr_cell(agg.get(TEST_UNSEEN), 2)} | "
                     f"{coll} |")
    return "\n".join(lines)


def table3_by_seed(infos: dict[int, dict]) -> str | None:
    """Table III: each method's left/right SR per seed, then SCR, PLR, Coll. and WPR over all seeds' trials."""
    methods = [m for m in METHOD_LABELS if any(m in i["aggregated"] for i in infos.values())]
    if not methods:
        return None
    seeds = list(infos)
    head = ("| Method | " + " | ".join(f"SR, seed {s} (95 %, trials)" for s in seeds)
            + " | SCR | PLR | Coll. | WPR (all seeds) | Paper (SR / SCR / PLR / Coll. / WPR) |")
    lines = [head, "| --- |" + " ---: |" * (len(seeds) + 4) + " --- |"]
    for m in methods:
        cells = [sr_cell(left_right(infos[s], m)) for s in seeds]
        pooled = aggregate([r for i in infos.values() for r in i["per_episode"]
                            if r["method"] == m and r["group"] in ("left", "right")])
        rest = [("–" if k == "scr" and m not in PHASE_AWARE else
                 "–" if pooled.get(k) is None else f"{pooled[k]:.3f}") for k in ("scr", "plr", "coll", "wpr")]
        paper = " / ".join("–" if v is None else f"{v:.3f}" for v in PAPER_TABLE3[m]) if m in PAPER_TABLE3 else "–"
        lines.append(f"| {METHOD_LABELS[m]} | " + " | ".join(cells + rest) + f" | {paper} |")
    return "\n".join(lines)


def table3_targets(infos: dict[int, dict]) -> list[str]:
    """Per seed: PGT-NAV's lead over each baseline (≥ LEAD) and whether every ablation is below it."""
    lines = []
    for s, info in infos.items():
        sr = {m: left_right(info, m) for m in ("pgt-nav", *BASELINES, *ABLATIONS) if m in info["aggregated"]}
        if "pgt-nav" not in sr:
            lines.append(f"- seed {s}: no PGT-NAV row; the Table III targets are not measured")
            continue
        p = sr["pgt-nav"]["sr"]
        leads = [f"{METHOD_LABELS[b]} {p - sr[b]['sr']:+.3f}" for b in BASELINES if b in sr]
        missing = [METHOD_LABELS[m] for m in (*BASELINES, *ABLATIONS) if m not in sr]
        lead_ok = all(p - sr[b]["sr"] >= LEAD - 1e-9 for b in BASELINES if b in sr)
        below = [METHOD_LABELS[a] for a in ABLATIONS if a in sr and sr[a]["sr"] >= p]
        verdict = "met" if lead_ok and not below and not missing else "missed" if not missing else "incomplete"
        lines.append(f"- seed {s}: PGT-NAV {p:.3f}; lead over {', '.join(leads) or 'no baseline'} "
                     f"(target ≥ {LEAD}); ablations at or above it: {', '.join(below) or 'none'}"
                     + (f"; not measured: {', '.join(missing)}" if missing else "") + f" — {verdict}")
    return lines


def table1_targets(results: dict) -> list[str]:
    if "pgt-nav" not in results:
        return ["- Table I: no PGT-NAV row; not measured"]
    lowest = min(results, key=lambda m: results[m]["rec_ade"])
    ok = lowest == "pgt-nav" and len(results) == 6
    return [f"- Table I: lowest Rec. ADE is {METHOD_LABELS.get(lowest, lowest)} ({results[lowest]['rec_ade']:.2f} m); "
            f"PGT-NAV {results['pgt-nav']['rec_ade']:.2f} m, {len(results)} of 6 methods scored — "
            + ("met" if ok else "missed" if len(results) == 6 else "incomplete")]


def shuffle_targets(split: str, results: dict) -> list[str]:
    rows = results.get("pgt-nav")
    if not rows or "true inputs" not in rows or "visual shuffled" not in rows:
        return [f"- sensitivity ({split}): no PGT-NAV rows; not measured"]
    true, shuffled = rows["true inputs"]["lateral_w6"], rows["visual shuffled"]["lateral_w6"]
    ratio = shuffled / true if true > 0 else float("inf")
    return [f"- sensitivity ({split}): PGT-NAV's lateral W6 error {true:.3f} m, {shuffled:.3f} m with vision "
            f"shuffled ({ratio:.2f}×; target ≥ {SHUFFLE_RATIO}×) — {'met' if ratio >= SHUFFLE_RATIO else 'missed'}"]


def collect(out: Path) -> str:
    val, t3 = seed_infos(out, "val"), seed_infos(out, "table3")
    parts, targets = [f"# Tables from {out}\n"], []
    for method in ("pgt-nav", "pgt-nav-learned-stop"):
        md = table2_by_seed(val, method)
        parts.append(f"## Table II by seed: {METHOD_LABELS[method]}\n\n" + (md or "(no run of it under seed*/val)"))
    for s, info in val.items():
        parts.append(f"## SR per task and method, seed {s} (the bench)\n\n" + task_sr_markdown(info["aggregated"]))
    t3 = pooled_seeds(val, t3)
    md = table3_by_seed(t3)
    parts.append("## Table III (left/right)\n\n" + (md or "(no run under seed*/val or seed*/table3)"))
    targets += table3_targets(t3) or ["- Table III: no run under seed*/val or seed*/table3; not measured"]
    if (t1 := _read(out / "table1.json")) is not None:
        parts.append("## Table I (Val)\n\n" + table_markdown(t1))
        targets += table1_targets(t1)
    else:
        targets.append("- Table I: no table1.json; not measured")
    for split in ("val", "test-unseen"):
        if (sens := _read(out / f"sensitivity_{split}.json")) is not None:
            parts.append(f"## Input sensitivity ({split})\n\n" + sensitivity_markdown(sens))
            targets += shuffle_targets(split, sens)
    parts.append("## Issue 32's targets\n\n" + "\n".join(targets))
    return "\n\n".join(parts) + "\n"


def main(argv: list[str]) -> None:
    if len(argv) != 1 or not Path(argv[0]).is_dir():
        sys.exit("usage: python scripts/collect_tables.py OUT   (OUT: a folder scripts/make_tables.sh wrote)")
    out = Path(argv[0])
    text = collect(out)
    atomic_write(out / "tables.md", lambda tmp: tmp.write_text(text))
    print(text)


if __name__ == "__main__":
    main(sys.argv[1:])
