"""The block registry: reach types a branch is built from, each with a parameter space.

In the spirit of MetaDrive's procedural blocks: a block samples its parameters from a seeded
``numpy.random.Generator`` given the local context (channel width, family), and lays a centerline
piece from a start pose. Feature blocks (bridge, gate, harbour) are straight reaches whose objects
the placement pass puts in later, reading the block's parameters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

MIN_BEND_RADIUS = 30.0  # m, centerline
MIN_OPENING_WIDTH = 5.0  # m
POINT_SPACING = 1.0  # m, upper bound on centerline point spacing


@dataclass(frozen=True)
class BlockContext:
    """What a block may look at when sampling: the channel width (m) at and ahead of its start,
    and the family's spec (see categories.FAMILY_SPECS)."""

    width_here: float
    width_max_ahead: float
    family_spec: dict


class BlockType(Protocol):
    name: str

    def sample(self, rng: np.random.Generator, ctx: BlockContext) -> dict: ...

    def shape(self, params: dict) -> tuple[float, float]:
        """(length m, curvature 1/m, + left) of the block's centerline."""
        ...


def arc_points(start_pose: np.ndarray, length: float, curvature: float) -> np.ndarray:
    """Points (excluding the start) along a constant-curvature arc, at most POINT_SPACING apart."""
    n = max(1, int(math.ceil(length / POINT_SPACING)))
    s = np.arange(1, n + 1) * (length / n)
    x0, y0, h0 = start_pose
    if abs(curvature) < 1e-9:
        return np.stack([x0 + s * math.cos(h0), y0 + s * math.sin(h0)], -1)
    h = h0 + curvature * s
    return np.stack([x0 + (np.sin(h) - math.sin(h0)) / curvature,
                     y0 - (np.cos(h) - math.cos(h0)) / curvature], -1)


class Straight:
    name = "straight"

    def sample(self, rng, ctx):
        return {"length": float(rng.uniform(20.0, 45.0))}

    def shape(self, params):
        return params["length"], 0.0


class Bend:
    name = "bend"

    def sample(self, rng, ctx):
        r_min = max(MIN_BEND_RADIUS, ctx.width_max_ahead / 2.0 + 12.0)
        radius = float(rng.uniform(r_min, max(r_min + 1.0, 110.0)))
        angle = float(rng.uniform(math.radians(20), math.radians(65)))
        angle = min(angle, 70.0 / radius)  # keep the arc under ~70 m
        direction = int(rng.choice([-1, 1]))
        return {"radius": radius, "angle": angle, "direction": direction}

    def shape(self, params):
        return params["radius"] * params["angle"], params["direction"] / params["radius"]


class BridgeReach:
    """A straight reach with a bridge square to the channel at its middle."""

    name = "bridge"

    def sample(self, rng, ctx):
        styles = ctx.family_spec["bridge_styles"]
        style = str(styles[0] if rng.random() < 0.7 else styles[-1])
        pier = {"arch": (1.6, 2.6), "beam": (1.0, 2.0), "truss": (0.9, 1.5)}[style]
        return {
            "length": float(rng.uniform(32.0, 44.0)),
            "openings": int(rng.choice([1, 2, 3, 4], p=[0.1, 0.3, 0.35, 0.25])),
            "style": style,
            "pier_width": float(rng.uniform(*pier)),
            "deck_thickness": float(rng.uniform(3.0, 7.0)),
            "clearance": float(rng.uniform(3.2, 5.0)),
            "opening_weights": rng.uniform(0.85, 1.15, size=4).tolist(),
        }

    def shape(self, params):
        return params["length"], 0.0


class GateReach:
    """A straight reach with one or two coloured light gates across it."""

    name = "gate"

    def sample(self, rng, ctx):
        return {
            "length": float(rng.uniform(30.0, 40.0)),
            "gates": int(rng.choice([1, 2], p=[0.55, 0.45])),
            "passage": float(rng.uniform(6.0, 10.0)),
            "separation": float(rng.uniform(3.0, 6.0)),
            "offset": float(rng.uniform(-0.12, 0.12)),
        }

    def shape(self, params):
        return params["length"], 0.0


class HarbourReach:
    """A straight reach with a dock and moored boats on one bank."""

    name = "harbour"

    def sample(self, rng, ctx):
        return {
            "length": float(rng.uniform(32.0, 45.0)),
            "side": int(rng.choice([-1, 1])),
            "dock_length": float(rng.uniform(8.0, 16.0)),
            "dock_depth": float(rng.uniform(2.5, 4.0)),
            "boats": int(rng.integers(1, 4)),
        }

    def shape(self, params):
        return params["length"], 0.0


FORK_BLOCK = "fork"  # the lead-in to a fork: laid by the network grower, not drawn from the registry

BLOCKS: dict[str, BlockType] = {b.name: b for b in (Straight(), Bend(), BridgeReach(), GateReach(),
                                                     HarbourReach())}


def sample_block_type(rng: np.random.Generator, table: dict[str, float]) -> str:
    """Draw a block name from a probability table (weights need not sum to 1)."""
    names = sorted(table)
    w = np.array([table[n] for n in names], float)
    return str(names[int(rng.choice(len(names), p=w / w.sum()))])


def fork_params(rng: np.random.Generator, parent_width: float, width_range: tuple[float, float],
                compact: bool = False) -> dict:
    """Parameters of a fork: a straight lead-in, then a left and a right branch bending apart.

    ``compact`` shortens the lead-in and exits, for networks with two forks.
    """
    lead, exits = ((20.0, 28.0), (15.0, 25.0)) if compact else ((30.0, 40.0), (30.0, 45.0))
    lo, hi = width_range
    child = [float(np.clip(parent_width * rng.uniform(0.6, 0.85), max(20.0, lo * 0.9), hi)) for _ in "lr"]
    r_min = max(MIN_BEND_RADIUS, parent_width / 2 + 12.0)
    return {
        "lead_in": float(rng.uniform(*lead)),
        "angles": [float(rng.uniform(math.radians(45), math.radians(65))) for _ in "lr"],
        "radii": [float(rng.uniform(r_min, max(r_min + 3.0, 48.0))) for _ in "lr"],
        "child_widths": child,
        "exit_lengths": [float(rng.uniform(*exits)) for _ in "lr"],
    }
