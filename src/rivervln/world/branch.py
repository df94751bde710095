"""A channel branch: a centerline with a width profile and (s, d) channel coordinates.

``s`` is the along-track distance (m) from the branch start, increasing downstream; ``d`` is the
lateral offset (m), positive to the left of the downstream direction (REP-103 style).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import shapely

from rivervln.geometry import polyline_headings


@dataclass(frozen=True, eq=False)
class BlockRecord:
    """One generator block laid along a branch: its type, parameters and [s_start, s_end] (m)."""

    type: str
    s_start: float
    s_end: float
    params: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"type": self.type, "s_start": self.s_start, "s_end": self.s_end, "params": dict(self.params)}


@dataclass(frozen=True, eq=False)
class Branch:
    """A branch of the river network.

    Attributes:
        id: branch id, unique in the world.
        parent: id of the branch this one forks from, or None for the trunk.
        side: "left" / "right" for the two children of a fork (as seen going downstream), else None.
        points: (N, 2) world-frame centerline points (m), about 1 m apart, downstream order.
        widths: (N,) channel width (m) at each point.
        blocks: the generator blocks, in order along the branch.
    """

    id: int
    parent: int | None
    side: str | None
    points: np.ndarray
    widths: np.ndarray
    blocks: tuple[BlockRecord, ...] = ()

    def __post_init__(self) -> None:
        pts = np.asarray(self.points, dtype=float)
        w = np.asarray(self.widths, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2 or w.shape != (len(pts),):
            raise ValueError(f"branch {self.id}: need (N>=2, 2) points and (N,) widths")
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "widths", w)

    @cached_property
    def s(self) -> np.ndarray:
        """Along-track distance (m) of each centerline point."""
        return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(self.points, axis=0).T))])

    @property
    def length(self) -> float:
        return float(self.s[-1])

    @cached_property
    def headings(self) -> np.ndarray:
        """Downstream heading (rad, world frame) at each point."""
        return polyline_headings(self.points)

    @cached_property
    def unwrapped_headings(self) -> np.ndarray:
        """Headings without 2π jumps, for interpolation along s."""
        return np.unwrap(self.headings)

    @cached_property
    def normals(self) -> np.ndarray:
        """Unit left normals (world frame) at each point."""
        h = self.headings
        return np.stack([-np.sin(h), np.cos(h)], -1)

    def width_at(self, s) -> np.ndarray | float:
        return np.interp(s, self.s, self.widths)

    def pose_at(self, s: float) -> np.ndarray:
        """Centerline pose ``[x, y, heading]`` (world frame) at along-track distance ``s`` (m)."""
        x = np.interp(s, self.s, self.points[:, 0])
        y = np.interp(s, self.s, self.points[:, 1])
        return np.array([x, y, float(np.interp(s, self.s, self.unwrapped_headings))])

    def point_at(self, s, d) -> np.ndarray:
        """World point(s) at channel coordinates (s, d); arrays broadcast."""
        s = np.asarray(s, dtype=float)
        d = np.asarray(d, dtype=float)
        x = np.interp(s, self.s, self.points[:, 0])
        y = np.interp(s, self.s, self.points[:, 1])
        h = np.interp(s, self.s, self.unwrapped_headings)
        return np.stack([x - np.sin(h) * d, y + np.cos(h) * d], -1)

    def project(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Channel coordinates (s, d) of world points ``(..., 2)``: the nearest centerline point."""
        pts = np.asarray(points, dtype=float)
        flat = pts.reshape(-1, 2)
        a, ab, len2 = self._segments
        s_out = np.empty(len(flat))
        d_out = np.empty(len(flat))
        for start in range(0, len(flat), 256):
            p = flat[start:start + 256, None, :]
            t = np.clip(np.sum((p - a) * ab, -1) / len2, 0.0, 1.0)
            foot = a + t[..., None] * ab
            dist2 = np.sum((p - foot) ** 2, -1)
            k = np.argmin(dist2, 1)
            rows = np.arange(len(k))
            seg_len = np.sqrt(len2[k])
            s_out[start:start + 256] = self.s[k] + t[rows, k] * seg_len
            rel = p[:, 0, :] - foot[rows, k]
            cross = ab[k, 0] * rel[:, 1] - ab[k, 1] * rel[:, 0]
            d_out[start:start + 256] = np.sign(cross) * np.sqrt(dist2[rows, k])
        return s_out.reshape(pts.shape[:-1]), d_out.reshape(pts.shape[:-1])

    @cached_property
    def _segments(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The centerline's segments, made once: starts (N-1, 2), vectors (N-1, 2), squared lengths (N-1,)."""
        a, ab = self.points[:-1], np.diff(self.points, axis=0)
        return a, ab, np.maximum(np.sum(ab * ab, 1), 1e-12)

    def edges(self) -> tuple[np.ndarray, np.ndarray]:
        """Left and right bank lines (N, 2), downstream order."""
        half = (self.widths / 2.0)[:, None]
        return self.points + self.normals * half, self.points - self.normals * half

    @cached_property
    def water(self) -> shapely.Polygon:
        """The branch's water polygon (m, world frame)."""
        poly = strip_polygon(self.points, self.widths)
        return poly if poly.is_valid else shapely.make_valid(poly).buffer(0)

    def to_dict(self) -> dict:
        return {
            "id": self.id,
            "parent": self.parent,
            "side": self.side,
            "points": self.points.tolist(),
            "widths": self.widths.tolist(),
            "blocks": [b.to_dict() for b in self.blocks],
        }

    @classmethod
    def from_dict(cls, data: dict) -> Branch:
        blocks = tuple(
            BlockRecord(b["type"], float(b["s_start"]), float(b["s_end"]), dict(b.get("params", {})))
            for b in data.get("blocks", [])
        )
        return cls(int(data["id"]), data["parent"], data["side"], np.asarray(data["points"], float),
                   np.asarray(data["widths"], float), blocks)


def strip_polygon(points: np.ndarray, widths: np.ndarray) -> shapely.Polygon:
    """The polygon swept by a centerline (N, 2) with widths (N,) (m); may be invalid if it folds."""
    half = (np.asarray(widths, float) / 2.0)[:, None]
    h = polyline_headings(points)
    n = np.stack([-np.sin(h), np.cos(h)], -1) * half
    return shapely.Polygon(np.concatenate([points + n, (points - n)[::-1]]))


JUNCTION_SMOOTHING = 2.0  # m, closing radius that fills the notches where branches meet


def union_water(branches) -> shapely.Geometry:
    """The water of several branches as one geometry, with junction notches closed."""
    merged = shapely.union_all([b.water for b in branches])
    return merged.buffer(JUNCTION_SMOOTHING, quad_segs=4, join_style="mitre").buffer(
        -JUNCTION_SMOOTHING, quad_segs=4, join_style="mitre")
