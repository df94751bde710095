"""Procedural meshes for the 16 object categories (world frame, z up, metres).

Each builder reads the object's pose, size, shape and attributes, and stands it on the terrain
(``ground(x, y)``, the bank height) or in the water (z = 0). A bridge opening has no surface of its
own: its aperture is a separate quad (see ``aperture_quads``) used only for its grounding box.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from rivervln.geometry import body_to_world_points
from rivervln.sensors.mesh import MATERIAL_EMISSIVE, MATERIAL_GLASS, MeshBuilder
from rivervln.world import WorldObject

# Display colours (sRGB, 0..1) for the named colours of the phase plan contract (docs/architecture.md).
NAMED_COLORS: dict[str, tuple[float, float, float]] = {
    "red": (0.72, 0.10, 0.08), "green": (0.12, 0.50, 0.16), "yellow": (0.92, 0.76, 0.12),
    "blue": (0.10, 0.24, 0.70), "white": (0.88, 0.88, 0.86), "orange": (0.95, 0.45, 0.08),
    "black": (0.07, 0.07, 0.08),
}
STONE = (0.55, 0.52, 0.48)
CONCRETE = (0.62, 0.62, 0.60)
STEEL = (0.35, 0.37, 0.40)
WOOD = (0.45, 0.31, 0.18)
ROOF = (0.42, 0.16, 0.12)
TRUNK = (0.33, 0.22, 0.12)
LEAVES = (0.16, 0.36, 0.12)
PINE = (0.09, 0.27, 0.12)
ROCK = (0.40, 0.39, 0.37)
GLASS = (0.10, 0.14, 0.18)

Ground = Callable[[float, float], float]


def color_of(obj: WorldObject, default=(0.6, 0.6, 0.6)) -> tuple[float, float, float]:
    return NAMED_COLORS.get(obj.attributes.get("color", ""), default)


def build_object(mb: MeshBuilder, obj: WorldObject, pixel_id: int, ground: Ground, rng: np.random.Generator) -> None:
    """Add ``obj``'s mesh to ``mb``, tagged with ``pixel_id`` (its index in the world + 1)."""
    mb.object_id = pixel_id
    builder = _BUILDERS.get(obj.category)
    if builder is not None:
        builder(mb, obj, ground, rng)


def _bridge(mb, obj, ground, rng):
    x, y, yaw = obj.pose
    thick, span, _ = obj.size
    clearance = obj.geometry["clearance"]
    deck_depth = 0.9
    style = obj.shape
    deck_color = color_of(obj, STONE)
    bank_z = max(ground(*_local(obj, 0.0, span / 2)), ground(*_local(obj, 0.0, -span / 2)))
    top = max(clearance + deck_depth, bank_z + 0.3)
    mb.box(obj.pose, (thick, span, top - clearance), clearance, deck_color)
    # parapets
    for side in (1, -1):
        py = side * (thick / 2 - 0.15)
        mb.box(_local_pose(obj, py, 0.0), (0.3, span, 1.0), top, deck_color)
    pier_color = STONE if style == "arch" else CONCRETE
    for d, w in obj.geometry["piers"]:
        mb.box(_local_pose(obj, 0.0, d), (thick + 0.5, w, clearance + 0.6), -0.6, pier_color)
    if style == "arch":
        _arches(mb, obj, clearance, deck_color)
    elif style == "truss":
        _truss(mb, obj, top, span)
    # abutments on both banks
    for side in (1, -1):
        d = side * (span / 2 - 2.0)
        mb.box(_local_pose(obj, 0.0, d), (thick + 1.0, 4.0, top), -0.6, pier_color)


def _arches(mb, obj, clearance, color):
    """Arch rings under the deck: each opening's crown at the clearance, springing lower at its sides."""
    for child_d, width in _openings_of(obj):
        segments = 8
        rise = min(1.6, width * 0.25)
        for k in range(segments):
            a0, a1 = math.pi * k / segments, math.pi * (k + 1) / segments
            y0, y1 = child_d + width / 2 * math.cos(a0), child_d + width / 2 * math.cos(a1)
            z0 = clearance - rise + rise * math.sin(a0)
            z1 = clearance - rise + rise * math.sin(a1)
            yc, zc, w = (y0 + y1) / 2, min(z0, z1), abs(y1 - y0) + 0.02
            mb.box(_local_pose(obj, 0.0, yc), (obj.size[0], w, clearance - zc + 0.01), zc, color)


def _truss(mb, obj, top, span):
    for side in (1, -1):
        px = side * (obj.size[0] / 2 - 0.2)
        mb.box(_local_pose(obj, px, 0.0), (0.25, span - 4.0, 0.25), top + 3.0, STEEL)
        n = max(2, int(span / 4.0))
        for k in range(n + 1):
            d = -span / 2 + 2.0 + k * (span - 4.0) / n
            mb.box(_local_pose(obj, px, d), (0.25, 0.25, 3.0), top, STEEL)


def _openings_of(obj):
    """(d, width) of the openings of a bridge, left to right, from its piers and span."""
    span = obj.geometry["span"]
    edges = [span / 2]
    for d, w in obj.geometry["piers"]:
        edges += [d + w / 2, d - w / 2]
    edges.append(-span / 2)
    return [((edges[i] + edges[i + 1]) / 2, edges[i] - edges[i + 1]) for i in range(0, len(edges), 2)]


def aperture_quads(obj: WorldObject) -> np.ndarray:
    """The aperture of a bridge opening: a vertical quad (4, 3) in the bridge's mid-plane, from the
    water to the underside of the deck, pier to pier (slightly inset)."""
    half = obj.size[1] / 2 - 0.05
    top = obj.size[2]
    pts = [_local(obj, 0.0, half), _local(obj, 0.0, -half)]
    return np.array([[*pts[0], 0.0], [*pts[1], 0.0], [*pts[1], top], [*pts[0], top]])


def _gate(mb, obj, ground, rng):
    color = color_of(obj)
    r = obj.geometry.get("post_radius", 0.25)
    h = obj.size[2]
    for d in obj.geometry["posts"]:
        x, y = _local(obj, 0.0, d)
        mb.cylinder((x, y), r, -0.5, h + 0.5, (0.9, 0.9, 0.88), segments=8)
        for k in range(3):  # painted bands
            mb.cylinder((x, y), r + 0.01, 0.4 + k * 0.8, 0.35, color, segments=8, cap=False)
        mb.blob((x, y, h + 0.25), (0.3, 0.3, 0.3), color, material=MATERIAL_EMISSIVE)


def _sign(mb, obj, ground, rng):
    x, y, yaw = obj.pose
    z = ground(x, y)
    post_h = obj.geometry.get("post_height", 2.0)
    board_h = obj.geometry.get("board_height", 1.0)
    mb.cylinder((x, y), 0.08, z, post_h + board_h, STEEL, segments=6)
    width = obj.size[1]
    board = _local_pose(obj, 0.12, 0.0)
    mb.box(board, (0.1, width, board_h), z + post_h, color_of(obj, (0.9, 0.9, 0.9)))
    # the arrow, on the face toward the vessel (+x of the sign), pointing left or right as seen from there
    sgn = -1.0 if obj.attributes.get("direction") == "left" else 1.0  # the viewer's left is the sign's -y
    zc = z + post_h + board_h / 2
    fx = 0.18
    tip = _local(obj, fx, sgn * width * 0.42)
    base_l = _local(obj, fx, sgn * width * 0.1)
    shaft = [(_local(obj, fx, -sgn * width * 0.38), 0.12), (_local(obj, fx, sgn * width * 0.1), 0.12)]
    arrow_color = (0.05, 0.05, 0.05) if obj.attributes.get("color") in ("white", "yellow") else (0.95, 0.95, 0.95)
    head = np.array([[tip[0], tip[1], zc], [base_l[0], base_l[1], zc + 0.38], [base_l[0], base_l[1], zc - 0.38]])
    mb.triangles(head[None], arrow_color, MATERIAL_EMISSIVE)
    (a, t), (b, _) = shaft
    mb.quads(np.array([[[a[0], a[1], zc - t], [b[0], b[1], zc - t], [b[0], b[1], zc + t], [a[0], a[1], zc + t]]]),
             arrow_color, MATERIAL_EMISSIVE)


def _buoy(mb, obj, ground, rng):
    r = obj.size[0] / 2
    color = color_of(obj)
    if obj.shape == "cone":
        mb.cylinder(obj.pose[:2], r, -0.3, 0.5, color, segments=10)
        mb.cone(obj.pose[:2], r, 0.2, obj.size[2] - 0.2, color, segments=10)
    else:
        mb.cylinder(obj.pose[:2], r, -0.3, obj.size[2], color, segments=10)
    mb.cylinder(obj.pose[:2], r * 1.05, 0.0, 0.15, (0.9, 0.9, 0.9), segments=10, cap=False)


def _building(mb, obj, ground, rng):
    z = ground(obj.pose[0], obj.pose[1])
    depth, front, height = obj.size
    color = color_of(obj, CONCRETE)
    mb.box(obj.pose, (depth, front, height), z - 0.5, color)
    mb.box(obj.pose, (depth + 0.3, front + 0.3, 0.6), z + height - 0.1, _shade(color, 0.7))  # cornice
    floors = max(1, int(height / 3.2))
    cols = max(1, int(front / 3.0))
    for f in range(floors):
        zf = z + 0.9 + f * 3.2
        if zf + 1.4 > z + height - 0.5:
            break
        for c in range(cols):
            d = -front / 2 + (c + 0.5) * front / cols
            _window(mb, obj, depth / 2 + 0.02, d, zf, 1.3, 1.5)


def _house(mb, obj, ground, rng):
    z = ground(obj.pose[0], obj.pose[1])
    depth, front, height = obj.size
    wall_h = height * 0.6
    mb.box(obj.pose, (depth, front, wall_h), z - 0.5, color_of(obj, (0.8, 0.75, 0.65)))
    yaw = obj.pose[2] + math.pi / 2  # ridge along the frontage
    mb.prism_roof((obj.pose[0], obj.pose[1], yaw), (front + 0.6, depth + 0.6, height - wall_h), z - 0.5 + wall_h, ROOF)
    _window(mb, obj, depth / 2 + 0.02, -front / 4, z + 1.0, 1.0, 1.1)
    _window(mb, obj, depth / 2 + 0.02, front / 4, z + 1.0, 1.0, 1.1)


def _window(mb, obj, x, d, z0, w, h):
    a, b = _local(obj, x, d + w / 2), _local(obj, x, d - w / 2)
    mb.quads(np.array([[[b[0], b[1], z0], [a[0], a[1], z0], [a[0], a[1], z0 + h], [b[0], b[1], z0 + h]]]), GLASS,
             MATERIAL_GLASS)


def _tower(mb, obj, ground, rng):
    z = ground(obj.pose[0], obj.pose[1])
    r = obj.size[0] / 2
    color = color_of(obj, CONCRETE)
    mb.cylinder(obj.pose[:2], r, z - 0.5, obj.size[2], color, segments=14)
    mb.cylinder(obj.pose[:2], r * 1.25, z + obj.size[2] - 0.5, 1.2, _shade(color, 0.6), segments=14)
    mb.cone(obj.pose[:2], r * 1.1, z + obj.size[2] + 0.7, r * 1.2, _shade(color, 0.5), segments=14)


def _lighthouse(mb, obj, ground, rng):
    z = ground(obj.pose[0], obj.pose[1])
    r = obj.size[0] / 2
    h = obj.size[2]
    bands = 6
    for k in range(bands):
        r0 = r * (1 - 0.35 * k / bands)
        r1 = r * (1 - 0.35 * (k + 1) / bands)
        color = (0.9, 0.9, 0.9) if k % 2 == 0 else (0.75, 0.08, 0.06)
        mb.cylinder(obj.pose[:2], r0, z - 0.5 + k * h / bands, h / bands, color, segments=14, top_radius=r1, cap=False)
    rt = r * 0.65
    mb.cylinder(obj.pose[:2], rt * 1.2, z - 0.5 + h, 0.3, STEEL, segments=14)
    mb.cylinder(obj.pose[:2], rt * 0.8, z - 0.2 + h, 1.4, (1.0, 0.9, 0.5), segments=10, material=MATERIAL_EMISSIVE)
    mb.cone(obj.pose[:2], rt * 1.1, z + 1.2 + h, 1.2, (0.15, 0.15, 0.15), segments=14)


def _tree(mb, obj, ground, rng):
    x, y, _ = obj.pose
    z = ground(x, y)
    d, h = obj.size[0], obj.size[2]
    mb.cylinder((x, y), max(0.15, d * 0.06), z - 0.3, h * 0.45, TRUNK, segments=6)
    if obj.shape == "pine":
        mb.cone((x, y), d / 2, z + h * 0.25, h * 0.75, _shade(PINE, rng.uniform(0.85, 1.15)), segments=8)
    else:
        mb.blob((x, y, z + h * 0.62), (d / 2, d / 2, h * 0.4), _shade(LEAVES, rng.uniform(0.8, 1.2)), rng=rng)


def _dock(mb, obj, ground, rng):
    color = _mix(color_of(obj, WOOD), WOOD, 0.5)
    mb.box(obj.pose, obj.size[:2] + (0.25,), 0.45, color)
    n = max(2, int(obj.size[0] / 3.0))
    for k in range(n):
        for side in (1, -1):
            px = -obj.size[0] / 2 + (k + 0.5) * obj.size[0] / n
            x, y = _local(obj, px, side * (obj.size[1] / 2 - 0.2))
            mb.cylinder((x, y), 0.12, -0.6, 1.3, WOOD, segments=6)


def _boat(mb, obj, ground, rng):
    length, beam, height = obj.size
    color = color_of(obj, (0.85, 0.85, 0.85))
    hull_h = min(0.9, height * 0.45)
    body = length * 0.7
    mb.box(_local_pose(obj, -length * 0.15, 0.0), (body, beam, hull_h), -0.3, color)
    # bow: a wedge
    b0, l0, r0 = _local(obj, length / 2, 0.0), _local(obj, length * 0.2, beam / 2), _local(obj, length * 0.2, -beam / 2)
    zt, zb = hull_h - 0.3, -0.3
    bow = np.array([[[*l0, zb], [*b0, zb], [*b0, zt]], [[*l0, zb], [*b0, zt], [*l0, zt]],
                    [[*b0, zb], [*r0, zb], [*r0, zt]], [[*b0, zb], [*r0, zt], [*b0, zt]],
                    [[*l0, zt], [*b0, zt], [*r0, zt]]])
    mb.triangles(bow, color)
    mb.box(_local_pose(obj, -length * 0.1, 0.0), (length * 0.35, beam * 0.7, height - hull_h), hull_h - 0.3,
           (0.9, 0.9, 0.88))
    if obj.shape == "sailboat":
        x, y = _local(obj, length * 0.05, 0.0)
        mb.cylinder((x, y), 0.06, hull_h, length * 1.1, (0.8, 0.8, 0.8), segments=5)


def _crane(mb, obj, ground, rng):
    x, y, yaw = obj.pose
    z = ground(x, y)
    base, _, h = obj.size
    color = color_of(obj, (0.9, 0.7, 0.1))
    mb.box(obj.pose, (base, base, 1.5), z - 0.5, CONCRETE)
    mb.box(obj.pose, (1.4, 1.4, h), z + 1.0, color)
    boom = obj.geometry.get("boom_length", 15.0)
    # the boom reaches out over the water (the object's +x faces the water)
    mb.box(_local_pose(obj, boom / 2 - 3.0, 0.0), (boom + 6.0, 1.0, 1.0), z + h, color)
    mb.box(_local_pose(obj, -4.0, 0.0), (2.0, 1.8, 1.6), z + h - 1.6, CONCRETE)
    mb.box(_local_pose(obj, 0.0, 0.0), (1.8, 1.8, 1.8), z + h - 1.0, (0.85, 0.85, 0.85))
    hx, hy = _local(obj, boom - 2.0, 0.0)
    mb.cylinder((hx, hy), 0.05, z + h * 0.45, h * 0.55, STEEL, segments=4)


def _lamp(mb, obj, ground, rng):
    x, y, _ = obj.pose
    z = ground(x, y)
    h = obj.size[2]
    mb.cylinder((x, y), 0.08, z, h, (0.2, 0.2, 0.22), segments=6)
    mb.blob((x, y, z + h + 0.15), (0.25, 0.25, 0.2), (1.0, 0.92, 0.7), material=MATERIAL_EMISSIVE)


def _barrel(mb, obj, ground, rng):
    mb.cylinder(obj.pose[:2], obj.size[0] / 2, -0.4, obj.size[2], color_of(obj, (0.2, 0.3, 0.7)), segments=10)
    mb.cylinder(obj.pose[:2], obj.size[0] / 2 + 0.01, obj.size[2] * 0.5 - 0.4, 0.08, (0.2, 0.2, 0.2), segments=10,
                cap=False)


def _rock(mb, obj, ground, rng):
    r = obj.size[0] / 2
    mb.blob((obj.pose[0], obj.pose[1], -0.2), (r, r * 0.9, obj.size[2] + 0.2), _shade(ROCK, rng.uniform(0.8, 1.1)),
            rng=rng)


_BUILDERS = {
    "bridge": _bridge, "light_gate": _gate, "direction_sign": _sign, "buoy": _buoy, "building": _building,
    "house": _house, "tower": _tower, "lighthouse": _lighthouse, "tree": _tree, "dock": _dock,
    "moored_boat": _boat, "crane": _crane, "lamp_post": _lamp, "barrel": _barrel, "rock": _rock,
}


def _local(obj: WorldObject, x: float, y: float) -> tuple[float, float]:
    """World (x, y) of a point given in the object's frame."""
    p = body_to_world_points(obj.pose, np.array([x, y]))
    return float(p[0]), float(p[1])


def _local_pose(obj: WorldObject, x: float, y: float) -> tuple[float, float, float]:
    return (*_local(obj, x, y), obj.pose[2])


def _shade(color, k: float) -> tuple[float, float, float]:
    return tuple(float(min(1.0, c * k)) for c in color)


def _mix(a, b, t: float) -> tuple[float, float, float]:
    return tuple(float(x * (1 - t) + y * t) for x, y in zip(a, b, strict=True))
