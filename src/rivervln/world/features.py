"""Objects that feature blocks call for: bridges and their openings, light gates, harbours, the
direction sign before each fork, and a lighthouse on a fork's spit.

Sides: "left" is +d, the left bank as seen going downstream.
"""

from __future__ import annotations

import math

import numpy as np

from rivervln.world.blocks import FORK_BLOCK, MIN_OPENING_WIDTH
from rivervln.world.branch import BlockRecord, Branch
from rivervln.world.categories import OPENING_SIDES
from rivervln.world.footprints import disc, rectangle
from rivervln.world.placer import Placer

ABUTMENT = 4.0  # m of bridge deck resting on each bank


def place_features(p: Placer) -> None:
    for branch in p.branches:
        for block in branch.blocks:
            if block.type == "bridge":
                place_bridge(p, branch, block)
            elif block.type == "gate":
                place_gates(p, branch, block)
            elif block.type == "harbour":
                place_harbour(p, branch, block)
            elif block.type == FORK_BLOCK:
                place_fork_sign(p, branch, block)
    place_spit_landmark(p)


def opening_layout(width: float, requested: int, pier: float, weights) -> list[tuple[float, float]]:
    """(d_centre, opening_width) of each opening, left (+d) to right; piers between them.

    Reduces the count until every opening is at least MIN_OPENING_WIDTH wide.
    """
    n = requested
    while n > 1 and (width - (n - 1) * pier) / n < MIN_OPENING_WIDTH + 0.5:
        n -= 1
    usable = width - (n - 1) * pier
    w = np.asarray(weights[:n], float)
    widths = usable * w / w.sum()
    if widths.min() < MIN_OPENING_WIDTH:
        widths = np.full(n, usable / n)
    out, top = [], width / 2.0
    for wi in widths:
        out.append((top - wi / 2.0, float(wi)))
        top -= wi + pier
    return out


def place_bridge(p: Placer, branch: Branch, block: BlockRecord) -> None:
    prm = block.params
    s = (block.s_start + block.s_end) / 2.0
    width = float(branch.width_at(s))
    layout = opening_layout(width, prm["openings"], prm["pier_width"], prm["opening_weights"])
    piers = [[(layout[i][0] - layout[i][1] / 2 + layout[i + 1][0] + layout[i + 1][1] / 2) / 2,
              prm["pier_width"]] for i in range(len(layout) - 1)]
    color = p.take_color("bridge") or "white"
    n = len(layout)
    bridge = p.add(
        "bridge", p.pose_on(branch, s, 0.0), (prm["deck_thickness"], width + 2 * ABUTMENT,
                                              prm["clearance"] + 1.0),
        shape=prm["style"], attributes={"color": color, "count": n}, branch=branch.id, s=s, d=0.0,
        geometry={"piers": piers, "clearance": prm["clearance"], "span": width},
    )
    sides = OPENING_SIDES[n]
    for i, (d, w) in enumerate(layout):
        p.add("bridge_opening", p.pose_on(branch, s, d), (prm["deck_thickness"], w, prm["clearance"]),
              shape=prm["style"], attributes={"side": sides[i], "index": i + 1, "count": n},
              parent=bridge.id, branch=branch.id, s=s, d=d, occupies_ground=False)


def place_gates(p: Placer, branch: Branch, block: BlockRecord) -> None:
    prm = block.params
    s = (block.s_start + block.s_end) / 2.0
    width = float(branch.width_at(s))
    g, sep = prm["passage"], prm["separation"]
    n = prm["gates"] if 2 * g + sep + 8.0 <= width else 1
    if n == 1:
        centres = [prm["offset"] * width]
    else:
        centres = [g / 2 + sep / 2, -(g / 2 + sep / 2)]
    for dc in centres:
        color = p.take_color("light_gate")
        if color is None:
            return
        p.add("light_gate", p.pose_on(branch, s, dc), (0.5, g, 3.0), shape="posts",
              attributes={"color": color}, branch=branch.id, s=s, d=dc,
              geometry={"posts": [g / 2, -g / 2], "post_radius": 0.25, "light_height": 2.6})


def place_harbour(p: Placer, branch: Branch, block: BlockRecord) -> None:
    prm = block.params
    s = (block.s_start + block.s_end) / 2.0
    width = float(branch.width_at(s))
    dock_with_boats(p, branch, s, prm["side"], prm["dock_length"], prm["dock_depth"], prm["boats"])
    if p.family == "industrial" or p.rng.random() < 0.3:
        _place_crane(p, branch, s, prm["side"], width)


def dock_with_boats(p: Placer, branch: Branch, s: float, side: int, dock_length: float, dock_depth: float,
                    boats: int) -> bool:
    """A dock along the ``side`` bank (+1 left) centred at ``s``, with up to ``boats`` boats alongside.

    Returns False (placing nothing) if the spot is taken or no dock colour is left.
    """
    width = float(branch.width_at(s))
    depth = min(dock_depth, 0.12 * width)
    d_dock = side * (width / 2 - depth / 2 + 0.3)
    pose = p.pose_on(branch, s, d_dock)
    if not p.ground_free(rectangle(pose, dock_length, depth + 0.6), margin=1.0):
        return False
    color = p.take_color("dock", ("white", "black", "red", "blue", "yellow", "green", "orange"))
    if color is None:
        return False
    p.add("dock", pose, (dock_length, depth + 0.6, 1.0), shape="pier", attributes={"color": color},
          branch=branch.id, s=s, d=d_dock)
    boat_s = s - dock_length / 2.0
    for _ in range(boats):
        length = float(p.rng.uniform(4.0, 7.5))
        beam = float(p.rng.uniform(1.6, 2.5))
        boat_s += length / 2.0 + 0.8
        if boat_s > s + dock_length / 2.0 + 4.0:
            break
        d = side * (width / 2 - depth - beam / 2 - 0.4)
        yaw = 0.0 if p.rng.random() < 0.5 else math.pi
        boat_pose = p.pose_on(branch, boat_s, d, yaw)
        if not p.water.contains(rectangle(boat_pose, length, beam)):
            break
        color = p.take_color("moored_boat")
        if color is None:
            break
        p.add("moored_boat", boat_pose, (length, beam, float(p.rng.uniform(1.2, 2.5))),
              shape=str(p.rng.choice(["launch", "barge", "sailboat"])), attributes={"color": color},
              branch=branch.id, s=boat_s, d=d)
        boat_s += length / 2.0
    return True


def _place_crane(p: Placer, branch: Branch, s: float, side: int, width: float) -> None:
    color = p.take_color("crane", ("yellow", "orange", "red", "blue", "white", "green"))
    if color is None:
        return
    base = float(p.rng.uniform(5.0, 7.0))
    for setback in (3.0, 6.0, 10.0):
        d = side * (width / 2 + setback + base / 2)
        pose = p.pose_on(branch, s, d, -side * math.pi / 2)
        poly = rectangle(pose, base, base)
        if p.on_land(poly) and p.ground_free(poly):
            p.add("crane", pose, (base, base, float(p.rng.uniform(18.0, 30.0))), shape="tower_crane",
                  attributes={"color": color}, branch=branch.id, s=s, d=d,
                  geometry={"boom_length": float(p.rng.uniform(12.0, 20.0))})
            return


def place_fork_sign(p: Placer, branch: Branch, block: BlockRecord) -> None:
    """A direction sign on the bank before the fork, facing the approaching vessel."""
    s = block.s_end - float(p.rng.uniform(12.0, 22.0))
    s = max(block.s_start, s)
    side = int(p.rng.choice([-1, 1]))
    width = float(branch.width_at(s))
    d = side * (width / 2 + 1.0)
    direction = str(p.rng.choice(["left", "right"]))
    color = str(p.rng.choice(["white", "blue", "yellow", "green"]))
    p.add("direction_sign", p.pose_on(branch, s, d, math.pi), (0.3, 2.0, 3.0), shape="arrow_board",
          attributes={"direction": direction, "color": color}, branch=branch.id, s=s, d=d,
          geometry={"board_height": 1.0, "post_height": 2.0})


def place_spit_landmark(p: Placer) -> None:
    """A lighthouse (or a tower) on the land between the two branches of the first fork."""
    kids = [b for b in p.branches if b.parent is not None]
    if len(kids) < 2:
        return
    left, right = kids[0], kids[1]
    for s in (40.0, 50.0, 60.0, 70.0):
        if s > min(left.length, right.length):
            break
        xy = (left.point_at(s, -left.width_at(s) / 2) + right.point_at(s, right.width_at(s) / 2)) / 2.0
        poly = disc(xy, 2.5)
        if p.on_land(poly, margin=1.0) and p.ground_free(poly):
            category = "lighthouse" if p.rng.random() < 0.8 else "tower"
            color = p.take_color(category, ("white", "red")) if category == "tower" else "white"
            size = (4.0, 4.0, float(p.rng.uniform(14.0, 22.0)))
            p.add(category, (float(xy[0]), float(xy[1]), float(left.pose_at(s)[2])), size,
                  shape="striped" if category == "lighthouse" else "round",
                  attributes={"color": color or "white"}, branch=left.id, s=s, d=-left.width_at(s) / 2)
            return
