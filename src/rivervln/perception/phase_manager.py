"""The online phase manager: the paper's deterministic state machine, eq. (3).

z_{t+1} = next(z_t) when the active phase's predicate C_z(E_t) holds, with the paper's noise
suppression: a transition needs ``min_positive`` positive observations among the latest ``window``
and a phase age of at least ``min_age`` observations. Evidence E_t per observation: the grounded
target's visibility, normalised box area and horizontal position (from the detector's detections), and
the vessel's motion (distance since the phase began and since the target was last seen, heading change
over the recent track). Only the active step's target is grounded, so a future target cannot advance
the current phase (the ordering guard). It never reads ground-truth phases.
"""

from __future__ import annotations

import math
from collections import deque

from rivervln.geometry import wrap_angle
from rivervln.perception.bare_stop import BareStopAnchor, StopAnchor
from rivervln.perception.grounding import Grounding, TargetGrounder, box_area, box_inside
from rivervln.perception.phase_manager_config import PhaseManagerConfig
from rivervln.perception.plane_range import PlaneRanger
from rivervln.perception.ranging import estimated_range, stands_in_water, target_range, uncut, waterline_range
from rivervln.perception.target_fix import EdgeLocator, TargetFix, TargetLocator
from rivervln.sensors import Detection
from rivervln.tasks.plan import TERMINAL_PHASES, Phase, PhasePlan

GOAL_BEARING = math.radians(30.0)  # rad off the camera's axis within which a sighting places the stop's goal


class PhaseManager:
    """Tracks the active phase of ``plan`` from detections and vessel motion."""

    def __init__(self, plan: PhasePlan, config: PhaseManagerConfig | None = None):
        self.plan = plan
        self.config = config or PhaseManagerConfig()
        self.grounder = TargetGrounder()
        self.locator = TargetLocator()
        self.goal_locator = TargetLocator(max_bearing=GOAL_BEARING)  # the terminal goal's fix: near-axis rays
        self.edge_locator = EdgeLocator(max_bearing=GOAL_BEARING)  # the same from the box's side edges
        self.plane = PlaneRanger()  # a bridge's plane from its openings' waterlines (a stop before it)
        self.bare_stop = BareStopAnchor(self.config)
        self.reset()

    def reset(self) -> None:
        self.index = 0
        self.votes: deque[bool] = deque(maxlen=self.config.window)
        self.age = 0
        self.distance = 0.0  # m since the phase began
        self.since_seen = math.inf  # m since the target was last seen in this phase
        self.seen = False
        self.bridges_passed = 0
        self._big_bridge = 0  # observations since a bridge filled the view
        self._near_sightings = 0  # sightings of a stop-near target within twice its stop range
        self._last_range = math.inf  # m, the search target's range at its latest sighting
        self.fork_ahead: float | None = None  # m to the chart's next fork, where the caller gives it
        self._trail: deque = deque(maxlen=400)  # (odometer m, unwrapped yaw rad, yaw rad)
        self.odometer = 0.0
        self._yaw_total = 0.0
        self.grounder.reset()
        self.locator.reset()
        self.goal_locator.reset()
        self.edge_locator.reset()
        self.plane.reset()
        self.grounding = Grounding(False)
        self.fix: TargetFix | None = None  # the active target triangulated from its bearings (needs poses)
        self.goal_fix: TargetFix | None = None  # the same from the rays near the camera's axis (the stop's goal)
        self.offset: float | None = None  # m, the chart's lateral offset from the centreline, where given
        self.channel: float | None = None  # the chart's channel metres, where given
        self.bare_stop.reset()

    @property
    def step(self):
        return self.plan.phases[self.index]

    @property
    def phase(self) -> str:
        return self.step.phase

    @property
    def stop_anchor(self) -> StopAnchor | None:
        """Where the stage before a final bare stop ended, once known."""
        return self.bare_stop.anchor

    def update(self, detections: list[Detection], distance: float, yaw: float, xy=None,
               fork_ahead: float | None = None, channel_offset: float | None = None,
               channel_s: float | None = None) -> int:
        """One observation: this frame's detections, the distance (m) travelled since the last
        observation, the vessel's yaw (rad) and, if known, its world position ``xy`` (m; it lets the
        manager triangulate the target, :mod:`rivervln.perception.target_fix`) and the chart's
        distance (m, along the channel) to the next fork ahead (:class:`rivervln.world.chart.ForkChart`;
        inf: none), the lateral offset (m) from its nearest centreline and the channel metres there.
        Returns the active phase index."""
        before, channel_before = self.fork_ahead, self.channel
        self.fork_ahead = fork_ahead if self.config.chart_forks else None
        self.offset, self.channel = channel_offset, channel_s
        self._motion(distance, yaw)
        self._count_bridges(detections)
        self._observe(detections, yaw, xy)
        self.bare_stop.observe(self, before, distance, channel_before)
        c = self.config
        aged = self.age >= c.min_age or (self.phase == Phase.SEARCH and not c.search_min_age)
        need = c.min_positive
        if c.first_look and len(self._trail) == 1 and self.phase == Phase.SEARCH:
            need = 1  # the first observation has no history to outvote it: a target in view at once is found
        if self.index < len(self.plan.phases) - 1 and aged and sum(self.votes) >= need:
            self._advance()
            if self.phase == Phase.SEARCH and c.chain_search:  # the next target may be in this very frame
                self._observe(detections, yaw, xy)
        return self.index

    def stop_fix(self) -> TargetFix | None:
        """The fix the terminal goal is taken from: the near-axis rays' (their box edges', else their box
        centres') where they have one, else the fix."""
        return self.goal_fix if self.goal_fix is not None else self.fix

    def stop_in(self) -> float | None:
        """In a bare stop phase: the metres down the channel (of travel, without a chart) left to where the
        stop is expected (:mod:`rivervln.perception.bare_stop`); None in any other phase or unanchored."""
        if self.phase != Phase.STOP:
            return None
        return self.bare_stop.stop_in(self.odometer, self.channel)

    def _observe(self, detections: list[Detection], yaw: float, xy) -> None:
        """Ground the active step's target in this frame, update its fix, and vote on its predicate."""
        g = self.grounder.ground(self.step, detections, self.bridges_passed)
        self.grounding = g
        if g.visible:
            self.seen, self.since_seen = True, 0.0
        if xy is not None:
            pose = (float(xy[0]), float(xy[1]), float(yaw))
            if g.visible:
                self.locator.add(pose, g.box)
                self.goal_locator.add(pose, g.box)
                self.edge_locator.add(pose, g.box)
            plane = None
            if self._ranges_plane():
                self.plane.add(pose, self.odometer, _openings_under(g, detections) if g.visible else [])
                plane = self.plane.fix(pose) if self.step.phase == Phase.STOP_BEFORE else None
            self.fix = self.locator.fix(pose)
            if plane is not None:
                self.goal_fix = plane  # a bridge's plane from its openings' waterlines
            elif self.step.phase in TERMINAL_PHASES:
                self.goal_fix = self.edge_locator.fix(pose) or self.goal_locator.fix(pose)
            else:
                self.goal_fix = None
        self.votes.append(self._predicate(g, detections))
        self.age += 1

    def _ranges_plane(self) -> bool:
        """Approaching, or stopping before, the bridge that the final stop-before stage names."""
        last = self.plan.phases[-1]
        return (last.phase == Phase.STOP_BEFORE and last.target == "bridge" and self.step.target == "bridge"
                and self.index >= len(self.plan.phases) - 2)

    def _motion(self, distance: float, yaw: float) -> None:
        self.distance += distance
        self.since_seen += distance
        self.odometer += distance
        self._yaw_total += wrap_angle(yaw - self._trail[-1][2]) if self._trail else 0.0
        self._trail.append((self.odometer, self._yaw_total, yaw))

    def turned_over(self, metres: float) -> float:
        """Heading change (rad, + counter-clockwise) over the last ``metres`` of track."""
        if not self._trail:
            return 0.0
        now_d, now_yaw, _ = self._trail[-1]
        past = now_yaw
        for d, y, _ in reversed(self._trail):
            past = y
            if now_d - d >= metres:
                break
        return now_yaw - past

    def _count_bridges(self, detections: list[Detection]) -> None:
        big = any(d.category == "bridge" and d.box_norm[1] <= 0.02 for d in detections)  # deck above the view
        if big:
            self._big_bridge = 1
        elif self._big_bridge:
            self._big_bridge += 1
            if self._big_bridge > 3:  # the bridge that filled the view is gone: passed
                self.bridges_passed += 1
                self._big_bridge = 0

    def _advance(self) -> None:
        same_target = self.plan.phases[self.index + 1].target == self.step.target
        self.index += 1
        self.votes.clear()
        self.age = 0
        self.distance = 0.0
        self._last_range = math.inf
        if not same_target:  # search -> approach -> goal share their target and its sightings
            self.since_seen = math.inf
            self.seen = False
            self.grounder.reset()
            self.locator.reset()
            self.goal_locator.reset()
            self.edge_locator.reset()
            self.plane.reset()
            self.fix = self.goal_fix = None

    def _within_reach(self, g: Grounding) -> bool:
        """A search for the final stop's target, ranged (its fix, else its waterline) within the oracle's
        hidden-target reach: ``search_reach_stop`` before a stop-near target, plus the stop's offset
        before a stop-before target's plane."""
        last = self.plan.phases[-1]
        if last.phase not in (Phase.STOP_NEAR, Phase.STOP_BEFORE) or last.target != self.step.target \
                or any(p.phase in (Phase.PASS, Phase.MANEUVER) for p in self.plan.phases[self.index + 1:]):
            return False
        c = self.config
        reach = c.search_reach_stop + (c.stop_before_offset if last.phase == Phase.STOP_BEFORE else 0.0)
        if self.fix is not None and _agrees(self.fix, g, c.range_agreement):
            return 0.0 < self.fix.forward <= reach
        return stands_in_water(g) and target_range(g) <= reach

    def _fork_within(self, metres: float) -> bool:
        """A search whose stage ends in a maneuver (a sign's), with the chart's fork within ``metres``."""
        if self.fork_ahead is None or self.index + 2 >= len(self.plan.phases):
            return False
        return self.plan.phases[self.index + 2].phase == Phase.MANEUVER and self.fork_ahead <= metres

    def _visible_fraction(self, g: Grounding) -> float:
        """The grounded target's visible pixels as a fraction of the image: its mask's area, or for a
        box-only detection the box's area times its category's typical fill of its box."""
        mask = g.detection.mask_fraction if g.detection is not None else None
        if self.config.search_mask and mask is not None:
            return mask
        return box_area(g.box) * BOX_FILL.get(self.step.target, 0.6)

    def _predicate(self, g: Grounding, detections: list[Detection]) -> bool:
        c, step = self.config, self.step
        phase, area = step.phase, box_area(g.box)
        nxt = self.plan.phases[self.index + 1].phase if self.index + 1 < len(self.plan.phases) else None
        if phase == Phase.SEARCH:
            if g.visible:
                self._last_range = math.hypot(self.fix.forward, self.fix.left) if self.fix else target_range(g)
            elif c.side_exit > 0 and self._last_range <= c.side_exit and _at_side(g.last_box, SIDE_EDGE):
                return True  # out through a side edge close by: beside the vessel (the oracle's rule)
            if self.fix is not None:  # the oracle hidden-target rule fires about abreast of it
                passed_by = not g.visible and self.fix.forward <= 0.0
            else:  # seen too small to count, then left the view at a side edge
                passed_by = self.seen and not g.visible and _at_side(g.last_box, c.edge_margin) \
                    and self.since_seen >= c.search_lost
            given_up = not self.seen and self.distance >= c.unseen_fallback
            return (g.visible and self._visible_fraction(g) >= c.search_area) or passed_by or given_up \
                or self._within_reach(g) or self._fork_within(c.fork_search)
        if phase == Phase.APPROACH:
            if nxt == Phase.PASS:
                if g.visible and step.target != "bridge":
                    self._last_range = waterline_range(g)
                elif 0 < c.pass_missed <= self.since_seen and self._last_range <= 2 * c.pass_waterline:
                    return True  # seen close, then out of view for a while: being passed (off its centre)
                x0, y0, x1, y1 = g.box
                if step.target == "bridge":
                    below = _openings_under(g, detections)  # the pass is through one of them
                    if below and c.pass_waterline > 0:
                        close = min(map(waterline_range, below)) <= c.pass_waterline
                    else:
                        close = y0 <= c.pass_top
                elif c.pass_waterline > 0:  # an opening or a gate stands in the water: range from its waterline
                    close = waterline_range(g) <= c.pass_waterline
                else:
                    close = x1 - x0 >= c.pass_width
                return close and g.visible and abs(_cx(g) - 0.5) <= c.pass_center
            if nxt == Phase.MANEUVER:
                sign = 1.0 if self.plan.phases[self.index + 1].attributes.get("direction") == "left" else -1.0
                if self.fork_ahead is not None:
                    return self.fork_ahead <= c.fork_maneuver  # charted: the oracle's zone itself
                turning = sign * self.turned_over(c.turning_window) >= c.turning
                if self.fix is not None and c.sign_behind > 0:  # the sign stands 12-22 m before the junction
                    return turning or self.fix.forward <= -c.sign_behind
                return turning or (self.seen and not g.visible and self.since_seen >= c.sign_lost)
            if nxt == Phase.STOP_NEAR:
                if self.fix is not None and _agrees(self.fix, g, c.range_agreement):
                    return self.fix.forward <= c.stop_near_ahead  # triangulated: within the oracle's zone
                if g.visible:
                    rng = target_range(g)
                    limit = c.stop_near_waterline if stands_in_water(g) else c.stop_near_range
                    near = (uncut(g) or stands_in_water(g)) and rng <= limit
                    self._near_sightings += rng <= 2 * limit
                    return near
                return self._near_sightings >= 2 and self.since_seen >= c.stop_lost  # one could be a look-alike
            if nxt == Phase.STOP_BEFORE:
                return g.visible and estimated_range(g) <= c.stop_before_range
            return False
        if phase == Phase.PASS:  # disappearance is not enough: also distance travelled in the pass
            gone = not g.visible or area > 0.5
            length = c.gate_pass_distance if step.target == "light_gate" else c.pass_distance
            return self.distance >= length and gone and (self.since_seen >= c.pass_clear or area > 0.5)
        if phase == Phase.MANEUVER:
            sign = 1.0 if step.attributes.get("direction") == "left" else -1.0
            turned = sign * self.turned_over(c.turn_window) >= c.maneuver_heading
            settled = abs(self.turned_over(c.settle_window)) < c.settled
            return self.distance >= c.maneuver_distance and turned and settled
        return False  # stop phases are terminal


SIDE_EDGE = 0.02  # a detected box within this of a side edge touches it (the detector's jitter)
# Typical fraction of a box that the object's pixels fill (a bridge box is mostly sky under the deck,
# a gate box mostly the gap between its posts), to compare box areas with visible-pixel counts: the
# median over the paper-scale build's Train boxes whose object fills 0.3-0.6 % of the image (about the
# search threshold), `python benchmarks/box_fill.py` style; the fit uses neither Val nor Test-Unseen.
BOX_FILL = {"bridge": 0.46, "bridge_opening": 0.99, "light_gate": 0.12, "direction_sign": 0.42, "building": 0.70,
            "house": 0.74, "tower": 0.72, "lighthouse": 0.79, "crane": 0.15, "dock": 0.46, "moored_boat": 0.69,
            "buoy": 0.91, "tree": 0.53, "lamp_post": 0.39, "barrel": 0.93, "rock": 0.72}
def _openings_under(g: Grounding, detections: list[Detection]) -> list[Grounding]:
    """The openings detected within the grounded bridge's box, as groundings (for their waterlines)."""
    # inside the bridge's box: a nearer bridge's openings overlap a far one's box (not openings_of: its
    # farther-bridge rule would move the pass's start; seed 2 Test-Unseen 0.894 without it, 0.895 with it,
    # not measured in closed loop)
    return [Grounding(True, d.box_norm, d.score, detection=d) for d in detections
            if d.category == "bridge_opening" and box_inside(d.box_norm, g.box)]


def _agrees(fix: TargetFix, g: Grounding, factor: float) -> bool:
    """A fix whose range and the box height's range (while the whole target is in view) agree within
    ``factor``: a fix from a few rays at long range can be far off while its covariance still looks small."""
    if not (uncut(g) or stands_in_water(g)):
        return True
    est = target_range(g)
    dist = math.hypot(fix.forward, fix.left)
    return est / factor <= dist <= est * factor


def _at_side(box, margin: float) -> bool:
    """A normalised box within ``margin`` of the image's left or right edge."""
    return box[0] <= margin or box[2] >= 1.0 - margin


def _cx(g: Grounding) -> float:
    return (g.box[0] + g.box[2]) / 2
