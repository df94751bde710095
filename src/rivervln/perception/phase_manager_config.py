"""The online phase manager's settings: the thresholds of its transition predicates, in one home.

Distances are metres (of travel, or of range to a target), angles radians, box measures fractions of
the image, counts observations. Each is checked when the config is made: a count outside [1,
MAX_OBSERVATIONS], an angle outside [0, pi], a fraction outside [0, 1] or a distance outside [0,
MAX_METRES], NaN or an infinity is a :class:`ConfigError` naming it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from rivervln.config import check_ranges
from rivervln.errors import ConfigError
from rivervln.perception import bare_stop as bare
from rivervln.tasks.oracle import HIDDEN_FALLBACK, MANEUVER_BEFORE, SIDE_EXIT_RANGE, STOP_ZONE, VISIBLE_FRACTION

MAX_METRES = 10_000.0
MAX_OBSERVATIONS = 10_000
FRACTIONS = {n: (0.0, 1.0) for n in ("search_area", "pass_width", "pass_top", "pass_center", "edge_margin")}
ANGLES = {n: (0.0, math.pi) for n in ("turning", "maneuver_heading", "settled")}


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

    def __post_init__(self) -> None:
        fields = {f.name: f.type for f in dataclasses.fields(self)}
        flags = tuple(n for n, kind in fields.items() if kind == "bool")
        counts = tuple(n for n, kind in fields.items() if kind == "int")
        bounds = {n: FRACTIONS.get(n, ANGLES.get(n, (0.0, MAX_METRES)))
                  for n, kind in fields.items() if kind == "float"}
        check_ranges(self, bounds | {n: (1, MAX_OBSERVATIONS) for n in counts}, flags=flags, integers=counts,
                     where="phase manager config")
        if self.min_positive > self.window:
            raise ConfigError(f"phase manager config: min_positive {self.min_positive} is more than the window's "
                              f"{self.window} observations (no transition could ever happen)")

    @classmethod
    def per_metre(cls) -> PhaseManagerConfig:
        """The paper's guards rescaled to observations every ~1 m of travel (the dataset's frames):
        its 5-of-8 and 15 observations at a 10 Hz camera span ~1.5 s, i.e. ~3 m at 2 m/s. Search ->
        approach keeps the votes but not the age: it stays on the same target, so no evidence of an
        earlier target can complete it, and a target in view from the start is found at once."""
        return cls(window=3, min_positive=2, min_age=3, search_min_age=False)
