"""The phase oracle: the true phase of a route's plan at a pose, from geometry and the camera.

search → approach when the stage's target is visible with enough pixels, or leaves the view through a
side edge close by (the vessel is abreast of it: seen, though small, or past it), or, if it stays
hidden, once the vessel is close to the goal zone; approach → the goal phase on entering the goal zone (the
pass zone around a bridge or gate plane, the fork, the stop zone); a pass is complete only after the
vessel has travelled past the plane, a maneuver only after the fork's bend. Used for the dataset's
labels and for the closed loop's P-Acc; it never looks at anything a policy could not be scored on.
"""

from __future__ import annotations

from dataclasses import dataclass

from rivervln.sensors import GroundingBox
from rivervln.sensors.camera import NETWORK_SIZE
from rivervln.tasks.plan import Phase, PhasePlan
from rivervln.tasks.route import Route, RouteGeometry
from rivervln.world import World

VISIBLE_FRACTION = 0.004  # of the image: 590 px at 512x288
HIDDEN_FALLBACK = 10.0  # m before the goal zone at which an unseen target counts as found
SIDE_EXIT_RANGE = 40.0  # m: a target that leaves the view through a side edge within this range is beside the vessel
PASS_BEFORE = 8.0  # m before a plane (beyond half its thickness) where a pass begins: under the structure
PASS_AFTER = 6.0  # m past a plane (beyond half its thickness) after which a pass is complete
MANEUVER_BEFORE = 8.0  # m before the fork's junction
STOP_ZONE = 15.0  # m (along the route) before the stop point where a stop phase begins
GOAL_PHASES = frozenset({Phase.PASS, Phase.MANEUVER} | {p for p in Phase if p.is_terminal})


@dataclass(frozen=True)
class StageZone:
    """Where a stage's goal phase begins and ends along the route (m); ``target_id`` drives search."""

    target_id: int | None
    start_s: float
    end_s: float | None  # None for the terminal stage


def stage_zones(world: World, route: Route) -> list[StageZone]:
    zones = []
    for g in route.subgoals:
        if g.kind == "turn":
            child = world.branch(world.lineage(route.leaf)[1])
            bend = child.blocks[0].s_end if child.blocks else 30.0
            zones.append(StageZone(g.target_id, g.s - MANEUVER_BEFORE, g.s + bend))
        else:
            half = world.object(g.target_id).size[0] / 2  # deck thickness (bridge, opening) or post size
            zones.append(StageZone(g.target_id, g.s - half - PASS_BEFORE, g.s + half + PASS_AFTER))
    t = route.terminal
    zones.append(StageZone(t.target_id, t.s - STOP_ZONE, None))
    return zones


class PhaseOracle:
    """Tracks the true phase index of ``plan`` as the vessel moves along ``route``."""

    def __init__(self, world: World, route: Route, plan: PhasePlan):
        self.geo = RouteGeometry(world, route)
        self.plan = plan
        self.zones = stage_zones(world, route)
        self.stage_of: list[int] = []
        stage = 0
        for step in plan.phases:
            self.stage_of.append(stage)
            if step.phase in GOAL_PHASES:
                stage += 1
        if stage != len(self.zones):
            raise ValueError(f"the plan has {stage} stages but the route has {len(self.zones)}")
        self.index = 0
        self._last_seen: GroundingBox | None = None  # the search target's latest box

    def reset(self) -> None:
        self.index = 0
        self._last_seen = None

    @property
    def phase(self) -> str:
        return self.plan.phases[self.index].phase

    @property
    def target_id(self) -> int | None:
        return self.zones[self.stage_of[self.index]].target_id

    def update(self, xy, boxes: list[GroundingBox] | None = None,
               image_pixels: int = NETWORK_SIZE[0] * NETWORK_SIZE[1]) -> int:
        """Advance with a new pose (world x, y) and the frame's grounding boxes; returns the phase index."""
        s = self.geo.along(xy)
        by_id = {b.object_id: b for b in boxes or []}
        while True:
            phase = self.plan.phases[self.index].phase
            zone = self.zones[self.stage_of[self.index]]
            if phase == Phase.SEARCH:
                box = by_id.get(zone.target_id)
                seen = box is not None and box.pixels >= VISIBLE_FRACTION * image_pixels
                done = seen or self._left_sideways(box) or s >= zone.start_s - HIDDEN_FALLBACK
                self._last_seen = box or self._last_seen
            elif phase == Phase.APPROACH:
                done = s >= zone.start_s
            elif phase in (Phase.PASS, Phase.MANEUVER):
                done = s >= zone.end_s
            else:
                done = False  # a stop phase is terminal
            if not done:
                return self.index
            self.index += 1
            self._last_seen = None

    def _left_sideways(self, box: GroundingBox | None) -> bool:
        """The search target, last seen at a side edge of the image within SIDE_EXIT_RANGE, is out of
        view now: it went out through the side, beside the vessel. (A visually verifiable end of a
        search for a small target: the pixel count of a sign 15 m off the route can peak just under the
        threshold as it leaves the view, and the hidden-target fallback is tied to the fork, not to it.)"""
        last = self._last_seen
        if box is not None or last is None or last.range_m > SIDE_EXIT_RANGE:
            return False
        return last.box_norm[0] <= 0.0 or last.box_norm[2] >= 1.0

