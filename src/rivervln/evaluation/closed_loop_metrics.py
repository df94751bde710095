"""Closed-loop metrics over many episodes: means of the per-episode metrics of
:mod:`rivervln.closed_loop.metrics` (definitions there), G-Acc and P-Acc pooled over observations,
PLR over successful trials."""

from __future__ import annotations

import numpy as np

from rivervln.closed_loop.metrics import episode_metrics

__all__ = ["aggregate", "episode_metrics"]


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
