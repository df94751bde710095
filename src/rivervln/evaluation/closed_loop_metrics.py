"""Closed-loop metrics over many episodes: means of the per-episode metrics of
:mod:`rivervln.closed_loop.metrics` (definitions there), G-Acc and P-Acc pooled over observations,
PLR over successful trials; :func:`run_aggregates` makes ``eval_info.json``'s ``aggregated`` and
``pc_success`` of its rows (what ``eval closed-loop`` writes and ``rivervln report`` checks)."""

from __future__ import annotations

import numpy as np

from rivervln.closed_loop.metrics import episode_metrics
from rivervln.tasks.splits import TEST_UNSEEN

__all__ = ["aggregate", "episode_metrics", "mean_of_aggregates", "run_aggregates"]


def aggregate(rows: list[dict]) -> dict:
    """Means over episodes; G-Acc and P-Acc pooled over observations; PLR over successes."""
    if not rows:
        return {"trials": 0}
    ok = [r for r in rows if r["success"]]
    p_total, g_total = sum(r["p_total"] for r in rows), sum(r["g_total"] for r in rows)
    return {
        "trials": len(rows),
        "successes": int(sum(bool(r["success"]) for r in rows)),
        "sr": float(np.mean([r["success"] for r in rows])),
        "scr": float(np.mean([r["scr"] for r in rows])),
        "plr": float(np.mean([r["plr"] for r in ok])) if ok else None,
        "plr_all": float(np.mean([r["plr"] for r in rows])),
        "coll": float(np.mean([r["collision"] for r in rows])),
        "wpr": float(np.mean([r["wrong_passage"] for r in rows])),
        "g_acc": sum(r["g_correct"] for r in rows) / g_total if g_total else None,
        "p_acc": sum(r["p_correct"] for r in rows) / p_total if p_total else None,
        "branch": (sum(r.get("turn_done", 0) for r in rows) / turns) if (turns := sum(r.get("turn_total", 0)
                                                                                       for r in rows)) else None,
        "forks": sum(r.get("turn_total", 0) for r in rows),
        "spl": float(np.mean([r["spl"] for r in rows])),
        "ndtw": float(np.mean([r["ndtw"] for r in rows])),
    }


def mean_of_aggregates(aggs: list[dict]) -> dict:
    """The mean of groups' aggregates (a task average): trials and successes summed, each metric the mean
    over the groups that have it."""
    keys = ("sr", "scr", "plr", "coll", "wpr", "g_acc", "p_acc", "branch", "spl", "ndtw")
    out = {"trials": sum(a.get("trials", 0) for a in aggs), "successes": sum(a.get("successes", 0) for a in aggs)}
    for k in keys:
        vals = [a[k] for a in aggs if a.get(k) is not None]
        out[k] = sum(vals) / len(vals) if vals else None
    return out


def run_aggregates(rows: list[dict], methods, groups) -> dict:
    """``eval_info.json``'s ``aggregated`` (method -> group -> :func:`aggregate`, and each method's
    ``average`` over its tasks, Test-Unseen apart) and ``pc_success`` (method -> % of its rows that
    succeeded) of an evaluation's ``per_episode`` ``rows``."""
    results = {m: {g: aggregate([r for r in rows if r["method"] == m and r["group"] == g]) for g in groups}
               for m in methods}
    for m in methods:
        results[m]["average"] = mean_of_aggregates([results[m][g] for g in groups if g != TEST_UNSEEN])
    return {"aggregated": results,
            "pc_success": {m: 100.0 * sum(r["success"] for r in rows if r["method"] == m)
                           / max(sum(r["method"] == m for r in rows), 1) for m in methods}}
