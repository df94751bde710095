"""The 16 object categories, their colours, and the world families' landmark mixes.

Category names are a contract (docs/architecture.md, Contracts): the phase plan's ``target`` uses exactly these.
"""

from __future__ import annotations

CATEGORIES: tuple[str, ...] = (
    "bridge", "bridge_opening", "direction_sign", "light_gate", "buoy", "building", "house", "tower",
    "lighthouse", "tree", "dock", "moored_boat", "crane", "lamp_post", "barrel", "rock",
)

COLORS: tuple[str, ...] = ("red", "green", "yellow", "blue", "white", "orange", "black")

# Categories whose (category, colour) pair is unique within a world, so "the red building" or
# "the green gate" always names exactly one object.
UNIQUE_COLOR_CATEGORIES: frozenset[str] = frozenset(
    {"bridge", "light_gate", "buoy", "building", "house", "tower", "crane", "moored_boat", "dock"}
)

# Objects that stand in the water and block the vessel (their footprints are obstacles).
IN_WATER_CATEGORIES: frozenset[str] = frozenset(
    {"bridge", "light_gate", "buoy", "dock", "moored_boat", "barrel", "rock"}
)

# Objects that stand on the banks.
BANK_CATEGORIES: tuple[str, ...] = (
    "building", "house", "tower", "lighthouse", "tree", "crane", "lamp_post",
)

# Side names of a bridge opening by count of openings, left to right as seen going downstream.
OPENING_SIDES: dict[int, tuple[str, ...]] = {
    1: ("middle",),
    2: ("left", "right"),
    3: ("left", "middle", "right"),
    4: ("left", "middle", "middle", "right"),
}

FAMILIES: tuple[str, ...] = ("urban", "rural", "industrial")

# Per family: bridge styles, bank landmark weights, the probability table of reach blocks,
# the channel width range (m), and in-water clutter per 100 m of channel.
FAMILY_SPECS: dict[str, dict] = {
    "urban": {
        "bridge_styles": ("arch", "beam"),
        "bank_weights": {"building": 4, "house": 3, "tower": 1, "tree": 2, "lamp_post": 3, "crane": 0.2},
        "blocks": {"straight": 0.2, "bend": 0.25, "bridge": 0.3, "gate": 0.17, "harbour": 0.08},
        "width": (22.0, 45.0),
        "clutter_per_100m": {"buoy": 1.0, "barrel": 0.4, "rock": 0.2},
    },
    "rural": {
        "bridge_styles": ("beam", "arch"),
        "bank_weights": {"tree": 7, "house": 3, "building": 0.6, "tower": 0.4, "lamp_post": 0.6},
        "blocks": {"straight": 0.22, "bend": 0.3, "bridge": 0.25, "gate": 0.16, "harbour": 0.07},
        "width": (20.0, 40.0),
        "clutter_per_100m": {"buoy": 0.7, "barrel": 0.3, "rock": 1.0},
    },
    "industrial": {
        "bridge_styles": ("truss", "beam"),
        "bank_weights": {"building": 3, "crane": 1.5, "tower": 0.8, "lamp_post": 2, "tree": 1.5, "house": 0.5},
        "blocks": {"straight": 0.2, "bend": 0.22, "bridge": 0.26, "gate": 0.16, "harbour": 0.16},
        "width": (26.0, 60.0),
        "clutter_per_100m": {"buoy": 1.0, "barrel": 0.8, "rock": 0.3},
    },
}
