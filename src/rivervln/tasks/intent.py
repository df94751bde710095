"""The clean expert's intent from any state: what the expert would do from here.

:class:`ReferenceIntent` answers "where should the vessel go next" for a pose that may be off the
expert's reference path (a disturbed state, DART: Laskey et al. 2017; or a learner's state, DAgger:
Ross et al. 2011): six waypoints ``spacing`` m apart along the reference, ahead of the pose's
projection, with the pose's lateral offset decaying to zero at ``REJOIN_SLOPE`` m of sideways motion
per metre forward, so the intent rejoins the reference (and with it the instructed opening, gate or
branch) and ends where the reference ends (the route's stop); past that end the intent is to stay
where the vessel is. The waypoints come back as body-frame
SE(2) increments from the pose (x forward, y left, yaw counter-clockwise; m, rad), the policies'
output form. Positions are world frame (m).
"""

from __future__ import annotations

import numpy as np

from rivervln.geometry import increments_from_waypoints, wrap_angle

REJOIN_SLOPE = 0.25  # m of lateral correction per m of travel (about 14 degrees)
BACK_WINDOW = 3.0  # m the progress may slide back along the reference between two calls
AHEAD_WINDOW = 8.0  # m the progress may advance between two calls (a decision is <= 3 m of travel)
HISTORY = 20  # observations a sample and a policy read, oldest first (H, paper §III-C; one per metre)
HORIZON = 6  # waypoints of an intent: the body-frame SE(2) increments a sample's targets and a policy's output hold


class ReferenceIntent:
    """The expert's corrective intent along one reference path ``(N, 2)`` (world frame, m)."""

    def __init__(self, reference_xy, horizon: int = HORIZON, spacing: float = 1.0):
        ref = np.asarray(reference_xy, float)
        if ref.ndim != 2 or ref.shape[1] < 2 or not np.isfinite(ref[:, :2]).all():
            raise ValueError("the reference path must be (N, 2) finite world points")
        ref = ref[:, :2]
        keep = np.concatenate([[True], np.hypot(*np.diff(ref, axis=0).T) > 1e-9])
        self.ref = ref[keep]
        if len(self.ref) < 2:
            raise ValueError("the reference path needs at least two distinct points")
        self.s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(self.ref, axis=0).T))])
        self.horizon, self.spacing = int(horizon), float(spacing)

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def project(self, xy, s_hint: float | None = None) -> tuple[float, float]:
        """(along-reference s, signed lateral offset d, + left) of a world point; with ``s_hint`` only
        the part of the reference from ``s_hint - BACK_WINDOW`` to ``s_hint + AHEAD_WINDOW`` is searched,
        so a reference that doubles back past itself is never confused."""
        p = np.asarray(xy, float)[:2]
        if not np.isfinite(p).all():
            raise ValueError(f"cannot project a non-finite position {p.tolist()}")
        a, b = self.ref[:-1], self.ref[1:]
        ab = b - a
        t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
        foot = a + t[:, None] * ab
        dist = np.hypot(*(p - foot).T)
        s_foot = self.s[:-1] + t * np.diff(self.s)
        if s_hint is not None and np.isfinite(s_hint):
            near = (s_foot >= s_hint - BACK_WINDOW) & (s_foot <= s_hint + AHEAD_WINDOW)
            if near.any():  # else the vessel is nowhere near its last progress: search the whole reference
                dist = np.where(near, dist, np.inf)
        k = int(np.argmin(dist))
        rel = p - foot[k]
        # the perpendicular part only: past either end of the reference the rest lies along it
        return float(s_foot[k]), float((ab[k, 0] * rel[1] - ab[k, 1] * rel[0]) / np.hypot(*ab[k]))

    def point_at(self, s) -> np.ndarray:
        s = np.clip(np.asarray(s, float), 0.0, self.length)
        return np.stack([np.interp(s, self.s, self.ref[:, 0]), np.interp(s, self.s, self.ref[:, 1])], -1)

    def normal_at(self, s) -> np.ndarray:
        """Unit left normals (…, 2) of the reference at along-reference ``s``."""
        s = np.asarray(s, float)
        ahead = self.point_at(s + 0.5) - self.point_at(s - 0.5)
        norm = np.maximum(np.linalg.norm(ahead, axis=-1, keepdims=True), 1e-9)
        tangent = ahead / norm
        return np.stack([-tangent[..., 1], tangent[..., 0]], -1)

    def waypoints(self, pose_world, s_hint: float | None = None, drift: float = 0.0) -> tuple[np.ndarray, float]:
        """(horizon, 3) world-frame waypoints (x, y, heading) of the intent, and the pose's progress s.
        A waypoint's heading is the course towards it less ``drift`` (rad, the vessel's current angle
        between course and heading, ``atan2(v, u)``): a vessel crabbing in a current keeps its crab."""
        pose = np.asarray(pose_world, float)
        s, d = self.project(pose[:2], s_hint)
        if s >= self.length - 1e-6:  # past the end (an overshoot): stop here rather than turn back
            return np.tile(pose, (self.horizon, 1)), s
        k = np.arange(1, self.horizon + 1) * self.spacing
        marks = s + k
        decay = np.clip(1.0 - k * REJOIN_SLOPE / max(abs(d), 1e-9), 0.0, 1.0)
        pts = self.point_at(marks) + (d * decay)[:, None] * self.normal_at(np.minimum(marks, self.length))
        steps = np.diff(np.vstack([pose[:2], pts]), axis=0)
        heads = np.arctan2(steps[:, 1], steps[:, 0])
        still = np.linalg.norm(steps, axis=1) < 1e-6  # past the end of the reference: hold the heading
        heads = heads - drift
        for i in np.flatnonzero(still):
            heads[i] = heads[i - 1] if i else pose[2]
        return np.column_stack([pts, wrap_angle(heads)]), s

    def increments(self, pose_world, s_hint: float | None = None, drift: float = 0.0) -> tuple[np.ndarray, float]:
        """(horizon, 3) body-frame increments (dx m, dy m, dyaw rad) from ``pose_world``, and its progress s."""
        wp, s = self.waypoints(pose_world, s_hint, drift)
        return increments_from_waypoints(wp, np.asarray(pose_world, float)), s
