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
from dataclasses import dataclass

from rivervln.geometry import wrap_angle
from rivervln.perception import bare_stop as bare
from rivervln.perception.bare_stop import BareStopAnchor, StopAnchor
from rivervln.perception.grounding import Grounding, TargetGrounder, box_area, box_inside
from rivervln.perception.plane_range import PlaneRanger
from rivervln.perception.ranging import estimated_range, stands_in_water, target_range, uncut, waterline_range
from rivervln.perception.target_fix import EdgeLocator, TargetFix, TargetLocator
from rivervln.sensors import Detection
from rivervln.tasks.oracle import HIDDEN_FALLBACK, MANEUVER_BEFORE, SIDE_EXIT_RANGE, STOP_ZONE, VISIBLE_FRACTION
from rivervln.tasks.plan import TERMINAL_PHASES, Phase, PhasePlan

GOAL_BEARING = math.radians(30.0)  # rad off the camera's axis within which a sighting places the stop's goal


@dataclass(frozen=True)
class PhaseManagerConfig:
    """Thresholds of the transition predicates (one home for all of them)."""

    window: int = 8  # observations in the voting window (paper: 8, at its 10 Hz camera)
    min_positive: int = 5  # positive observations needed in the window (paper: 5)
    min_age: int = 15  # observations a phase lasts at least (paper: 15)
    search_min_age: bool = True  # False: search -> approach needs only the votes (its target is the same)
    search_area: float = VISIBLE_FRACTION  # visible fraction of the image that counts as seeing the target
    search_mask: bool = True  # read the visible fraction from the detection's mask where it has one (else box x fill)
    pass_width: float = 0.45  # normalised box width of an opening or gate when its pass begins (several m away)
    pass_top: float = 0.02  # normalised top of a bridge box when its pass begins (the deck leaves the view, ~8 m)
    pass_center: float = 0.3  # |box centre x - 0.5| at most, to begin a pass (the target is ahead)
    pass_waterline: float = 9.0  # m, waterline range to an opening or gate when its pass begins (oracle: 8 m)
    turning: float = math.radians(8)  # rad already turned the instructed way over turning_window: at the fork
    turning_window: float = 8.0  # m
    pass_distance: float = 18.0  # m travelled in a pass under a bridge before it can complete
    gate_pass_distance: float = 14.0  # m, the same between a gate's posts (no deck: the oracle's zone is shorter)
    pass_clear: float = 4.0  # m travelled since the target was last seen, to complete a pass
    pass_missed: float = 4.0  # m out of view after an opening or gate seen within 2 x pass_waterline: passing (0: off)
    sign_behind: float = 9.0  # m the triangulated sign is behind the vessel when the maneuver begins (0: off)
    sign_lost: float = 25.0  # m since a seen sign went out of view: the vessel is near the fork
    maneuver_heading: float = math.radians(30)  # rad turned the instructed way over the last turn_window m
    turn_window: float = 50.0  # m of track over which a maneuver's turn is measured
    settled: float = math.radians(8)  # rad turned over the last settle_window m: the bend is over
    settle_window: float = 8.0  # m (4° over 4 m matches the expert's paths better but ends the policy's
    # own, less even turns mid-bend in closed loop: Val R-Turn SR 0.65 against 0.95, seed 0)
    maneuver_distance: float = 10.0  # m travelled in a maneuver before it can complete
    stop_near_range: float = 25.0  # m, range from box height to a stop-near target when its stop begins (no fix)
    stop_near_waterline: float = 17.0  # m, the same from the waterline of a target in the water (close to the path)
    stop_near_ahead: float = STOP_ZONE  # m ahead of a triangulated stop-near target when its stop begins
    range_agreement: float = 3.0  # a fix is used only while its range is within this factor of the box-height one
    stop_before_range: float = 18.0  # m, estimated range to the target plane ahead for stop-before-target
    stop_lost: float = 3.0  # m since a close stop-near target left the view (it is now beside the vessel)
    unseen_fallback: float = 60.0  # m after which a never-seen search target is given up on (approach)
    edge_margin: float = 0.1  # normalised distance from a side edge where a box leaves the view sideways
    search_lost: float = 16.0  # m since a search target seen too small to count went out of view (it is near)
    # m ahead of a stop-near target where its search ends though it is too small to count (a buoy): the
    # oracle's hidden-target rule ends it 10 m before the 15 m stop zone (not for a pass target or a sign:
    # each counts long before its own reach, and the rule gains nothing there, measured)
    search_reach_stop: float = STOP_ZONE + HIDDEN_FALLBACK
    stop_before_offset: float = 6.5  # m, a stop-before-target's stop point before the plane (the sampler's 5-8 m)
    first_look: bool = True  # the first observation of an episode may end its search alone (the oracle skips a
    # search whose target is in view at the start; no earlier observation can outvote it)
    chain_search: bool = True  # a new search votes on the observation that began it (its target may be in view)
    side_exit: float = SIDE_EXIT_RANGE  # m: a search target lost through a side edge within this range is found
    # the chart's fork (``fork_ahead``, m along the channel to the next fork, where the caller gives it):
    chart_forks: bool = True  # False: the fork only from the sign and the turn, as without a chart
    fork_maneuver: float = MANEUVER_BEFORE  # m before the fork where the maneuver begins (the oracle's zone)
    fork_search: float = MANEUVER_BEFORE + HIDDEN_FALLBACK  # m before it where a sign's search ends (its reach)
    # where a bare stop ends, in m down the channel from the last stage's anchor (the plane of the structure
    # just passed; the fork's junction, from the chart), plus per m of lateral offset from the channel's
    # centreline at that anchor (the way back to mid-channel): fitted on the Train split
    # (rivervln.perception.bare_stop); 0 turns the estimate off (the stop is the prediction's)
    bare_stop_after_pass: float = bare.BARE_STOP_AFTER_PASS
    bare_stop_per_offset: float = bare.BARE_STOP_PER_OFFSET
    bare_stop_after_fork: float = bare.BARE_STOP_AFTER_FORK

    @classmethod
    def per_metre(cls) -> PhaseManagerConfig:
        """The paper's guards rescaled to observations every ~1 m of travel (the dataset's frames):
        its 5-of-8 and 15 observations at a 10 Hz camera span ~1.5 s, i.e. ~3 m at 2 m/s. Search ->
        approach keeps the votes but not the age: it stays on the same target, so no evidence of an
        earlier target can complete it, and a target in view from the start is found at once."""
        return cls(window=3, min_positive=2, min_age=3, search_min_age=False)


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
