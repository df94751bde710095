"""Where the phase manager and the oracle disagree: a confusion table and per-transition lags.

Both come from the per-frame phase indices of one route (the oracle's ``true`` and the manager's
``predicted``, frames of ≈1 m). A transition's lag is the frame at which the manager leaves phase i
minus the frame at which the oracle does (negative: early); it is only defined when the manager's plan
has the oracle plan's shape. ``rivervln eval language --diagnostics`` prints both.
"""

from __future__ import annotations

from collections import Counter, defaultdict

import numpy as np

from rivervln.tasks.plan import PHASES, PhasePlan


class PhaseDiagnostics:
    """Accumulates the confusion (true phase → manager's phase, frames) and the lags per transition,
    keyed ``"search -> approach / bridge"`` (the phase left, the phase entered, the step's target)."""

    def __init__(self) -> None:
        self.confusion: Counter = Counter()
        self.lags: dict[str, list[int]] = defaultdict(list)

    def add_route(self, truth: PhasePlan, plan: PhasePlan, true_idx: list[int], predicted_idx: list[int]) -> None:
        for t, p in zip(true_idx, predicted_idx, strict=True):
            self.confusion[(truth.phases[t].phase, plan.phases[p].phase)] += 1
        if len(plan.phases) != len(truth.phases):
            return
        n = len(true_idx)
        for i in range(len(truth.phases) - 1):
            k_true = next((k for k in range(n) if true_idx[k] > i), None)
            if k_true is None:
                continue  # the route ends before the oracle leaves phase i
            k_pred = next((k for k in range(n) if predicted_idx[k] > i), n)  # never: counted at the route's end
            step, nxt = truth.phases[i], truth.phases[i + 1]
            self.lags[f"{step.phase} -> {nxt.phase} / {step.target or '-'}"].append(k_pred - k_true)

    def to_dict(self) -> dict:
        return {"confusion": {f"{t} -> {p}": n for (t, p), n in sorted(self.confusion.items())},
                "transition_lag": {k: list(v) for k, v in sorted(self.lags.items())}}


def confusion_markdown(d: dict) -> str:
    """Rows: the oracle's phase; columns: the manager's; cells: frames (by phase name: a frame in the
    right phase of the wrong stage is on the diagonal; P-Acc counts it wrong)."""
    pairs = {tuple(k.split(" -> ")): n for k, n in d["confusion"].items()}
    phases = [p for p in PHASES if any(p in k for k in pairs)]
    lines = ["| true \\ manager | " + " | ".join(phases) + " |", "| --- | " + " | ".join("---:" for _ in phases) + " |"]
    for t in phases:
        if any(k[0] == t for k in pairs):
            lines.append(f"| {t} | " + " | ".join(str(pairs.get((t, p), 0)) for p in phases) + " |")
    return "\n".join(lines)


def lag_markdown(d: dict) -> str:
    """Per transition: count, median and 10th/90th percentile lag (frames), and the sum of absolute lags,
    largest first."""
    rows = sorted(d["transition_lag"].items(), key=lambda kv: -sum(map(abs, kv[1])))
    lines = ["| transition / target | n | median lag | p10 … p90 | sum of abs. lag |",
             "| --- | ---: | ---: | --- | ---: |"]
    for key, lags in rows:
        v = np.asarray(lags, float)
        lines.append(f"| {key} | {len(v)} | {np.median(v):+.1f} | {np.percentile(v, 10):+.1f} … "
                     f"{np.percentile(v, 90):+.1f} | {int(np.abs(v).sum())} |")
    return "\n".join(lines)
