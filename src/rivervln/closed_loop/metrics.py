"""Per-episode closed-loop metrics from episode records (paper §IV-C), plus VLN-CE's SPL and nDTW.

- SR: every instruction-critical stage done, the terminal condition met, no contact.
- SCR: the fraction of semantic stages completed (the sub-goals and the terminal stop).
- PLR: L_exec / L_ref, averaged over successful trials (the paper's Table III leaves it blank where
  no trial succeeds).
- Coll: any contact with a bank or an obstacle (leaving the water included).
- WPR: entered a wrong bridge opening, outside a gate, or down the wrong branch (even if it came back).
- G-Acc: among observations where grounding returned a detection, the fraction that is the active
  stage's true object. P-Acc: the fraction of observations whose online phase is the oracle's, over
  the observations the agent reported a phase for (none for agents without one: P-Acc "–").
- Branch: among the episode's forks (turn stages), how many the track took down the instructed branch
  (``turn_done`` of ``turn_total``); the blind floors should stay near half.
- SPL (Anderson et al. 2018): success x L_ref / max(L_exec, L_ref).
- nDTW (Ilharco et al. 2019, as VLN-CE): exp(-DTW(executed, reference) / (|reference| x d_th)) with
  d_th = 3 m and both paths resampled at 1 m.
"""

from __future__ import annotations

import math

import numpy as np

from rivervln.closed_loop.record import CONTACT, EpisodeEnd, EpisodeRecord, ObservationEntry

NDTW_THRESHOLD = 3.0  # m, VLN-CE's success distance


class ObservationCounts:
    """P-Acc's and G-Acc's counts over an episode's observations, added one report at a time.

    ``same_shape``: the agent's plan has as many phases as the true one, so phases are compared by
    index (a plan of another shape is compared by name)."""

    def __init__(self, same_shape: bool):
        self.same_shape = same_shape
        self.p_correct = self.p_total = self.g_correct = self.g_total = 0

    @classmethod
    def of(cls, record: EpisodeRecord) -> ObservationCounts:
        counts = cls(record.plan is not None and len(record.plan.phases) == len(record.true_plan.phases))
        for o in record.observations:
            counts.add(o)
        return counts

    def add(self, o: ObservationEntry) -> None:
        if o.phase is not None:  # agents without a phase report none
            self.p_total += 1
            self.p_correct += (o.phase_index == o.true_phase_index) if self.same_shape else (o.phase == o.true_phase)
        if o.grounded_box is not None:  # a false positive counts as wrong
            self.g_total += 1
            self.g_correct += o.grounding_correct


def episode_metrics(record: EpisodeRecord | dict) -> dict:
    """The metrics of one episode record (an :class:`EpisodeRecord` or its JSON)."""
    if isinstance(record, dict):
        record = EpisodeRecord.from_dict(record)
    return score(record.outcome, ObservationCounts.of(record), record.reference_length, record.executed_length,
                 ndtw(record.trajectory[:, :2], record.reference_path))


def score(end: EpisodeEnd, counts: ObservationCounts, reference_length: float, executed_length: float,
          ndtw_value: float) -> dict:
    """The metrics from their parts (the episode's end, its observation counts, the path lengths in m
    and the nDTW), so a running episode is scored without writing its record."""
    stages = end.stages
    done = sum(st.status == "done" for st in stages)
    collided = end.reason in CONTACT
    terminal = bool(end.terminal_satisfied) and not collided
    success = (not collided) and done == len(stages) and terminal
    ref, executed = float(reference_length), float(executed_length)
    turns = [st for st in stages if st.kind == "turn"]
    return {
        "success": bool(success), "scr": (done + terminal) / (len(stages) + 1),
        "plr": executed / max(ref, 1e-9), "collision": bool(collided),
        "wrong_passage": any(st.status == "wrong" or st.wrong_entered for st in stages),
        "p_correct": int(counts.p_correct), "p_total": counts.p_total,
        "g_correct": int(counts.g_correct), "g_total": counts.g_total,
        "turn_done": sum(st.status == "done" for st in turns), "turn_total": len(turns),
        "spl": float(success) * ref / max(executed, ref, 1e-9),
        "ndtw": ndtw_value,
    }


def resample(path: np.ndarray, spacing: float = 1.0) -> np.ndarray:
    p = np.asarray(path, float)[:, :2]
    seg = np.hypot(*np.diff(p, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] < 1e-9:
        return p[:1]
    marks = np.append(np.arange(0.0, s[-1], spacing), s[-1])
    return np.stack([np.interp(marks, s, p[:, 0]), np.interp(marks, s, p[:, 1])], -1)


def dtw(a: np.ndarray, b: np.ndarray) -> float:
    """Dynamic time warping distance (sum of matched Euclidean distances)."""
    acc = np.full((len(a) + 1, len(b) + 1), math.inf)
    acc[0, 0] = 0.0
    _dtw_rows(acc, a, b)
    return float(acc[-1, -1])


def _dtw_rows(acc: np.ndarray, a: np.ndarray, b: np.ndarray) -> None:
    """Fill rows 1.. of ``acc`` (len(a) + 1, len(b) + 1), row 0 given, with DTW's accumulated costs."""
    cost = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=-1)
    for i in range(1, len(a) + 1):
        row, prev = acc[i], acc[i - 1]
        diag_up = np.minimum(prev[:-1], prev[1:]) + cost[i - 1]  # from (i-1, j-1) or (i-1, j)
        for j in range(1, len(b) + 1):  # the left neighbour makes the row sequential
            row[j] = min(diag_up[j - 1], row[j - 1] + cost[i - 1, j - 1])


def ndtw(executed: np.ndarray, reference: np.ndarray, threshold: float = NDTW_THRESHOLD) -> float:
    ref = resample(reference)
    return math.exp(-dtw(resample(executed), ref) / (len(ref) * threshold))


class RunningNDTW:
    """nDTW of a growing executed path against a fixed reference, equal to :func:`ndtw` at every call.

    The executed path is resampled at 1 m from its start, so every sample but the path's end point
    stays put as the path grows: their DTW rows are kept, and a call computes only the rows of new
    samples and of the provisional end point."""

    def __init__(self, reference: np.ndarray, threshold: float = NDTW_THRESHOLD):
        self.ref = resample(reference)
        self.threshold = threshold
        self.kept = 0  # settled executed samples whose DTW row is in self.row
        self.row = np.full(len(self.ref) + 1, math.inf)
        self.row[0] = 0.0

    def update(self, executed: np.ndarray) -> float:
        a = resample(executed)
        settled = len(a) - 1 if len(a) > 1 else 0  # the last sample is the path's end point, still moving
        if settled > self.kept:
            acc = np.full((settled - self.kept + 1, len(self.row)), math.inf)
            acc[0] = self.row
            _dtw_rows(acc, a[self.kept:settled], self.ref)
            self.row, self.kept = acc[-1].copy(), settled
        acc = np.full((len(a) - self.kept + 1, len(self.row)), math.inf)
        acc[0] = self.row
        _dtw_rows(acc, a[self.kept:], self.ref)
        return math.exp(-float(acc[-1, -1]) / (len(self.ref) * self.threshold))
