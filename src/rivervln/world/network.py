"""Grow the river network: branches of blocks, forks, overlap checks and backtracking.

The trunk grows block by block from the origin; a fork ends a branch with a straight lead-in and
spawns a left and a right child that bend apart. Every new block's water (grown by a land gap)
must stay clear of all earlier blocks except its neighbours at the same junction; when no sample
fits, the generator backtracks by removing the branch's last free block.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely

from rivervln.world.blocks import BLOCKS, FORK_BLOCK, BlockContext, arc_points, fork_params, sample_block_type
from rivervln.world.branch import BlockRecord, Branch, strip_polygon

LAND_GAP = 12.0  # m of land kept between water of non-neighbouring blocks
TRIES_PER_BLOCK = 6
MAX_BACKTRACKS = 16
WIDTH_KNOT_SPACING = 35.0  # m


class RetryLayout(Exception):
    """Internal: this layout attempt is stuck; the caller restarts with the same generator."""


def width_profile(rng: np.random.Generator, length: float, lo: float, hi: float,
                  start: float | None = None, then: float | None = None):
    """A smooth width function w(s) (m) with random knots every WIDTH_KNOT_SPACING m,
    cosine-interpolated; ``start`` and ``then`` fix the first two knots."""
    n = int(math.ceil((length + 80.0) / WIDTH_KNOT_SPACING)) + 2
    knots = rng.uniform(lo, hi, size=n)
    if start is not None:
        knots[0] = start
    if then is not None:
        knots[1] = then
    s_knots = np.arange(n) * WIDTH_KNOT_SPACING

    def w(s):
        s = np.clip(np.asarray(s, float), 0.0, s_knots[-1])
        k = np.minimum((s // WIDTH_KNOT_SPACING).astype(int), n - 2)
        t = (s - s_knots[k]) / WIDTH_KNOT_SPACING
        a = (1 - np.cos(np.pi * t)) / 2
        return knots[k] * (1 - a) + knots[k + 1] * a

    return w


@dataclass
class _Piece:
    branch: int
    index: int
    record: BlockRecord
    n_points: int
    polygon: shapely.Geometry
    fixed: bool


@dataclass
class _Builder:
    id: int
    parent: int | None
    side: str | None
    width: object
    budget: float
    points: list = field(default_factory=list)  # list of (M,2) arrays; first is the start point
    pieces: list = field(default_factory=list)
    heading: float = 0.0
    required: list = field(default_factory=list)  # feature block types this branch must still get

    @property
    def length(self) -> float:
        return self.pieces[-1].record.s_end if self.pieces else 0.0

    def end_pose(self) -> np.ndarray:
        last = self.points[-1][-1]
        return np.array([last[0], last[1], self.heading])


class NetworkGrower:
    """Grows one layout. ``grow()`` returns the branches or raises :class:`RetryLayout`."""

    def __init__(self, rng: np.random.Generator, family_spec: dict, forks: int, total_length: float):
        self.rng = rng
        self.spec = family_spec
        self.forks = forks
        self.total = total_length
        self.builders: list[_Builder] = []
        self.backtracks = 0

    # --- public ----------------------------------------------------------------------------
    def grow(self) -> list[Branch]:
        lo, hi = self.spec["width"]
        trunk_share = {0: (1.0, 1.0), 1: (0.35, 0.5), 2: (0.22, 0.3)}[self.forks]
        trunk_share = self.rng.uniform(*trunk_share)
        trunk_budget = self.total * trunk_share
        trunk = self._new_builder(None, None, self.rng.uniform(lo, hi), trunk_budget,
                                  np.array([0.0, 0.0, float(self.rng.uniform(-math.pi, math.pi))]))
        trunk.required = [str(t) for t in self.rng.permutation(["bridge", "gate"])][: 2 if self.forks < 2 else 1]
        lead = float(self.rng.uniform(20.0, 30.0))
        self._add(trunk, "straight", {"length": lead}, lead, 0.0, fixed=True, exclude=set())
        queue = [(trunk, self.forks)]
        while queue:
            b, forks_left = queue.pop(0)
            self._grow_free(b)
            if forks_left > 0:
                rest = forks_left - 1
                split = int(self.rng.integers(0, 2))
                children = self._fork(b, split if rest > 0 else None)
                for i, child in enumerate(children):
                    queue.append((child, rest if i == split else 0))
        return [self._finish(b) for b in self.builders]

    # --- growth ----------------------------------------------------------------------------
    def _new_builder(self, parent, side, start_width, budget, start_pose, next_width=None) -> _Builder:
        lo, hi = self.spec["width"]
        w = width_profile(self.rng, budget, lo, hi, start=start_width, then=next_width)
        b = _Builder(len(self.builders), parent, side, w, budget)
        b.points.append(np.asarray(start_pose[:2], float)[None, :])
        b.heading = float(start_pose[2])
        self.builders.append(b)
        return b

    def _grow_free(self, b: _Builder) -> None:
        while b.length < b.budget or b.required:
            if not self._try_add_free(b):
                if not b.pieces or b.pieces[-1].fixed or self.backtracks >= MAX_BACKTRACKS:
                    raise RetryLayout(f"branch {b.id} stuck at {b.length:.0f} m")
                self._pop(b)
                self.backtracks += 1

    def _try_add_free(self, b: _Builder) -> bool:
        for _ in range(TRIES_PER_BLOCK):
            left = b.budget - b.length
            if b.required and (self.rng.random() < 0.5 or left < 45.0 * len(b.required)):
                name = b.required[0]
            else:
                name = sample_block_type(self.rng, self.spec["blocks"])
            block = BLOCKS[name]
            ctx = BlockContext(float(b.width(b.length)),
                               float(np.max(b.width(b.length + np.arange(0, 80, 5.0)))), self.spec)
            params = block.sample(self.rng, ctx)
            length, curvature = block.shape(params)
            if self._add(b, name, params, length, curvature, fixed=False, exclude=set()):
                if name in b.required:
                    b.required.remove(name)
                return True
        return False

    def _add(self, b: _Builder, name: str, params: dict, length: float, curvature: float,
             fixed: bool, exclude: set) -> bool:
        start = b.end_pose()
        pts = arc_points(start, length, curvature)
        all_pts = np.concatenate([start[None, :2], pts])
        s0 = b.length
        seg_s = s0 + np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(all_pts, axis=0).T))])
        widths = b.width(seg_s)
        poly = strip_polygon(all_pts, widths)
        if not poly.is_valid:
            return False
        skip = set(exclude)
        if b.pieces:
            skip.add((b.id, b.pieces[-1].index))
        grown = poly.buffer(LAND_GAP, quad_segs=4)
        for other in self.builders:
            for piece in other.pieces:
                if (piece.branch, piece.index) in skip:
                    continue
                if grown.intersects(piece.polygon):
                    return False
        record = BlockRecord(name, float(s0), float(seg_s[-1]), params)
        index = b.pieces[-1].index + 1 if b.pieces else 0
        b.pieces.append(_Piece(b.id, index, record, len(pts), poly, fixed))
        b.points.append(pts)
        b.heading = start[2] + curvature * length
        return True

    def _pop(self, b: _Builder) -> None:
        piece = b.pieces.pop()
        b.points.pop()
        if piece.record.type in ("bridge", "gate", "harbour") and not any(
                p.record.type == piece.record.type for p in b.pieces):
            b.required.insert(0, piece.record.type)
        length, curvature = BLOCKS[piece.record.type].shape(piece.record.params)
        b.heading -= curvature * length

    def _fork(self, parent: _Builder, forking_child: int | None) -> list[_Builder]:
        """Fork ``parent``; ``forking_child`` (0 left, 1 right) forks again and gets no free budget."""
        compact = self.forks > 1
        params = fork_params(self.rng, float(parent.width(parent.length)), self.spec["width"], compact)
        if not self._add(parent, FORK_BLOCK, params, params["lead_in"], 0.0, fixed=True, exclude=set()):
            raise RetryLayout("no room for a fork lead-in")
        parent_last = (parent.id, parent.pieces[-1].index)
        start = parent.end_pose()
        children = []
        remaining = self.total - sum(max(b.length, b.budget) for b in self.builders)
        leaves = 2 if forking_child is None else 3
        for i, side in enumerate(("left", "right")):
            child_budget = 0.0 if i == forking_child else max(50.0 if compact else 70.0, remaining / leaves)
            # A child starts as wide as its parent's end (continuous outer banks) and narrows.
            c = self._new_builder(parent.id, side, float(parent.width(parent.length)), child_budget, start,
                                  next_width=params["child_widths"][i])
            children.append(c)
        siblings = {(children[0].id, 0), (children[0].id, 1), (children[1].id, 0), (children[1].id, 1)}
        for i, c in enumerate(children):
            sign = 1 if i == 0 else -1
            radius, angle = params["radii"][i], params["angles"][i]
            bend = {"radius": radius, "angle": angle, "direction": sign}
            ok = self._add(c, "bend", bend, radius * angle, sign / radius, True, siblings | {parent_last})
            ok = ok and self._add(c, "straight", {"length": params["exit_lengths"][i]},
                                  params["exit_lengths"][i], 0.0, True, siblings | {parent_last})
            if not ok:
                raise RetryLayout("fork branches collide")
        return children

    def _finish(self, b: _Builder) -> Branch:
        pts = np.concatenate(b.points)
        s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
        return Branch(b.id, b.parent, b.side, pts, np.asarray(b.width(s), float),
                      tuple(p.record for p in b.pieces))
