"""Target grounding: from a frame's detections, the one the active phase is about (paper §III-B).

By category and the instruction's attributes: colour; for an opening, its side among the openings
inside its bridge's box (by image position, with the bridge's opening count when known); ordinals
("the second bridge") from how many bridges the phase manager has seen the vessel pass. The result
``Grounding`` is G_t: normalised box, visible flag, confidence, category and attribute ids, and a
short memory of where the target was last seen. No detection gives an explicit "not visible" G_t.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rivervln.sensors import Detection
from rivervln.tasks.plan import DIRECTIONS, SIDES, PlanStep
from rivervln.world.categories import CATEGORIES, COLORS

# G_t's vector ends in these ids (-1: none), each with the size of its vocabulary
GROUNDING_ID_SIZES = (len(CATEGORIES), len(COLORS), max(len(SIDES), len(DIRECTIONS)))

SIDE_BINS = {2: ("left", "right"), 3: ("left", "middle", "right"), 4: ("left", "middle", "middle", "right")}


@dataclass(frozen=True)
class Grounding:
    """G_t. ``box`` is normalised (x0, y0, x1, y1); ``last_box`` and ``since_seen`` (observations) remember
    the last sighting; ``detection`` is the chosen detection itself (None when not visible)."""

    visible: bool
    box: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    confidence: float = 0.0
    category_id: int = -1
    color_id: int = -1
    side_id: int = -1
    last_box: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    since_seen: int = -1  # -1: never seen
    detection: Detection | None = field(default=None, compare=False)

    def for_policy(self) -> Grounding:
        """G_t in the form the policy sees in training and online: no memory of a lost target (training
        draws only visible-or-not, see policies/feature_samples.py), the current box as its own last box."""
        ids = {"category_id": self.category_id, "color_id": self.color_id, "side_id": self.side_id}
        if not self.visible:
            return Grounding(False, **ids)
        return Grounding(True, self.box, self.confidence, last_box=self.box, since_seen=0,
                         detection=self.detection, **ids)

    def policy_vector(self, grounding_memory: bool = False) -> np.ndarray:
        """The vector a policy reads: with ``grounding_memory`` the full one (a lost target's last sighting
        included), else :meth:`for_policy`'s."""
        return (self if grounding_memory else self.for_policy()).vector()

    def vector(self) -> np.ndarray:
        """A fixed-size float vector for the policy: box, visible, confidence, last box, recency, ids."""
        recency = 0.0 if self.since_seen < 0 else 1.0 / (1.0 + self.since_seen)
        return np.array([*self.box, float(self.visible), self.confidence, *self.last_box, recency,
                         self.category_id, self.color_id, self.side_id], np.float32)


GROUNDING_DIM = Grounding(False).vector().size  # numbers in G_t's vector (the ids last)


def _center_x(d: Detection) -> float:
    x0, _, x1, _ = d.box_norm
    return (x0 + x1) / 2


def _side_of(opening: Detection, bridge: Detection | None, count: int | None, openings: list[Detection]) -> str:
    """The side (left/middle/right) of a detected opening among its bridge's openings.

    Openings are ranked left to right. When fewer than the bridge's openings are in view, the bridge
    box's cut image edge says which ones are hidden: a box cut on the right hides right-hand openings.
    """
    order = sorted(openings, key=_center_x)
    n = max(count or len(order), len(order))
    k = order.index(opening)
    if n == 1:
        return "middle"
    left_cut = bridge is None or bridge.box_norm[0] <= 0.01
    right_cut = bridge is None or bridge.box_norm[2] >= 0.99
    if len(order) == n or (right_cut and not left_cut):
        index = k
    elif left_cut and not right_cut:
        index = n - len(order) + k
    elif bridge is not None:  # cut on both sides or neither: fall back to the position inside the bridge box
        bx0, _, bx1, _ = bridge.box_norm
        index = int(np.clip((_center_x(opening) - bx0) / max(bx1 - bx0, 1e-6) * n, 0, n - 1))
    else:
        index = k
    bins = SIDE_BINS.get(n, SIDE_BINS[3] if n > 4 else ("left", "right"))
    return bins[min(index, len(bins) - 1)]


def step_ids(step: PlanStep) -> dict:
    """The ids G_t carries for a plan step: category, colour, and side (or a turn's direction)."""
    a = step.attributes
    return dict(category_id=CATEGORIES.index(step.target) if step.target else -1,
                color_id=COLORS.index(a["color"]) if "color" in a else -1,
                side_id=(SIDES.index(a["side"]) if "side" in a else
                         DIRECTIONS.index(a["direction"]) if "direction" in a else -1))


class TargetGrounder:
    """Chooses the active target among detections; remembers its last sighting."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.last_box, self.since_seen = (0.0, 0.0, 0.0, 0.0), -1
        self.peak_box = (0.0, 0.0, 0.0, 0.0)  # the largest confirmed sighting of this target so far
        self.streak = 0  # consecutive sightings, each overlapping the one before (a confirmed track)

    def ground(self, step: PlanStep, detections: list[Detection], bridges_passed: int = 0) -> Grounding:
        chosen = self.choose(step, detections, bridges_passed)
        recent = 0 <= self.since_seen < TRACK_GAP and step.target is not None
        confirmed = recent and self.streak >= CONFIRM
        if chosen is not None and ((confirmed and (_jumped_away(self.last_box, chosen.box_norm)
                                                   or _jumped_aside(self.last_box, chosen.box_norm)))
                                   or (box_area(self.peak_box) >= PEAK_AREA and _jumped_away(self.peak_box,
                                                                                          chosen.box_norm))):
            chosen = None  # a far look-alike, not the target that filled the view before
        if chosen is None and recent:
            chosen = _track(self.last_box, [d for d in detections if d.category == step.target])
        if self.since_seen >= 0:
            self.since_seen += 1
        ids = step_ids(step)
        if chosen is None:
            return Grounding(False, last_box=self.last_box, since_seen=self.since_seen, **ids)
        follows = self.since_seen >= 0 and _iou(self.last_box, chosen.box_norm) > 0.0
        self.streak = self.streak + 1 if follows else 1
        self.last_box, self.since_seen = chosen.box_norm, 0
        if self.streak >= CONFIRM and box_area(chosen.box_norm) > box_area(self.peak_box):
            self.peak_box = chosen.box_norm
        return Grounding(True, chosen.box_norm, chosen.score, last_box=self.last_box, since_seen=0,
                         detection=chosen, **ids)

    @staticmethod
    def choose(step: PlanStep, detections: list[Detection], bridges_passed: int = 0) -> Detection | None:
        if step.target is None:
            return None
        a = step.attributes
        if step.target == "bridge_opening":
            return _choose_opening(a, detections, bridges_passed)
        cands = [d for d in detections if d.category == step.target]
        if "color" in a:
            cands = [d for d in cands if d.attributes.get("color") == a["color"]]
        if step.target == "bridge":
            cands = _bridge_by_reference(cands, a, bridges_passed, detections)
        return max(cands, key=lambda d: (d.area_norm * d.score)) if cands else None


TRACK_GAP = 3  # observations a lost target may be re-found by overlap with its last box
TRACK_IOU = 0.3


def _iou(a, b) -> float:
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


SHRINK = 0.25  # a target seen a moment ago cannot come back at under this fraction of its box area
CONFIRM = 2  # sightings in a row that make a track (one false detection is not the target's peak)
PEAK_AREA = 0.05  # once a target's box has covered this much of the image, a far look-alike is not it


def box_area(b) -> float:
    """Area of a normalised (x0, y0, x1, y1) box, as a fraction of the image."""
    return max(0.0, b[2] - b[0]) * max(0.0, b[3] - b[1])


def _jumped_away(last_box, box) -> bool:
    return box_area(box) < SHRINK * box_area(last_box) and _iou(last_box, box) < TRACK_IOU


JUMP_X = 0.15  # normalised: a tracked target's box does not leap this far sideways between observations


def _jumped_aside(last_box, box) -> bool:
    """A box that does not overlap the target's last one and sits far to its side is another object
    (the opening next to it, when the side ranking slips as the bridge fills the view)."""
    return _iou(last_box, box) == 0.0 and abs((box[0] + box[2]) - (last_box[0] + last_box[2])) / 2 > JUMP_X


def _track(last_box, candidates: list[Detection]) -> Detection | None:
    """The candidate that overlaps the target's last box (the same object, close up or half hidden)."""
    best = max(candidates, key=lambda d: _iou(last_box, d.box_norm), default=None)
    return best if best is not None and _iou(last_box, best.box_norm) >= TRACK_IOU else None


INSIDE_MARGIN = 0.02  # normalised: detector jitter between a bridge's box and its openings


def box_inside(box, outer, m: float = INSIDE_MARGIN) -> bool:
    """Normalised ``box`` lies within ``outer``'s width and below its top (up to ``m`` of jitter): where an
    opening of that bridge can be (its bottom may reach below a box drawn around the deck)."""
    return outer[0] - m <= box[0] and box[2] <= outer[2] + m and outer[1] - m <= box[1]


DECK_BELOW = 0.8  # an opening's box is at most this fraction of its bridge box's height (the deck above it)


def _height(box) -> float:
    return box[3] - box[1]


def openings_of(bridge: Detection, detections: list[Detection]) -> list[Detection]:
    """The detected openings of ``bridge``: inside its box and not an opening of a smaller bridge box
    within it (a farther bridge seen through or beside the nearer one's openings, whose own openings
    sit inside both boxes). An opening of a bridge is lower than the bridge's box, by its deck."""
    inner = [d.box_norm for d in detections if d.category == "bridge" and d is not bridge
             and box_area(d.box_norm) < box_area(bridge.box_norm)]
    return [d for d in detections if d.category == "bridge_opening" and box_inside(d.box_norm, bridge.box_norm)
            and not any(box_inside(d.box_norm, b) and _height(d.box_norm) <= DECK_BELOW * _height(b) for b in inner)]


def _openings_in(bridge: Detection, detections: list[Detection]) -> int:
    return len(openings_of(bridge, detections))


def _bridge_by_reference(bridges: list[Detection], a: dict, bridges_passed: int,
                         detections: list[Detection] = ()) -> list[Detection]:
    if "count" in a and len(bridges) > 1:  # "the three-arched bridge": the one showing three openings
        matching = [b for b in bridges if _openings_in(b, detections) == a["count"]]
        if matching:
            return matching
    if "ordinal" in a:
        k = a["ordinal"] - bridges_passed - 1  # 0: the next bridge ahead, the largest in view
        order = sorted(bridges, key=lambda d: -d.area_norm)
        return [order[k]] if 0 <= k < len(order) else []
    return bridges


def _choose_opening(a: dict, detections: list[Detection], bridges_passed: int) -> Detection | None:
    bridges = [d for d in detections if d.category == "bridge"]
    if "color" in a:
        bridges = [d for d in bridges if d.attributes.get("color") == a["color"]]
    bridges = _bridge_by_reference(bridges, a, bridges_passed, detections)
    bridge = max(bridges, key=lambda d: d.area_norm) if bridges else None
    openings = [d for d in detections if d.category == "bridge_opening"]
    if bridge is not None:  # inside the bridge's box: a nearer bridge's opening can sit in front of it
        openings = openings_of(bridge, detections)
    elif "color" in a or "ordinal" in a:
        return None  # the named bridge is not in view: its openings cannot be told apart
    if not openings:
        return None
    side = a.get("side")
    if side is None:
        return max(openings, key=lambda d: d.area_norm)
    matching = [o for o in openings if _side_of(o, bridge, a.get("count"), openings) == side]
    return max(matching, key=lambda d: d.area_norm) if matching else None
