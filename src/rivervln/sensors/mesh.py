"""A flat-shaded triangle-mesh builder with low-poly primitives (world frame, z up, metres).

Every vertex carries position, normal, linear RGB colour, a material code and an object id, so a
whole world goes to the GPU as one static vertex buffer and one draw call.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from rivervln.geometry import body_to_world_points

MATERIAL_LIT = 0.0  # diffuse + a little specular
MATERIAL_EMISSIVE = 1.0  # lights: not shaded, not fogged as much
MATERIAL_WATER = 2.0  # the water surface: procedural waves, Fresnel sky reflection
MATERIAL_GLASS = 3.0  # windows: dark, shiny

VERTEX_FLOATS = 10  # x y z, nx ny nz, r g b, material (the id goes in a separate int32 array)


class MeshBuilder:
    """Accumulates triangles; ``arrays()`` returns (float32 (N, 10), int32 (N,)) vertex data."""

    def __init__(self) -> None:
        self._f: list[np.ndarray] = []
        self._i: list[np.ndarray] = []
        self.object_id = 0
        self.material = MATERIAL_LIT

    @property
    def triangle_count(self) -> int:
        return sum(len(a) for a in self._f) // 3

    def triangles(self, tris: np.ndarray, color, material: float | None = None,
                  normals: np.ndarray | None = None) -> None:
        """Add triangles (T, 3, 3) with one colour; flat normals unless ``normals`` (T, 3, 3) given."""
        tris = np.asarray(tris, np.float64).reshape(-1, 3, 3)
        if len(tris) == 0:
            return
        if normals is None:
            n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
            n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
            normals = np.repeat(n[:, None, :], 3, axis=1)
        count = len(tris) * 3
        col = np.broadcast_to(np.asarray(color, np.float64).reshape(-1, 3), (count, 3)) \
            if np.asarray(color).size == 3 else np.asarray(color, np.float64).reshape(count, 3)
        mat = np.full((count, 1), self.material if material is None else material)
        self._f.append(np.concatenate([tris.reshape(count, 3), np.asarray(normals).reshape(count, 3), col, mat], 1))
        self._i.append(np.full(count, self.object_id, np.int32))

    def quads(self, quads: np.ndarray, color, material: float | None = None) -> None:
        """Add quads (Q, 4, 3) given counter-clockwise as seen from their front."""
        q = np.asarray(quads, np.float64).reshape(-1, 4, 3)
        tris = np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]], 0)
        self.triangles(tris, color, material)

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        if not self._f:
            return np.zeros((0, VERTEX_FLOATS), np.float32), np.zeros(0, np.int32)
        return np.concatenate(self._f).astype(np.float32), np.concatenate(self._i)

    def indexed_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Shared vertices (N, 10) float32 and ids (N,) int32, and triangles (M, 3) uint32.

        Normals are dropped (set to zero): the fragment shader takes flat face normals from screen-space
        derivatives, so faces can share vertices and the vertex stage runs ~3x fewer times.
        """
        floats, ids = self.arrays()
        if len(floats) == 0:
            return floats, ids, np.zeros((0, 3), np.uint32)
        floats[:, 3:6] = 0.0
        key = np.concatenate([floats, ids[:, None].view(np.float32)], 1)
        unique, inverse = np.unique(key, axis=0, return_inverse=True)
        verts = np.ascontiguousarray(unique[:, :VERTEX_FLOATS])
        vid = np.ascontiguousarray(unique[:, VERTEX_FLOATS]).view(np.int32)
        return verts, vid, inverse.reshape(-1, 3).astype(np.uint32)

    # --- primitives, placed by (x, y, yaw) with z the base height ---------------------------
    def box(self, pose, size, z0: float, color, material: float | None = None, top: bool = True,
            bottom: bool = False) -> None:
        """A box of size (length along yaw, width, height) whose base is at height z0."""
        lx, ly, lz = size[0] / 2.0, size[1] / 2.0, size[2]
        corners = np.array([[lx, ly], [-lx, ly], [-lx, -ly], [lx, -ly]])
        xy = _place(pose, corners)
        lo = np.c_[xy, np.full(4, z0)]
        hi = np.c_[xy, np.full(4, z0 + lz)]
        quads = [[lo[i], lo[(i + 1) % 4], hi[(i + 1) % 4], hi[i]] for i in range(4)]  # outward
        if top:
            quads.append([hi[0], hi[1], hi[2], hi[3]])
        if bottom:
            quads.append([lo[3], lo[2], lo[1], lo[0]])
        self.quads(np.array(quads), color, material)

    def cylinder(self, xy, radius: float, z0: float, height: float, color, segments: int = 10,
                 material: float | None = None, top_radius: float | None = None, cap: bool = True) -> None:
        """A (possibly tapered) vertical cylinder."""
        r1 = radius if top_radius is None else top_radius
        a = np.linspace(0.0, 2 * math.pi, segments + 1)
        ca, sa = np.cos(a), np.sin(a)
        lo = np.stack([xy[0] + radius * ca, xy[1] + radius * sa, np.full_like(a, z0)], -1)
        hi = np.stack([xy[0] + r1 * ca, xy[1] + r1 * sa, np.full_like(a, z0 + height)], -1)
        quads = np.stack([lo[:-1], lo[1:], hi[1:], hi[:-1]], 1)
        self.quads(quads, color, material)
        if cap and r1 > 0:
            centre = np.array([xy[0], xy[1], z0 + height])
            tris = np.stack([np.broadcast_to(centre, hi[:-1].shape), hi[:-1], hi[1:]], 1)
            self.triangles(tris, color, material)

    def cone(self, xy, radius: float, z0: float, height: float, color, segments: int = 10,
             material: float | None = None) -> None:
        a = np.linspace(0.0, 2 * math.pi, segments + 1)
        base = np.stack([xy[0] + radius * np.cos(a), xy[1] + radius * np.sin(a), np.full_like(a, z0)], -1)
        apex = np.array([xy[0], xy[1], z0 + height])
        tris = np.stack([base[:-1], base[1:], np.broadcast_to(apex, base[:-1].shape)], 1)
        self.triangles(tris, color, material)

    def blob(self, centre, radii, color, rng: np.random.Generator | None = None, material: float | None = None) -> None:
        """A low-poly ellipsoid (an octahedron subdivided once), optionally roughened."""
        verts, faces = _icosphere()
        r = np.asarray(radii, float)
        v = verts * r
        if rng is not None:
            v = v * rng.uniform(0.85, 1.12, size=(len(v), 1))
        self.triangles(v[faces] + np.asarray(centre, float), color, material)

    def prism_roof(self, pose, size, z0: float, color, material: float | None = None) -> None:
        """A gable roof over a footprint (length along yaw, width), ridge along the length."""
        lx, ly, h = size[0] / 2.0, size[1] / 2.0, size[2]
        pts = _place(pose, np.array([[lx, ly], [-lx, ly], [-lx, -ly], [lx, -ly], [lx, 0.0], [-lx, 0.0]]))
        p = np.c_[pts, [z0, z0, z0, z0, z0 + h, z0 + h]]
        tris = [[p[0], p[4], p[5]], [p[0], p[5], p[1]], [p[2], p[5], p[4]], [p[2], p[4], p[3]],
                [p[3], p[4], p[0]], [p[1], p[5], p[2]]]
        self.triangles(np.array(tris), color, material)


def _place(pose, local_xy: np.ndarray) -> np.ndarray:
    return body_to_world_points(np.asarray(pose, float), local_xy)


@functools.cache
def _icosphere() -> tuple[np.ndarray, np.ndarray]:
    """Unit icosahedron vertices (12, 3) and faces (20, 3)."""
    t = (1 + 5 ** 0.5) / 2
    v = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t],
                  [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], float)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
                  [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
                  [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]])
    return v, f
