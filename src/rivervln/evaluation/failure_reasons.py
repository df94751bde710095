"""Why a closed-loop episode failed, one reason per failed episode, from its record alone.

The first that holds, in this order:

- **unreadable**: the rule decomposer could not read the instruction (``Outcome.UNREADABLE``; the episode
  ends before the start);
- **collision**: the episode ended on contact, the hull against an obstacle or a bank, or out of the water
  (the record's ``contact``: ``Outcome.COLLISION`` or ``Outcome.LEFT_WATER``, the metrics' Coll);
- **wrong passage**: a stage was passed the wrong way, through another bridge opening, outside a gate or
  down the other branch at a fork, even if the track came back (the metrics' WPR);
- **stopped short** / **overshot**: otherwise (no contact, no wrong passage, but a stage still pending or
  the terminal condition unmet: not at rest in the zone when the episode ended, at rest or at the time
  limit). The last position of the track is projected onto the expert's reference path, which ends where
  the expert stopped: before that end (metres of the reference left) it *stopped short*, past it (along the
  reference's last heading) it *overshot*. :func:`stop_offset` is that signed distance.
"""

from __future__ import annotations

import numpy as np

from rivervln.closed_loop.record import EpisodeRecord, Outcome

STOPPED_SHORT, OVERSHOT, COLLISION, WRONG_PASSAGE, UNREADABLE = (
    "stopped short", "overshot", "collision", "wrong passage", "unreadable")
FAILURE_REASONS = (STOPPED_SHORT, OVERSHOT, COLLISION, WRONG_PASSAGE, UNREADABLE)  # the report's columns
RULES = {  # the report's legend: each reason's rule, in the order they are tried
    UNREADABLE: "the rule decomposer could not read the instruction (the episode ends before the start)",
    COLLISION: "the episode ended on contact: the hull touched an obstacle or a bank, or left the water",
    WRONG_PASSAGE: "a stage was passed the wrong way: another bridge opening, outside a gate, or down the other "
                   "branch at a fork, even if the track came back (WPR)",
    STOPPED_SHORT: "any other failure (a stage still pending, or not at rest in the terminal zone at the end) "
                   "whose last position, projected onto the expert's reference path, lies before the path's end, "
                   "the expert's stop point (running out of time on the way counts here)",
    OVERSHOT: "any other failure whose last position lies past the reference path's end, along its last heading",
}


def stop_offset(record: EpisodeRecord) -> float:
    """Metres from the expert's stop point (the reference path's end) to the episode's last position, along
    the reference: negative before it (that much of the reference left), positive past it."""
    return signed_offset(np.asarray(record.reference_path, float), np.asarray(record.trajectory[-1, :2], float))


def signed_offset(path: np.ndarray, xy: np.ndarray) -> float:
    """``xy``'s arc length along the polyline ``path`` (N, 2) minus the path's length, from the nearest point
    of the path; where that is the path's end, the distance past it along the last segment's heading."""
    a, b = path[:-1], path[1:]
    seg = b - a
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    keep = lengths > 1e-9
    if not keep.any():
        return 0.0
    a, seg, lengths = a[keep], seg[keep], lengths[keep]
    t = np.clip(np.einsum("ij,ij->i", xy - a, seg) / lengths**2, 0.0, 1.0)
    nearest = a + t[:, None] * seg
    i = int(np.argmin(np.hypot(*(xy - nearest).T)))
    total = float(lengths.sum())
    along = float(lengths[:i].sum() + t[i] * lengths[i])
    if i == len(lengths) - 1 and t[i] >= 1.0:  # at the end: how far past it
        return float(np.dot(xy - (a[i] + seg[i]), seg[i] / lengths[i]))
    return along - total


def failure_reason(record: EpisodeRecord, success: bool) -> str | None:
    """The episode's failure reason (one of :data:`FAILURE_REASONS`, by the rules above); None for a success."""
    if success:
        return None
    if record.outcome.reason == Outcome.UNREADABLE:
        return UNREADABLE
    if record.contact:
        return COLLISION
    if any(st.status == "wrong" or st.wrong_entered for st in record.outcome.stages):
        return WRONG_PASSAGE
    return OVERSHOT if stop_offset(record) > 0 else STOPPED_SHORT
