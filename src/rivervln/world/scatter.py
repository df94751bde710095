"""Scatter passes: landmarks along the banks, and buoys, barrels and rocks in the water."""

from __future__ import annotations

import math

import numpy as np

from rivervln.world.branch import Branch
from rivervln.world.categories import UNIQUE_COLOR_CATEGORIES
from rivervln.world.features import dock_with_boats
from rivervln.world.footprints import disc, rectangle, rock_outline
from rivervln.world.objects import WorldObject
from rivervln.world.placer import Placer

# (depth along facing, frontage, height) ranges in metres, and the setback range from the bank.
BANK_SIZES = {
    "building": ((8.0, 16.0), (10.0, 22.0), (8.0, 24.0), (3.0, 12.0)),
    "house": ((6.0, 9.0), (7.0, 11.0), (5.0, 8.0), (2.0, 10.0)),
    "tower": ((4.0, 7.0), None, (18.0, 34.0), (3.0, 10.0)),
    "tree": ((3.0, 7.0), None, (5.0, 12.0), (0.8, 8.0)),
    "lamp_post": ((0.4, 0.4), None, (4.0, 6.0), (0.6, 1.5)),
    "crane": ((5.0, 7.0), None, (18.0, 30.0), (3.0, 8.0)),
}
BANK_COLORS = {
    "building": ("red", "white", "yellow", "blue", "orange", "black", "green"),
    "house": ("red", "white", "yellow", "blue", "orange", "green", "black"),
    "tower": ("white", "red", "black", "blue", "yellow", "orange", "green"),
    "crane": ("yellow", "orange", "red", "blue", "white", "green"),
}


def _busy_intervals(branch: Branch, margin: float = 10.0, junction: float = 45.0) -> list[tuple[float, float]]:
    """Along-track spans kept clear of in-water clutter: feature reaches (grown by ``margin``), the
    fork zone (``junction`` m into a child branch), and the branch ends."""
    spans = [(0.0, 12.0), (branch.length - 10.0, branch.length)]
    for b in branch.blocks:
        if b.type in ("bridge", "gate", "harbour", "fork"):
            spans.append((b.s_start - margin, b.s_end + margin))
    if branch.parent is not None:
        spans.append((0.0, junction))
    return spans


def scatter_bank_landmarks(p: Placer) -> None:
    weights = p.spec["bank_weights"]
    for branch in p.branches:
        for side in (1, -1):
            s = float(p.rng.uniform(3.0, 10.0))
            while s < branch.length - 3.0:
                _try_bank_object(p, branch, s, side, weights)
                s += float(p.rng.uniform(6.0, 16.0))


def _pick_category(p: Placer, weights: dict) -> str:
    names = [c for c in sorted(weights) if weights[c] > 0
             and (c not in UNIQUE_COLOR_CATEGORIES or p.free_colors(c))]
    w = np.array([weights[c] for c in names], float)
    return names[int(p.rng.choice(len(names), p=w / w.sum()))]


def _try_bank_object(p: Placer, branch: Branch, s: float, side: int, weights: dict) -> WorldObject | None:
    category = _pick_category(p, weights)
    depth_r, front_r, height_r, setback_r = BANK_SIZES[category]
    depth = float(p.rng.uniform(*depth_r))
    front = float(p.rng.uniform(*front_r)) if front_r else depth
    height = float(p.rng.uniform(*height_r))
    width = float(branch.width_at(s))
    d = side * (width / 2 + float(p.rng.uniform(*setback_r)) + depth / 2)
    pose = p.pose_on(branch, s, d, -side * math.pi / 2)
    poly = rectangle(pose, depth, front) if front_r else disc(pose[:2], depth / 2)
    if not (p.on_land(poly) and p.ground_free(poly)):
        return None
    attributes, shape = {}, "default"
    if category in BANK_COLORS:
        color = p.take_color(category, BANK_COLORS[category])
        if color is None:
            return None
        attributes["color"] = color
    if category == "tree":
        shape = "pine" if p.rng.random() < 0.4 else "broadleaf"
    elif category == "building":
        shape = "block" if p.rng.random() < 0.7 else "warehouse"
    elif category == "house":
        shape = "gable"
    elif category == "tower":
        shape = "round"
    elif category == "crane":
        shape = "tower_crane"
    geometry = {"boom_length": float(p.rng.uniform(12.0, 20.0))} if category == "crane" else {}
    return p.add(category, pose, (depth, front, height), shape=shape, attributes=attributes,
                 branch=branch.id, s=s, d=d, geometry=geometry)


MOORINGS_PER_100M = 0.8


def scatter_moorings(p: Placer) -> None:
    """Small jetties with a boat or two, along the banks away from the feature reaches."""
    for branch in p.branches:
        busy = _busy_intervals(branch, margin=-8.0, junction=30.0)
        for _ in range(int(p.rng.poisson(MOORINGS_PER_100M * branch.length / 100.0))):
            s = float(p.rng.uniform(0.0, branch.length))
            if any(a <= s <= b for a, b in busy):
                continue
            dock_with_boats(p, branch, s, int(p.rng.choice([-1, 1])), float(p.rng.uniform(5.0, 9.0)),
                            float(p.rng.uniform(2.0, 3.0)), int(p.rng.integers(1, 3)))


def scatter_clutter(p: Placer) -> None:
    rates = p.spec["clutter_per_100m"]
    for branch in p.branches:
        busy = _busy_intervals(branch)
        for category in sorted(rates):
            count = int(p.rng.poisson(rates[category] * branch.length / 100.0))
            for _ in range(count):
                for _attempt in range(6):
                    s = float(p.rng.uniform(0.0, branch.length))
                    if any(a <= s <= b for a, b in busy):
                        continue
                    if _try_clutter(p, branch, category, s):
                        break


def _try_clutter(p: Placer, branch: Branch, category: str, s: float) -> bool:
    width = float(branch.width_at(s))
    d = float(p.rng.choice([-1, 1]) * p.rng.uniform(0.22, 0.38) * width)
    x, y, yaw = p.pose_on(branch, s, d)
    attributes, geometry, shape = {}, {}, "default"
    if category == "buoy":
        r = float(p.rng.uniform(0.35, 0.5))
        size = (2 * r, 2 * r, 1.3)
        if not p.free_colors("buoy"):
            return False
        shape = "can" if p.rng.random() < 0.5 else "cone"
    elif category == "barrel":
        r = float(p.rng.uniform(0.3, 0.4))
        size = (2 * r, 2 * r, 0.9)
        attributes["color"] = str(p.rng.choice(["blue", "red", "yellow", "black"]))
    else:
        r = float(p.rng.uniform(0.6, 1.6))
        size = (2 * r, 2 * r, float(p.rng.uniform(0.4, 1.2)))
        geometry["radii"] = (r * p.rng.uniform(0.7, 1.0, size=8)).tolist()
    candidate = WorldObject(0, category, (x, y, yaw), size, geometry=geometry)
    poly = rock_outline(candidate) if category == "rock" else disc((x, y), size[0] / 2)
    water = p.water
    if not water.contains(poly.buffer(1.0, quad_segs=2)) or not p.ground_free(poly, margin=3.0):
        return False
    if category == "buoy":
        attributes["color"] = p.take_color("buoy")
    p.add(category, (x, y, yaw), size, shape=shape, attributes=attributes, branch=branch.id, s=s, d=d,
          geometry=geometry)
    return True
