"""The paper's closed-loop tables as Markdown and CSV, ours beside the paper's (RiverVLN, Tables II and III)."""

from __future__ import annotations

import csv
import io
from pathlib import Path

from rivervln.closed_loop.reference_agents import SCENARIO_AGENT_LABELS
from rivervln.evaluation.closed_loop_metrics import aggregate
from rivervln.evaluation.closed_loop_outputs import table2_suffix
from rivervln.evaluation.intervals import wilson_interval
from rivervln.evaluation.variants import VARIANTS
from rivervln.policies.registry import METHODS
from rivervln.tasks.splits import SPLIT_LABELS, TEST_UNSEEN
from rivervln.utils.folder_lock import exclusive_folder
from rivervln.utils.owned_outputs import OwnedOutputs

TASK_LABELS = {"long": "Long", "bridge": "Bridge", "left": "Left", "right": "Right", "l-turn": "L-Turn",
               "r-turn": "R-Turn", "average": "Avg.", TEST_UNSEEN: SPLIT_LABELS[TEST_UNSEEN]}
_FLOORS = {k: v for k, v in SCENARIO_AGENT_LABELS.items() if k != "expert"}
METHOD_LABELS = {**_FLOORS, **{m.name: m.label for m in METHODS.values()},
                 **{v.name: v.label for v in VARIANTS.values()}, "expert": SCENARIO_AGENT_LABELS["expert"]}
PHASE_AWARE = (*(m.name for m in METHODS.values() if m.phase_aware),  # explicit phase-state tracking
               *(v.name for v in VARIANTS.values() if METHODS[v.base].phase_aware))

# Table "Unity-ROS closed-loop performance": SR, SCR, PLR, Coll, WPR, G-Acc, P-Acc
PAPER_TABLE2 = {
    "long": (0.60, 0.745, 1.03, 0.40, 0.10, 0.945, 0.65), "bridge": (0.95, 0.970, 0.99, 0.00, 0.05, 0.905, 0.95),
    "left": (0.85, 0.960, 1.06, 0.15, 0.05, 0.980, 0.95), "right": (0.90, 0.980, 1.00, 0.05, 0.05, 0.980, 0.95),
    "l-turn": (0.70, 0.925, 0.84, 0.05, 0.25, 0.990, 0.78), "r-turn": (0.75, 0.938, 0.97, 0.10, 0.15, 0.990, 0.81),
    "average": (0.79, 0.920, 0.98, 0.13, 0.11, 0.965, 0.85), TEST_UNSEEN: (0.80, 0.913, 0.95, 0.10, 0.05, 0.95, 0.95),
}
# Table "Closed-loop comparison and ablation on left/right bridge-opening tasks": SR, SCR, PLR, Coll, WPR
PAPER_TABLE3 = {
    "gnm-style": (0.25, None, 0.88, 0.70, 0.15), "vint-style": (0.10, None, 0.97, 0.90, 0.00),
    "no-phase": (0.00, None, None, 1.00, 0.30), "no-grounding": (0.15, 0.25, 1.21, 0.85, 0.40),
    "pgt-nav": (0.875, 0.97, 1.03, 0.10, 0.05),
}
T2_KEYS = ("sr", "scr", "plr", "coll", "wpr", "g_acc", "p_acc")
T3_KEYS = ("sr", "scr", "plr", "coll", "wpr")


def _f(v, digits: int = 3) -> str:
    return "–" if v is None else f"{v:.{digits}f}"


def sr_interval(a: dict) -> tuple[float, float] | None:
    """The Wilson 95 % interval of an aggregate's SR from its successes and trials (None without them)."""
    if not a.get("trials") or "successes" not in a:
        return None
    return wilson_interval(int(a["successes"]), int(a["trials"]))


def _interval(v: tuple[float, float] | None) -> str:
    return "–" if v is None else f"{v[0]:.2f}–{v[1]:.2f}"


def table2_rows(agg: dict[str, dict]) -> list[dict]:
    """``agg``: group -> aggregated metrics of PGT-NAV (tasks, "average", "test-unseen")."""
    order = [g for g in TASK_LABELS if g in agg]
    return [{"task": TASK_LABELS[g], "trials": agg[g].get("trials", 0), "sr_95": sr_interval(agg[g]),
             **{k: agg[g].get(k) for k in T2_KEYS},
             "spl": agg[g].get("spl"), "ndtw": agg[g].get("ndtw"),
             "paper": PAPER_TABLE2.get(g)} for g in order]


def table2_markdown(agg: dict[str, dict]) -> str:
    head = ("| Task | Trials | SR | SR 95 % | SCR | PLR | Coll. | WPR | G-Acc. | P-Acc. | SPL | nDTW | "
            "Paper (SR / SCR / PLR / Coll. / WPR / G-Acc. / P-Acc.) |")
    lines = [head, "| --- |" + " ---: |" * 11 + " --- |"]
    for r in table2_rows(agg):
        paper = " / ".join(_f(v, 3) for v in r["paper"]) if r["paper"] else "–"
        cells = " | ".join(_f(r[k]) for k in (*T2_KEYS, "spl", "ndtw"))
        cells = cells.replace(" | ", f" | {_interval(r['sr_95'])} | ", 1)
        lines.append(f"| {r['task']} | {r['trials']} | {cells} | {paper} |")
    return "\n".join(lines)


def table3_rows(results: dict[str, dict]) -> list[dict]:
    """``results``: method -> aggregated metrics on the pooled left/right trials."""
    order = [m for m in METHOD_LABELS if m in results]
    rows = []
    for m in order:
        a = results[m]
        row = {"method": METHOD_LABELS[m], "trials": a.get("trials", 0), "sr_95": sr_interval(a),
               **{k: a.get(k) for k in T3_KEYS},
               "paper": PAPER_TABLE3.get(m)}
        if m not in PHASE_AWARE:
            row["scr"] = None  # the paper omits SCR for methods without phase-state tracking
        rows.append(row)
    return rows


def table3_markdown(results: dict[str, dict]) -> str:
    lines = ["| Method | Trials | SR | SR 95 % | SCR | PLR | Coll. | WPR | Paper (SR / SCR / PLR / Coll. / WPR) |",
             "| --- |" + " ---: |" * 7 + " --- |"]
    for r in table3_rows(results):
        paper = " / ".join(_f(v, 3) for v in r["paper"]) if r["paper"] else "–"
        cells = [_f(r["sr"]), _interval(r["sr_95"]), *(_f(r[k]) for k in T3_KEYS[1:])]
        lines.append(f"| {r['method']} | {r['trials']} | " + " | ".join(cells) + f" | {paper} |")
    return "\n".join(lines)


def task_sr_rows(agg: dict[str, dict[str, dict]]) -> list[dict]:
    """``agg``: method -> group -> aggregated metrics; one row per method (table order, then any other):
    SR per task, the average and the Test-Unseen row each with its trials and Wilson 95 % interval, and
    contact."""
    groups = [g for g in TASK_LABELS if any(g in a for a in agg.values())]
    order = [m for m in METHOD_LABELS if m in agg] + [m for m in agg if m not in METHOD_LABELS]
    rows = []
    for m in order:
        row = {"method": METHOD_LABELS.get(m, m)}
        for g in groups:
            a = agg[m].get(g, {})
            row[TASK_LABELS[g]] = a.get("sr")
            if g in ("average", TEST_UNSEEN):
                row[f"{TASK_LABELS[g]} trials"], row[f"{TASK_LABELS[g]} 95 %"] = a.get("trials"), sr_interval(a)
        rows.append(row | {"Coll. (avg.)": agg[m].get("average", {}).get("coll")})
    return rows


def task_sr_markdown(agg: dict[str, dict[str, dict]]) -> str:
    """SR per task and method; the average and Test-Unseen cells as ``SR (low–high, n)``."""
    rows = task_sr_rows(agg)
    cols = [c for c in rows[0] if c != "method" and not c.endswith((" trials", " 95 %"))]
    lines = ["| " + " | ".join(["Method", *(f"{c} (95 %, trials)" if f"{c} 95 %" in rows[0] else c
                                          for c in cols)]) + " |", "| --- |" + " ---: |" * len(cols)]

    def cell(r: dict, c: str) -> str:
        if f"{c} 95 %" not in r or r[c] is None:
            return _f(r[c], 2)
        return f"{_f(r[c], 3)} ({_interval(r[f'{c} 95 %'])}, {r[f'{c} trials']})"

    for r in rows:
        lines.append(f"| {r['method']} | " + " | ".join(cell(r, c) for c in cols) + " |")
    return "\n".join(lines)


def rows_csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    flat = [{k: (" / ".join(_f(x) for x in v) if isinstance(v, tuple) else v) for k, v in r.items()} for r in rows]
    w = csv.DictWriter(buf, fieldnames=list(flat[0]))
    w.writeheader()
    w.writerows(flat)
    return buf.getvalue()


def left_right(info: dict, method: str) -> dict:
    """``method``'s aggregate over its pooled Left and Right trials of one evaluation (Table III's rows)."""
    return aggregate([r for r in info["per_episode"] if r["method"] == method and r["group"] in ("left", "right")])


def write_tables(info: dict, out: str | Path) -> str:
    """Table II (PGT-NAV per task) and Table III (every method, pooled left/right) as Markdown and CSV
    under OUT; returns the Markdown of the tables there is data for."""
    out = Path(out)
    text, files = [], {}
    agg = info["aggregated"]
    for method in ("pgt-nav", *(v for v in VARIANTS if VARIANTS[v].base == "pgt-nav")):
        if method in agg and any(g not in ("average", TEST_UNSEEN) for g in agg[method]):
            md, suffix = table2_markdown(agg[method]), table2_suffix(method)
            files |= {f"table2{suffix}.md": md + "\n", f"table2{suffix}.csv": rows_csv(table2_rows(agg[method]))}
            label = VARIANTS[method].label if method in VARIANTS else "PGT-NAV"
            text.append(f"Table II: closed-loop performance ({label})\n\n" + md)
    if len(agg) > 1 and any(g not in ("average", TEST_UNSEEN) for a in agg.values() for g in a):
        md = task_sr_markdown(agg)
        files |= {"task_sr.md": md + "\n", "task_sr.csv": rows_csv(task_sr_rows(agg))}
        text.append("SR per task, every method (floors and ceiling included)\n\n" + md)
    pooled = {m: left_right(info, m) for m in agg}
    pooled = {m: a for m, a in pooled.items() if a["trials"]}
    if len(pooled) > 1:
        md = table3_markdown(pooled)
        files |= {"table3.md": md + "\n", "table3.csv": rows_csv(table3_rows(pooled))}
        text.append("Table III: closed-loop comparison and ablation on left/right bridge-opening tasks\n\n" + md)
    with exclusive_folder(out, "eval closed-loop"):  # the ledger has one writer
        owned = OwnedOutputs(out, "eval closed-loop")
        owned.check(files)  # all, before any is written
        for name, content in files.items():
            owned.write_text(name, content)
    return "\n\n".join(text)
