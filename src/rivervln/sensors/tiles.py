"""Static geometry sorted into ground tiles, and per-frame culling of the tiles outside the view.

Mesa's llvmpipe transforms and clips vertices on one thread, so a frame's cost is dominated by the
triangles submitted. The static buffer is sorted by tile once per world; each frame a vectorised test
of the tiles' bounding circles against the camera's horizontal view wedge picks the visible ones,
and one indirect multi-draw call renders them.
"""

from __future__ import annotations

import math

import numpy as np

TILE_SIZE = 32.0  # m


def tile_order(centroids_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sort primitives by tile. Returns (order (P,), tile key per sorted primitive (P,))."""
    key = (np.floor(centroids_xy[:, 0] / TILE_SIZE).astype(np.int64) * 100_003
           + np.floor(centroids_xy[:, 1] / TILE_SIZE).astype(np.int64))
    order = np.argsort(key, kind="stable")
    return order, key[order]


def in_view(centres: np.ndarray, radii: np.ndarray, cam_xy: np.ndarray, yaw: float, half_fov: float) -> np.ndarray:
    """Which circles (centres (N, 2), radii (N,), m) meet the camera's horizontal view wedge
    (apex ``cam_xy``, axis ``yaw``, half-angle ``half_fov``, rad); conservative."""
    d = centres - cam_xy
    dist = np.hypot(d[:, 0], d[:, 1])
    ang = np.abs((np.arctan2(d[:, 1], d[:, 0]) - yaw + math.pi) % (2 * math.pi) - math.pi)
    widen = np.arcsin(np.clip(radii / np.maximum(dist, 1e-9), 0.0, 1.0))
    return (dist <= radii + 1.0) | (ang <= half_fov + widen)


class TileSet:
    """Contiguous primitive ranges per tile and each tile's bounding circle (world frame, m)."""

    def __init__(self, sorted_keys: np.ndarray, primitive_xy_min: np.ndarray, primitive_xy_max: np.ndarray):
        starts = np.concatenate([[0], np.nonzero(np.diff(sorted_keys))[0] + 1]).astype(np.int64)
        ends = np.concatenate([starts[1:], [len(sorted_keys)]]) if len(starts) else np.zeros(0, int)
        self.first = starts.astype(np.int64)
        self.count = (ends - starts).astype(np.int64)
        lo = np.array([primitive_xy_min[s:e].min(0) for s, e in zip(starts, ends, strict=True)]).reshape(-1, 2)
        hi = np.array([primitive_xy_max[s:e].max(0) for s, e in zip(starts, ends, strict=True)]).reshape(-1, 2)
        self.centre = (lo + hi) / 2
        self.radius = np.linalg.norm(hi - lo, axis=1) / 2

    def __len__(self) -> int:
        return len(self.first)

    def visible(self, cam_xy: np.ndarray, yaw: float, half_fov: float) -> np.ndarray:
        """Boolean mask of the tiles whose bounding circle meets the horizontal view wedge."""
        return in_view(self.centre, self.radius, cam_xy, yaw, half_fov)

    def commands(self, mask: np.ndarray, per_primitive: int) -> np.ndarray:
        """Indirect draw commands (uint32) for the visible tiles, one per run of consecutive ones."""
        # consecutive visible tiles are contiguous in the buffer: one command per run of them
        edges = np.diff(np.concatenate([[False], mask, [False]]).astype(np.int8))
        run_start, run_end = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        first = self.first[run_start] * per_primitive
        count = (self.first[run_end - 1] + self.count[run_end - 1] - self.first[run_start]) * per_primitive
        n = len(first)
        # moderngl reads 5-integer commands with a 20-byte stride for both kinds of draw:
        # indexed (count, instanceCount, firstIndex, baseVertex, baseInstance),
        # arrays (count, instanceCount, first, baseInstance, unused).
        zeros = np.zeros(n, np.int64)
        return np.stack([count, np.ones(n, np.int64), first, zeros, zeros], 1).astype(np.uint32)
