"""Where the grounded target is: bearing-only triangulation from the vessel's own track.

A detection's horizontal box centre gives the target's bearing from the camera (pixel-accurate); its
box height gives a range only through a guessed object height (±30 % or worse, and wrong when the
top leaves the view). As the vessel moves, the bearings to a fixed landmark from different points of
its track intersect: the least-squares point of those rays (each weighted by its bearing noise) is
the target's position, as a robot localises a landmark from bearings and odometry. The fix is
trusted once the rays span at least ``min_spread`` rad of bearing and its standard deviation along
the line of sight is under ``rel_std`` of the range (+1 m), so it is well conditioned; boxes
cut by the image's left or right edge are skipped (their centre is not the object's), and so are
rays more than ``max_bearing`` off the camera's axis where one is given (a large building seen that
far to the side shows its box centre well off its own: on the Train split of seed 0, 30° puts the
stop-near goals inside the 5 m zone for 98 % of the routes with a fix, against 84 % without the limit).

Frames: world REP-103 (x, y m; yaw rad counter-clockwise); a fix is reported in the body frame of a
given vessel pose (forward m, left m). The camera model is :class:`rivervln.sensors.CameraModel`
(its mount offset and horizontal field of view).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rivervln.geometry import body_to_world_points, world_to_body_points
from rivervln.perception.grounding import GROUNDING_ID_SIZES, Grounding
from rivervln.sensors import CameraModel

EDGE = 0.005  # normalised x within this of the image edge: the box is cut, its centre is biased
MAX_RAYS = 60  # newest rays kept (one per observation, ~60 m of track)


@dataclass(frozen=True)
class TargetFix:
    """The target's estimated position in a vessel pose's body frame (``forward``, ``left`` m), the
    bearing ``spread`` (rad) of the rays it rests on, their count ``rays``, and the same position in
    the world frame (``world`` x, y m)."""

    forward: float
    left: float
    spread: float
    rays: int
    world: tuple[float, float] | None = None

    def vector(self, scale: float = 30.0) -> np.ndarray:
        """(forward, left) / ``scale`` clipped to ±4, and 1 (a fix): the policy's three numbers."""
        return np.array([*np.clip([self.forward / scale, self.left / scale], -4.0, 4.0), 1.0], np.float32)


NO_FIX_VECTOR = np.zeros(3, np.float32)  # the policy's three numbers without a fix
FIX_SIZE = NO_FIX_VECTOR.size


def with_fix(grounding_vector: np.ndarray, fix: TargetFix | np.ndarray | None,
             n_ids: int = len(GROUNDING_ID_SIZES)) -> np.ndarray:
    """G_t's vector with the fix's three numbers (or a ready :meth:`TargetFix.vector`) inserted before its
    ``n_ids`` trailing ids (which the policy embeds), as a policy with ``target_fix`` reads it."""
    v = np.asarray(grounding_vector, np.float32)
    numbers = NO_FIX_VECTOR if fix is None else fix.vector() if isinstance(fix, TargetFix) else fix
    return np.concatenate([v[:-n_ids], np.asarray(numbers, np.float32), v[-n_ids:]])


def policy_grounding(grounding: Grounding, fix: TargetFix | None, grounding_memory: bool,
                     target_fix: bool) -> np.ndarray:
    """G_t in a policy's form: the grounding's vector (its target's last sighting kept with
    ``grounding_memory``) and, with ``target_fix``, the target's fix inserted (:func:`with_fix`)."""
    g = grounding.policy_vector(grounding_memory)
    return with_fix(g, fix) if target_fix else g


class TargetLocator:
    """Collects one bearing ray per observation of the grounded target; :meth:`fix` intersects them."""

    def __init__(self, camera: CameraModel | None = None, min_spread: float = math.radians(3.0),
                 max_range: float = 250.0, rel_std: float = 0.15, max_bearing: float | None = None):
        self.camera = camera or CameraModel.network()
        self.min_spread, self.max_range, self.rel_std = float(min_spread), float(max_range), float(rel_std)
        self._max_offset = math.inf if max_bearing is None else math.tan(max_bearing)
        self._tan_per_x = self.camera.width / self.camera.fx  # tan(bearing) per unit of normalised x
        self.reset()

    def reset(self) -> None:
        self._origins: list[np.ndarray] = []
        self._bearings: list[float] = []
        self._sigmas: list[float] = []
        self._solved: tuple[np.ndarray, float] | None = None  # (world point, spread) of the current rays
        self._stale = False  # the rays changed since _solved

    def add(self, pose, box_norm) -> None:
        """One sighting: the vessel ``pose`` (world x, y, yaw) and the target's normalised box."""
        x0, _, x1, _ = box_norm
        if x0 <= EDGE or x1 >= 1.0 - EDGE or x1 <= x0:
            return
        pose = np.asarray(pose, float)[:3]
        m = self.camera.mount
        origin = body_to_world_points(pose, np.array([[m.x, m.y]]))[0]
        yaw = float(pose[2])
        offset = (0.5 - (x0 + x1) / 2) * self._tan_per_x
        if abs(offset) > self._max_offset:
            return
        self._origins.append(origin)
        self._bearings.append(yaw + math.atan(offset))
        # centre noise ~ a few % of the box width (detector jitter, the object's shape), in rad
        self._sigmas.append((0.04 * (x1 - x0) + 0.002) * self._tan_per_x / (1.0 + offset * offset))
        if len(self._bearings) > MAX_RAYS:
            del self._origins[0], self._bearings[0], self._sigmas[0]
        self._stale = True

    def fix(self, pose) -> TargetFix | None:
        """The target's position in ``pose``'s body frame, or None while the rays are too few, too
        parallel, or meet behind the camera or beyond ``max_range``. The rays are solved once per new
        sighting; between sightings only the frame changes."""
        if self._stale:
            self._solved, self._stale = self._solve(), False
        if self._solved is None:
            return None
        point, spread = self._solved
        fwd, left = world_to_body_points(np.asarray(pose, float)[:3], point[None])[0]
        return TargetFix(float(fwd), float(left), spread, len(self._bearings), (float(point[0]), float(point[1])))

    def _solve(self) -> tuple[np.ndarray, float] | None:
        """The rays' weighted least-squares meeting point (world, m) and their bearing spread (rad)."""
        if len(self._bearings) < 3:
            return None
        b = np.unwrap(np.array(self._bearings))
        spread = float(b.max() - b.min())
        if spread < self.min_spread:
            return None
        p = np.array(self._origins)
        u = np.stack([np.cos(b), np.sin(b)], 1)
        sigma = np.array(self._sigmas)
        keep = np.ones(len(b), bool)
        point = None
        for _ in range(3):  # reweight by each ray's range (a bearing error is range x angle across it)
            rng = np.ones(len(b)) if point is None else np.maximum(np.hypot(*(point - p).T), 1.0)
            solved = _intersect(p[keep], u[keep], 1.0 / (sigma[keep] * rng[keep]) ** 2)
            if solved is None:
                return None
            point, cov = solved
            resid = np.abs((point - p)[:, 0] * u[:, 1] - (point - p)[:, 1] * u[:, 0]) / (sigma * rng)
            keep = resid <= max(3.0, 3.0 * float(np.median(resid)))  # a confused or false detection's ray drops
            if keep.sum() < 3:
                return None
        dof = int(keep.sum()) - 2
        if dof > 0:  # rays that disagree more than their assumed noise (a box changing shape) widen the fix
            cov = cov * max(1.0, float(np.sum(resid[keep] ** 2)) / dof)
        ahead = np.einsum("ij,ij->i", point - p, u)
        to_point = point - p[-1]
        dist = float(np.hypot(*to_point))
        if not (ahead[keep] > 0).all() or dist > self.max_range:  # every sighting looked toward it
            return None
        e = to_point / max(dist, 1e-9)
        if math.sqrt(float(e @ cov @ e)) > self.rel_std * dist + 1.0:  # too uncertain along the line of sight
            return None
        return point, spread


def _intersect(p: np.ndarray, u: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The point minimising the weighted squared perpendicular distances to rays ``p + t u``, and its
    covariance (m², with ``w`` the inverse variances of those distances)."""
    n = np.stack([-u[:, 1], u[:, 0]], 1)
    a = np.einsum("i,ij,ik->jk", w, n, n)
    rhs = np.einsum("i,ij,ik,ik->j", w, n, n, p)
    if np.linalg.cond(a) > 1e6:
        return None
    return np.linalg.solve(a, rhs), np.linalg.inv(a)


class EdgeLocator:
    """The target's centre as the midpoint of its box's two side edges, each triangulated on its own.

    A box's centre is not the object's: a house or building seen from upstream shows its river-side
    facade and the face toward the vessel, so the box centre sits toward the vessel and the rays meet
    upstream of the building's centre. Its two side edges are two corners of the footprint that stay
    the same corners while the vessel approaches (the river-side downstream corner and the landward
    upstream one): each triangulates cleanly, and for a rectangle the two are diagonal, so their midpoint
    is the centre. Measured on the closed-loop stop-near episodes of seeds 0-2 (92 fixes of bank
    landmarks): the goal within 4 m of the zone's anchor for 0.61 of building fixes against 0.39 from
    the box centre, 0.70 against 0.65 over all. ``max_bearing`` as :class:`TargetLocator`'s."""

    def __init__(self, camera: CameraModel | None = None, max_bearing: float | None = None):
        self.left = TargetLocator(camera, max_bearing=max_bearing)
        self.right = TargetLocator(camera, max_bearing=max_bearing)

    def reset(self) -> None:
        self.left.reset()
        self.right.reset()

    def add(self, pose, box_norm) -> None:
        x0, y0, x1, y1 = box_norm
        if x0 <= EDGE or x1 >= 1.0 - EDGE or x1 <= x0:
            return  # a cut box: one of its edges is the image's
        half = 0.01 * (x1 - x0)  # a sliver around each edge: its centre is the edge, its noise the edge's
        self.left.add(pose, (x0 - half, y0, x0 + half, y1))
        self.right.add(pose, (x1 - half, y0, x1 + half, y1))

    def fix(self, pose) -> TargetFix | None:
        a, b = self.left.fix(pose), self.right.fix(pose)
        if a is None or b is None:
            return None
        world = ((a.world[0] + b.world[0]) / 2, (a.world[1] + b.world[1]) / 2)
        return TargetFix((a.forward + b.forward) / 2, (a.left + b.left) / 2, min(a.spread, b.spread),
                         min(a.rays, b.rays), world)
