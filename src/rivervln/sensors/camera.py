"""The forward camera: intrinsics, mount, projection of world points to pixels and back.

This module is the one owner of camera geometry; the renderer builds its OpenGL matrices here.

Frames:
- world: REP-103, x/y horizontal, z up, metres.
- vessel body: x forward, y left, z up (the vessel pose gives x, y, yaw; the water plane is z = 0).
- camera body: the mount's frame on the vessel: x forward (optical axis), y left, z up.
- pixels: u to the right, v down, origin at the image's top-left corner; pixel (i, j) covers
  u in [i, i + 1), v in [j, j + 1), so its centre is (i + 0.5, j + 0.5).

Paper §III-A: 1280x720 native, 60° vertical / ≈91.5° horizontal field of view, resized to 512x288
for the network (same field of view).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rivervln.errors import ConfigError

MIN_SIDE, MAX_SIDE = 16, 4096  # pixels per image side (every GL 3.3 driver's framebuffers reach 4096)


@dataclass(frozen=True)
class CameraMount:
    """Where the camera sits on the vessel (body frame, m) and how it is tilted (rad, + looks down)."""

    x: float = 0.6
    y: float = 0.0
    z: float = 1.2
    pitch: float = 0.0


NETWORK_SIZE = (512, 288)  # (width, height) px: the images the dataset stores and the policies read
NATIVE_SIZE = (1280, 720)  # (width, height) px: the paper's camera before resizing
VFOV_DEG = 60.0  # degrees, the paper's vertical field of view (every size of the camera has it)


@dataclass(frozen=True)
class CameraModel:
    """A pinhole camera with square pixels and the principal point at the image centre."""

    width: int = NETWORK_SIZE[0]
    height: int = NETWORK_SIZE[1]
    vfov_deg: float = VFOV_DEG
    mount: CameraMount = CameraMount()
    near: float = 0.25  # m, clip planes for rendering
    far: float = 900.0

    def __post_init__(self) -> None:
        if self.width < 8 or self.height < 8:
            raise ConfigError(f"camera size must be at least 8x8 pixels; got {self.width}x{self.height}")
        if not 1.0 < self.vfov_deg < 170.0:
            raise ConfigError(f"vertical field of view must be in (1, 170) degrees; got {self.vfov_deg}")

    @classmethod
    def native(cls, mount: CameraMount | None = None) -> CameraModel:
        """The paper's 1280x720 camera."""
        return cls(*NATIVE_SIZE, VFOV_DEG, mount or CameraMount())

    @classmethod
    def network(cls, mount: CameraMount | None = None) -> CameraModel:
        """The network's 512x288 input, same field of view."""
        return cls(*NETWORK_SIZE, VFOV_DEG, mount or CameraMount())

    @classmethod
    def from_size(cls, size: str, mount: CameraMount | None = None) -> CameraModel:
        """Parse ``"WIDTHxHEIGHT"`` (e.g. ``"512x288"``)."""
        try:
            w, h = (int(v) for v in size.lower().split("x"))
        except ValueError:
            raise ConfigError(f"image size must look like 512x288; got {size!r}") from None
        if not (MIN_SIDE <= w <= MAX_SIDE and MIN_SIDE <= h <= MAX_SIDE):
            raise ConfigError(f"image size {w}x{h}: each side must be {MIN_SIDE} to {MAX_SIDE} pixels "
                              "(the renderer's framebuffer)")
        return cls(w, h, VFOV_DEG, mount or CameraMount())

    # --- intrinsics -----------------------------------------------------------------------
    @property
    def fy(self) -> float:
        return (self.height / 2.0) / math.tan(math.radians(self.vfov_deg) / 2.0)

    @property
    def fx(self) -> float:
        return self.fy

    @property
    def cx(self) -> float:
        return self.width / 2.0

    @property
    def cy(self) -> float:
        return self.height / 2.0

    @property
    def hfov_deg(self) -> float:
        return math.degrees(2.0 * math.atan((self.width / 2.0) / self.fx))

    @property
    def intrinsics(self) -> np.ndarray:
        """The 3x3 matrix K (pixels), for the optical frame x right, y down, z forward."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    # --- extrinsics -----------------------------------------------------------------------
    def camera_pose(self, pose_world) -> tuple[np.ndarray, np.ndarray]:
        """World position (3,) and rotation (3x3, camera-body axes as columns) for a vessel pose."""
        x, y, yaw = (float(v) for v in np.asarray(pose_world, float).reshape(3))
        c, s = math.cos(yaw), math.sin(yaw)
        m = self.mount
        pos = np.array([x + c * m.x - s * m.y, y + s * m.x + c * m.y, m.z])
        cp, sp = math.cos(m.pitch), math.sin(m.pitch)
        yaw_r = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        pitch_r = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])  # + pitch tilts x down
        return pos, yaw_r @ pitch_r

    def world_to_camera(self, pose_world, points_world) -> np.ndarray:
        """World points (..., 3) into the camera-body frame (x forward, y left, z up)."""
        pos, rot = self.camera_pose(pose_world)
        return (np.asarray(points_world, float) - pos) @ rot

    def project(self, pose_world, points_world) -> tuple[np.ndarray, np.ndarray]:
        """Pixels (..., 2) of world points (..., 3) and their depth along the optical axis (m).

        Points behind the camera get depth <= 0 and meaningless pixels; check ``depth > near``.
        """
        pc = self.world_to_camera(pose_world, points_world)
        depth = pc[..., 0]
        safe = np.where(np.abs(depth) < 1e-9, 1e-9, depth)
        u = self.cx - self.fx * pc[..., 1] / safe
        v = self.cy - self.fy * pc[..., 2] / safe
        return np.stack([u, v], -1), depth

    def back_project(self, pose_world, pixels, depth) -> np.ndarray:
        """World points (..., 3) at pixels (..., 2) and optical-axis depth (m)."""
        px = np.asarray(pixels, float)
        d = np.asarray(depth, float)
        pc = np.stack([d, -(px[..., 0] - self.cx) * d / self.fx, -(px[..., 1] - self.cy) * d / self.fy], -1)
        pos, rot = self.camera_pose(pose_world)
        return pc @ rot.T + pos

    def ray_to_water(self, pose_world, pixels) -> np.ndarray:
        """Where the rays through ``pixels`` meet the water plane z = 0 (NaN above the horizon)."""
        pos, rot = self.camera_pose(pose_world)
        px = np.asarray(pixels, float)
        dirs = np.stack([np.ones(px.shape[:-1]), -(px[..., 0] - self.cx) / self.fx,
                         -(px[..., 1] - self.cy) / self.fy], -1) @ rot.T
        dz = dirs[..., 2]
        down = dz < -1e-9
        t = np.where(down, -pos[2] / np.where(down, dz, -1.0), np.nan)
        return pos + dirs * t[..., None]

    # --- OpenGL ---------------------------------------------------------------------------
    def view_matrix(self, pose_world) -> np.ndarray:
        """4x4 world -> OpenGL eye matrix (eye: x right, y up, looking down -z), float32."""
        pos, rot = self.camera_pose(pose_world)
        # eye axes in world: right = -y_cam, up = z_cam, back = -x_cam
        axes = np.stack([-rot[:, 1], rot[:, 2], -rot[:, 0]])
        view = np.eye(4)
        view[:3, :3] = axes
        view[:3, 3] = -axes @ pos
        return view.astype(np.float32)

    def projection_matrix(self) -> np.ndarray:
        """4x4 OpenGL perspective matrix matching these intrinsics, float32."""
        n, f = self.near, self.far
        t = 1.0 / math.tan(math.radians(self.vfov_deg) / 2.0)
        aspect = self.width / self.height
        return np.array([[t / aspect, 0, 0, 0], [0, t, 0, 0],
                         [0, 0, (f + n) / (n - f), 2 * f * n / (n - f)], [0, 0, -1, 0]], dtype=np.float32)

    def bearing_range(self, pose_world, points_world) -> tuple[np.ndarray, np.ndarray]:
        """Bearing (rad, + left of the optical axis) and horizontal range (m) of world points."""
        pc = self.world_to_camera(pose_world, points_world)
        return np.arctan2(pc[..., 1], pc[..., 0]), np.hypot(pc[..., 0], pc[..., 1])
