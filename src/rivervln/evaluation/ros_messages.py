"""The ROS 2 messages of an exported bag, built from a ``rosbags`` type store (Humble's definitions).

Frames (REP-105's chain, REP-103's axes): ``map`` the world (x, y horizontal, z up) -> ``odom`` (the
same as ``map``: the simulator's odometry does not drift, so map -> odom is the identity, published
once on ``/tf_static``) -> ``base_link`` the vessel (x forward, y left, z up; odom -> base_link on
``/tf``) -> ``camera`` the forward camera on its mount (x along the optical axis, y left, z up; the
camera model's mount offset and pitch, on ``/tf_static``) -> ``camera_optical`` (REP-103's
``_optical`` suffix frame: z forward, x right, y down, the frame sensor_msgs/Image and CameraInfo are
given in; a fixed rotation of ``camera``, on ``/tf_static``).

CameraInfo follows sensor_msgs/CameraInfo's definition: ``plumb_bob`` with five zero distortion
coefficients (the renderer is an ideal pinhole), K and P from the camera model's horizontal field of
view with square pixels, R the identity. Pixel coordinates there are OpenCV's (the centre of the
top-left pixel at (0, 0)), so the principal point is the camera model's image centre less half a pixel
(the model's pixel (i, j) covers [i, i + 1) x [j, j + 1)).

Every header's stamp is the nanosecond its message is logged at (one time base: ``stamp_ns``).
"""

from __future__ import annotations

import math

import numpy as np

from rivervln.geometry import polyline_headings, yaw_quaternion
from rivervln.sensors.camera import CameraModel

MAP, ODOM, BASE, CAMERA, OPTICAL = "map", "odom", "base_link", "camera", "camera_optical"
# camera -> camera_optical: the optical axes in the camera frame are x_opt = -y, y_opt = -z, z_opt = +x,
# the rotation matrix [[0, 0, 1], [-1, 0, 0], [0, -1, 0]]; as a quaternion (x, y, z, w):
OPTICAL_ROTATION = (-0.5, 0.5, -0.5, 0.5)


def camera_matrices(camera: CameraModel) -> tuple[list[float], list[float]]:
    """(K row-major 3x3, P row-major 3x4) of ``camera`` in OpenCV's pixel convention."""
    fx = (camera.width / 2.0) / math.tan(math.radians(camera.hfov_deg) / 2.0)
    fy = fx  # square pixels
    cx, cy = camera.width / 2.0 - 0.5, camera.height / 2.0 - 0.5
    return [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0], [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0]


class Messages:
    """Builders of the bag's messages from the type store ``ts``."""

    def __init__(self, ts):
        self.T = ts.types

    def header(self, ns: int, frame: str):
        T = self.T
        sec, nanosec = divmod(int(ns), 1_000_000_000)
        return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec),
                                        frame_id=frame)

    def quaternion(self, x: float, y: float, z: float, w: float):
        return self.T["geometry_msgs/msg/Quaternion"](x=float(x), y=float(y), z=float(z), w=float(w))

    def vector(self, x: float, y: float, z: float):
        return self.T["geometry_msgs/msg/Vector3"](x=float(x), y=float(y), z=float(z))

    def pose(self, x: float, y: float, yaw: float):
        T = self.T
        return T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=0.0),
                                           orientation=self.quaternion(*yaw_quaternion(yaw)))

    def path(self, ns: int, xy: np.ndarray, yaws=None):
        T = self.T
        if yaws is None:
            yaws = polyline_headings(xy) if len(xy) > 1 else np.zeros(len(xy))
        return T["nav_msgs/msg/Path"](header=self.header(ns, MAP), poses=[
            T["geometry_msgs/msg/PoseStamped"](header=self.header(ns, MAP), pose=self.pose(x, y, a))
            for (x, y), a in zip(xy, yaws, strict=True)])

    def odometry(self, ns: int, x, y, yaw, u, v, r):
        """The pose in ``odom`` and the body-frame twist of ``base_link`` (nav_msgs/Odometry's convention)."""
        T = self.T
        cov = np.zeros(36)
        return T["nav_msgs/msg/Odometry"](
            header=self.header(ns, ODOM), child_frame_id=BASE,
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=self.pose(x, y, yaw), covariance=cov),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=T["geometry_msgs/msg/Twist"](
                linear=self.vector(u, v, 0.0), angular=self.vector(0.0, 0.0, r)), covariance=cov))

    def transform(self, ns: int, parent: str, child: str, xyz, quaternion):
        T = self.T
        return T["geometry_msgs/msg/TransformStamped"](
            header=self.header(ns, parent), child_frame_id=child,
            transform=T["geometry_msgs/msg/Transform"](translation=self.vector(*xyz),
                                                       rotation=self.quaternion(*quaternion)))

    def tf(self, ns: int, x: float, y: float, yaw: float):
        """odom -> base_link at the vessel's pose."""
        return self.T["tf2_msgs/msg/TFMessage"](transforms=[
            self.transform(ns, ODOM, BASE, (x, y, 0.0), yaw_quaternion(yaw))])

    def tf_static(self, ns: int, camera: CameraModel):
        """map -> odom (identity), base_link -> camera (the mount), camera -> camera_optical."""
        m = camera.mount
        pitch = (0.0, math.sin(m.pitch / 2), 0.0, math.cos(m.pitch / 2))  # + pitch about y looks down
        return self.T["tf2_msgs/msg/TFMessage"](transforms=[
            self.transform(ns, MAP, ODOM, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)),
            self.transform(ns, BASE, CAMERA, (m.x, m.y, m.z), pitch),
            self.transform(ns, CAMERA, OPTICAL, (0.0, 0.0, 0.0), OPTICAL_ROTATION)])

    def camera_info(self, ns: int, camera: CameraModel):
        T = self.T
        k, p = camera_matrices(camera)
        return T["sensor_msgs/msg/CameraInfo"](
            header=self.header(ns, OPTICAL), height=camera.height, width=camera.width, distortion_model="plumb_bob",
            d=np.zeros(5), k=np.asarray(k), r=np.eye(3).reshape(-1), p=np.asarray(p), binning_x=0, binning_y=0,
            roi=T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False))

    def image(self, ns: int, jpeg: bytes):
        return self.T["sensor_msgs/msg/CompressedImage"](header=self.header(ns, OPTICAL), format="jpeg",
                                                          data=np.frombuffer(jpeg, np.uint8))

    def string(self, text: str):
        return self.T["std_msgs/msg/String"](data=str(text))

    def box_marker(self, ns: int, box):
        """The target's box as an image polygon (pixels), or a removal while there is none."""
        T = self.T
        marker = T["visualization_msgs/msg/ImageMarker"]
        point, color = T["geometry_msgs/msg/Point"], T["std_msgs/msg/ColorRGBA"]
        green, clear = color(r=0.0, g=1.0, b=0.4, a=1.0), color(r=0.0, g=0.0, b=0.0, a=0.0)
        none = T["builtin_interfaces/msg/Duration"](sec=0, nanosec=0)
        header = self.header(ns, OPTICAL)
        if box is None:
            return marker(header=header, ns="grounding", id=0, type=marker.POLYGON, action=marker.REMOVE,
                          position=point(x=0.0, y=0.0, z=0.0), scale=2.0, outline_color=green, filled=0,
                          fill_color=clear, lifetime=none, points=[], outline_colors=[])
        x0, y0, x1, y1 = (float(v) for v in box)
        corners = [point(x=x0, y=y0, z=0.0), point(x=x1, y=y0, z=0.0), point(x=x1, y=y1, z=0.0),
                   point(x=x0, y=y1, z=0.0)]
        return marker(header=header, ns="grounding", id=0, type=marker.POLYGON, action=marker.ADD,
                      position=point(x=(x0 + x1) / 2, y=(y0 + y1) / 2, z=0.0), scale=2.0, outline_color=green,
                      filled=0, fill_color=clear, lifetime=none, points=corners, outline_colors=[])
