"""What lies along a route path: bridges, gates, the fork, and landmarks to stop by."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rivervln.tasks.route import branch_offsets, route_path
from rivervln.world import World, WorldObject

# Landmarks a stop-near-target may name: unique by colour (or alone in the world: the lighthouse).
STOP_LANDMARKS = ("building", "house", "tower", "crane", "lighthouse", "dock", "moored_boat", "buoy")
BANK_LANDMARKS = frozenset({"building", "house", "tower", "crane", "lighthouse"})
# "Near" a bank landmark is measured to the bank point nearest it; near anything else, to its footprint.


@dataclass(frozen=True)
class Feature:
    """A bridge or a light gate on the route path at along-route ``s`` (m)."""

    kind: str  # "bridge" | "gate"
    obj: WorldObject
    s: float


def features_on(world: World, leaf: int) -> list[Feature]:
    """Bridges and gates along the route to ``leaf``, in route order."""
    offsets = branch_offsets(world, leaf)
    out = []
    for o in world.objects:
        if o.branch in offsets and o.category in ("bridge", "light_gate"):
            out.append(Feature("bridge" if o.category == "bridge" else "gate", o, offsets[o.branch] + o.s))
    return sorted(out, key=lambda f: (f.s, f.obj.d))


def openings_of(world: World, bridge: WorldObject) -> list[WorldObject]:
    """A bridge's openings, left to right as seen going downstream."""
    return sorted(world.children(bridge.id), key=lambda o: o.attributes["index"])


def neutral_opening(world: World, bridge: WorldObject) -> WorldObject:
    """The opening an expert takes when the instruction names only the bridge: the widest, nearest the middle."""
    return max(openings_of(world, bridge), key=lambda o: (round(o.size[1], 1), -abs(o.d)))


@dataclass(frozen=True)
class Landmark:
    obj: WorldObject
    s: float  # along-route position of its projection (m)
    d: float  # lateral offset from the route centerline (m, + left)
    anchor: tuple[float, float]  # the bank point nearest a bank landmark, or an in-water target's centre
    stop_xy: tuple[float, float]  # where the expert stops


def landmarks_on(world: World, leaf: int) -> list[Landmark]:
    """Landmarks along the route that a stop-near-target can name unambiguously, with their stop points."""
    path = route_path(world, leaf)
    offsets = branch_offsets(world, leaf)
    out = []
    counts: dict[str, int] = {}
    for o in world.objects:
        counts[o.category] = counts.get(o.category, 0) + 1
    for o in world.objects:
        if o.category not in STOP_LANDMARKS or o.branch not in offsets:
            continue
        if "color" not in o.attributes and counts[o.category] > 1:
            continue
        s_arr, d_arr = path.project(np.array([o.pose[:2]]))
        s, d = float(s_arr[0]), float(d_arr[0])
        half = float(path.width_at(s)) / 2
        side = 1.0 if d >= 0 else -1.0
        if o.category in BANK_LANDMARKS:
            anchor = path.point_at(s, side * half)
            stop = path.point_at(s, side * (half - 3.0))
        else:  # in the water: stop on its channel side, 2.5 m off its edge
            across = o.size[0] / 2 if o.category == "buoy" else o.size[1] / 2
            anchor = np.array(o.pose[:2])
            stop = path.point_at(s, d - side * (across + 2.5))
        out.append(Landmark(o, s, d, (float(anchor[0]), float(anchor[1])), (float(stop[0]), float(stop[1]))))
    return sorted(out, key=lambda m: m.s)


def fork_on(world: World, leaf: int) -> tuple[float, str, WorldObject | None] | None:
    """The first fork on the route: (along-route s of the junction, side taken, its direction sign)."""
    ids = world.lineage(leaf)
    if len(ids) < 2:
        return None
    child = world.branch(ids[1])
    offsets = branch_offsets(world, leaf)
    signs = [o for o in world.objects_of("direction_sign") if o.branch == ids[0]]
    return offsets[child.id], child.side, (signs[0] if signs else None)
