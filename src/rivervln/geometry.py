"""SE(2) geometry: the one place poses, frames and angle wrapping live.

Frames follow ROS REP-103: x forward, y left, yaw counter-clockwise from +x, metres and radians.
A pose is an array ``[x, y, yaw]`` (shape ``(3,)`` or a stack ``(..., 3)``); a pose named
``pose_world`` is the body frame expressed in the world frame. Points are ``(..., 2)`` arrays.

The policy's output format is a sequence of body-frame increments ``(dx, dy, dyaw)``: increment k
is pose k expressed in the frame of pose k-1. Accumulating increments from an anchor gives
waypoints; differencing waypoints gives the increments back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

TWO_PI = 2.0 * math.pi


def wrap_angle(angle):
    """Wrap an angle (rad, scalar or array) into [-pi, pi); a scalar comes back as a float."""
    if isinstance(angle, (float, int)):
        return (float(angle) + math.pi) % TWO_PI - math.pi
    if np.isscalar(angle):
        return (float(angle) + math.pi) % TWO_PI - math.pi
    return (np.asarray(angle, dtype=float) + np.pi) % TWO_PI - np.pi


def angle_diff(a, b):
    """Signed smallest difference ``a - b`` (rad), wrapped into [-pi, pi)."""
    if np.isscalar(a) and np.isscalar(b):
        return wrap_angle(float(a) - float(b))
    return wrap_angle(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))


def _as_poses(poses) -> np.ndarray:
    arr = np.asarray(poses, dtype=float)
    if arr.shape[-1] != 3:
        raise ValueError(f"a pose array must end in 3 values (x, y, yaw); got shape {arr.shape}")
    return arr


def rotation(yaw) -> np.ndarray:
    """2x2 rotation matrix (or stack) taking body-frame vectors into the world frame."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def compose(a_world, b_in_a) -> np.ndarray:
    """Pose composition ``a ⊕ b``: pose b (given in frame a) expressed in a's parent frame."""
    a, b = _as_poses(a_world), _as_poses(b_in_a)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = a[..., 0] + c * b[..., 0] - s * b[..., 1]
    y = a[..., 1] + s * b[..., 0] + c * b[..., 1]
    return np.stack([x, y, wrap_angle(a[..., 2] + b[..., 2])], -1)


def inverse(pose) -> np.ndarray:
    """Inverse pose: if ``pose`` is frame B in frame A, the result is frame A in frame B."""
    p = _as_poses(pose)
    c, s = np.cos(p[..., 2]), np.sin(p[..., 2])
    x = -c * p[..., 0] - s * p[..., 1]
    y = s * p[..., 0] - c * p[..., 1]
    return np.stack([x, y, wrap_angle(-p[..., 2])], -1)


def relative(a_world, b_world) -> np.ndarray:
    """Pose b expressed in the body frame of pose a: ``a⁻¹ ⊕ b``."""
    return compose(inverse(a_world), b_world)


def world_to_body_points(pose_world, points_world) -> np.ndarray:
    """Transform world-frame points ``(..., 2)`` into the body frame of ``pose_world``."""
    p = _as_poses(pose_world)
    pts = np.asarray(points_world, dtype=float)
    dx, dy = pts[..., 0] - p[..., 0], pts[..., 1] - p[..., 1]
    c, s = np.cos(p[..., 2]), np.sin(p[..., 2])
    return np.stack([c * dx + s * dy, -s * dx + c * dy], -1)


def body_to_world_points(pose_world, points_body) -> np.ndarray:
    """Transform body-frame points ``(..., 2)`` of ``pose_world`` into the world frame."""
    p = _as_poses(pose_world)
    pts = np.asarray(points_body, dtype=float)
    c, s = np.cos(p[..., 2]), np.sin(p[..., 2])
    x = p[..., 0] + c * pts[..., 0] - s * pts[..., 1]
    y = p[..., 1] + s * pts[..., 0] + c * pts[..., 1]
    return np.stack([x, y], -1)


def increments_from_poses(poses_world) -> np.ndarray:
    """Body-frame increments between consecutive poses: ``(N, 3) -> (N-1, 3)``.

    Increment k is pose k+1 expressed in the body frame of pose k.
    """
    p = _as_poses(poses_world)
    if p.ndim != 2:
        raise ValueError(f"expected an (N, 3) pose sequence; got shape {p.shape}")
    return relative(p[:-1], p[1:])


def waypoints_from_increments(increments_body, anchor_world=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Accumulate body-frame increments ``(K, 3)`` from an anchor into K waypoints ``(K, 3)``.

    With the default anchor (the identity) the waypoints are in the anchor's body frame;
    pass ``anchor_world`` to get them in the world frame. The anchor itself is not included.
    """
    inc = _as_poses(increments_body)
    if inc.ndim != 2:
        raise ValueError(f"expected (K, 3) increments; got shape {inc.shape}")
    out = np.empty_like(inc)
    current = _as_poses(anchor_world).reshape(3)
    for k in range(inc.shape[0]):
        current = compose(current, inc[k])
        out[k] = current
    return out


def accumulate_increments(increments, xp=np):
    """Waypoints (..., K, 3) in the anchor's frame from increments (..., K, 3), for numpy or torch (``xp``).

    The same composition as :func:`waypoints_from_increments`, written with operations both array
    libraries share, so training losses can differentiate through it. Yaw is left unwrapped.
    """
    x = xp.zeros_like(increments[..., 0, 0])
    y = xp.zeros_like(x)
    yaw = xp.zeros_like(x)
    out = []
    for k in range(increments.shape[-2]):
        dx, dy, dyaw = increments[..., k, 0], increments[..., k, 1], increments[..., k, 2]
        c, s = xp.cos(yaw), xp.sin(yaw)
        x, y, yaw = x + c * dx - s * dy, y + s * dx + c * dy, yaw + dyaw
        out.append(xp.stack([x, y, yaw], -1))
    return xp.stack(out, -2)


def increments_from_waypoints(waypoints, anchor_world=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Inverse of :func:`waypoints_from_increments`: ``(K, 3)`` waypoints -> ``(K, 3)`` increments."""
    wp = _as_poses(waypoints)
    if wp.ndim != 2:
        raise ValueError(f"expected (K, 3) waypoints; got shape {wp.shape}")
    full = np.concatenate([_as_poses(anchor_world).reshape(1, 3), wp], 0)
    return increments_from_poses(full)


def polyline_headings(points) -> np.ndarray:
    """Heading (rad, world frame) at each point of an (N, 2) polyline, by central differences."""
    p = np.asarray(points, dtype=float)
    d = np.empty_like(p)
    d[1:-1] = p[2:] - p[:-2]
    d[0], d[-1] = p[1] - p[0], p[-1] - p[-2]
    return np.arctan2(d[:, 1], d[:, 0])


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of the rotation by ``yaw`` rad about z (counter-clockwise, REP-103)."""
    return 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)


def path_length(points) -> float:
    """Length (m) of a polyline given as ``(N, 2)`` or ``(N, 3)`` (the yaw column is ignored)."""
    pts = np.asarray(points, dtype=float)[:, :2]
    if len(pts) < 2:
        return 0.0
    return float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))


@dataclass(frozen=True)
class Pose2:
    """A single SE(2) pose (x m, y m, yaw rad) for code that prefers named fields."""

    x: float
    y: float
    yaw: float

    @classmethod
    def from_array(cls, arr) -> Pose2:
        a = _as_poses(arr).reshape(3)
        return cls(float(a[0]), float(a[1]), float(wrap_angle(a[2])))

    def as_array(self) -> np.ndarray:
        return np.array([self.x, self.y, self.yaw], dtype=float)

    def compose(self, other: Pose2) -> Pose2:
        return Pose2.from_array(compose(self.as_array(), other.as_array()))

    def inverse(self) -> Pose2:
        return Pose2.from_array(inverse(self.as_array()))
