"""A live Foxglove view of closed-loop episodes: ``rivervln demo --foxglove`` and
``rivervln eval closed-loop --foxglove`` (one worker).

A :class:`LiveView` is a Foxglove WebSocket server (``foxglove-sdk``, the Foxglove WebSocket
protocol) on loopback by default, and the :class:`~rivervln.closed_loop.runner.EpisodeWatcher` of the
episodes it is given: open Foxglove, *Open connection* -> ``ws://127.0.0.1:8765``. foxglove-sdk 0.30
speaks only the subprotocol ``foxglove.sdk.v1``; so that clients offering only its older name
``foxglove.websocket.v1`` (Lichtblick, older Foxglove Studio) connect too, the SDK's server listens on
an internal loopback port behind a :class:`~rivervln.evaluation.ws_subprotocol_proxy.SubprotocolProxy`
on the view's host and port, which renames the offer and the server's answer. Channels (Foxglove
schemas; stamps are the episode's time, s):

- ``/camera`` (foxglove.CompressedImage, JPEG, in ``camera_optical``), ``/camera/camera_info``
  (foxglove.CameraCalibration, once per episode) and ``/camera/grounding`` (foxglove.ImageAnnotations:
  the agent's grounded box, none while it grounds nothing);
- ``/map`` (foxglove.CompressedImage, PNG): the top-down map of the episode's world, once per episode;
- ``/tf`` (foxglove.FrameTransforms: ``odom`` -> ``base_link``) and ``/tf_static`` (``map`` -> ``odom``,
  ``base_link`` -> ``camera`` -> ``camera_optical``, once per episode): the frames of the exported
  bags (:mod:`rivervln.evaluation.ros_messages`), so the camera can be placed in a 3D panel;
  ``/path/executed`` and ``/path/predicted`` (foxglove.PosesInFrame in ``map``: the observations so
  far, each decision's W1..W6), ``/path/reference`` (the expert's);
- ``/phase`` (JSON: the agent's phase and its index), ``/instruction`` and ``/outcome`` (JSON).

``speed`` paces the stream to that multiple of real time (None: as fast as the loop runs, 12-25x).

A client that joins late still gets what is sent once per episode: when a client subscribes to one
of ``LATCHED`` (the map, the instruction, the reference, the static frames, the calibration), the
episode's message there is sent again with the next observation (from the episode's thread, never the
server's callback).

Sends never block the episode: the server queues at most ``BACKLOG`` messages per client and drops the
oldest data of one that falls behind. Closing never waits long on a client that connects and never
reads (its unread bytes would hold the server's shutdown forever): after ``STOP_WAIT_S`` the view
shuts down its clients' connections (the proxy's and the server's) and waits as long again, then returns.
"""

from __future__ import annotations

import dataclasses
import math
import os
import socket
import sys
import threading
import time

import numpy as np

from rivervln.data.format import jpeg_bytes
from rivervln.errors import ConfigError
from rivervln.evaluation.ros_messages import BASE, CAMERA, MAP, ODOM, OPTICAL, OPTICAL_ROTATION, camera_matrices
from rivervln.evaluation.ws_subprotocol_proxy import SubprotocolProxy
from rivervln.geometry import polyline_headings, yaw_quaternion
from rivervln.sensors import CameraModel

TOPICS = ("/camera", "/camera/camera_info", "/camera/grounding", "/map", "/tf", "/tf_static", "/path/executed",
          "/path/predicted", "/path/reference", "/phase", "/instruction", "/outcome")
# sent once per episode; again for a client that joins late
LATCHED = ("/map", "/instruction", "/path/reference", "/tf_static", "/camera/camera_info")
BACKLOG = 1024  # messages queued per client (foxglove-sdk drops the oldest data of a client that lags further)
STOP_WAIT_S = 2.0  # how long closing waits for the server to stop, before and after dropping its clients
JSON_SCHEMAS = {
    "/phase": {"type": "object", "properties": {"t": {"type": "number"}, "phase": {"type": ["string", "null"]},
                                                "phase_index": {"type": ["integer", "null"]}}},
    "/instruction": {"type": "object", "properties": {"episode": {"type": "string"}, "text": {"type": "string"}}},
    "/outcome": {"type": "object", "properties": {"episode": {"type": "string"}, "reason": {"type": "string"},
                                                  "stages": {"type": "array"}}},
}


class LiveView:
    """A Foxglove WebSocket server streaming the episodes it watches; a context manager (stops on exit)."""

    def __init__(self, host: str = "127.0.0.1", port: int = 8765, speed: float | None = None,
                 camera: CameraModel | None = None):
        try:
            import foxglove
            from foxglove import channels, messages
        except ImportError:
            raise ConfigError("the live view needs foxglove-sdk: pip install 'rivervln[foxglove]'") from None
        if speed is not None and not speed > 0:
            raise ConfigError(f"the live view's speed is a positive multiple of real time; got {speed}")
        if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
            raise ConfigError(f"the live view's port is an integer in 0-65535 (0: any free port); got {port!r}")
        self.speed = speed
        self.camera_model = camera or CameraModel.network()  # its field of view and mount; the size is the frame's
        self._m = messages  # the Foxglove schemas' message classes
        self.context = foxglove.Context()
        self._latched: dict[str, tuple] = {}  # topic -> (channel, message) of the episode under way
        self._resend: set[str] = set()  # latched topics a client subscribed to since the last observation
        try:  # the port clients connect to is the proxy's
            self.proxy = SubprotocolProxy(host, port)
        except OSError as exc:  # e.g. [Errno 98] Address already in use
            raise ConfigError(f"the live view cannot serve on {host}:{port} ({exc}); is another live view or "
                              "program using that port? Pass --foxglove HOST:PORT with a free port") from None
        try:
            self.server = foxglove.start_server(name="rivervln", host="127.0.0.1", port=0, context=self.context,
                                                message_backlog_size=BACKLOG, server_listener=_Subscriptions(self))
        except RuntimeError as exc:  # foxglove-sdk: "FoxgloveError: Failed to bind port ..."
            self.proxy.close()
            raise ConfigError(f"the live view cannot start its server on a loopback port ({exc})") from None
        # the server cannot say its port while it stops
        self._port, self._server_port, self._closed = self.proxy.port, self.server.port, False
        self.proxy.start(upstream=("127.0.0.1", self._server_port))
        c = self.context
        self.camera = channels.CompressedImageChannel("/camera", context=c)
        self.grounding = channels.ImageAnnotationsChannel("/camera/grounding", context=c)
        self.map = channels.CompressedImageChannel("/map", context=c)
        self.tf = channels.FrameTransformsChannel("/tf", context=c)
        self.tf_static = channels.FrameTransformsChannel("/tf_static", context=c)
        self.camera_info = channels.CameraCalibrationChannel("/camera/camera_info", context=c)
        self.executed = channels.PosesInFrameChannel("/path/executed", context=c)
        self.predicted = channels.PosesInFrameChannel("/path/predicted", context=c)
        self.reference = channels.PosesInFrameChannel("/path/reference", context=c)
        self.json = {topic: foxglove.Channel(topic, schema=schema, context=c) for topic, schema in JSON_SCHEMAS.items()}

    @property
    def port(self) -> int:
        return self._port

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Stop the server and the proxy, waiting at most about 2 x STOP_WAIT_S: a client that does not
        read holds the server's stop until its connection is shut down (then dropped)."""
        if self._closed:
            return
        self._closed = True
        deadline = time.monotonic() + 2 * STOP_WAIT_S
        stopper = threading.Thread(target=self.server.stop, name="foxglove server stop", daemon=True)
        stopper.start()  # the proxy still relays: its clients see the server's goodbye
        stopper.join(STOP_WAIT_S)
        if stopper.is_alive():
            self.proxy.close(wait=0.0)  # the proxy's connections, then the server's side of them
            _drop_clients(self._server_port)
            stopper.join(STOP_WAIT_S)
        self.proxy.close(wait=max(0.1, deadline - time.monotonic()))
        if stopper.is_alive():
            print(f"warning: the live view's server (port {self._port}) did not stop; leaving it to the end of "
                  "the process", file=sys.stderr)

    # EpisodeWatcher
    def started(self, scenario, plan) -> None:
        from rivervln.evaluation.episode_media import world_map_png

        self.episode, self.track = scenario.spec.episode_id, []
        self.wall0 = time.perf_counter()
        self._latched = {
            "/instruction": (self.json["/instruction"], {"episode": self.episode, "text": scenario.instruction}),
            "/map": (self.map, self._m.CompressedImage(timestamp=_stamp(self._m, 0.0), frame_id="map", format="png",
                                                       data=world_map_png(scenario.world, scenario.reference_path))),
            "/path/reference": (self.reference, self._poses(0.0, scenario.reference_path[:, :2])),
            "/tf_static": (self.tf_static, self._static_frames())}
        self._resend.clear()
        for channel, message in self._latched.values():
            channel.log(message)

    def observed(self, obs, report) -> None:
        m, t = self._m, float(obs.t)
        self._pace(t)
        while self._resend:
            topic = self._resend.pop()
            if topic in self._latched:
                channel, message = self._latched[topic]
                channel.log(message)
        x, y, yaw = (float(v) for v in obs.pose)
        self.track.append((x, y))
        h, w = obs.rgb.shape[:2]
        if "/camera/camera_info" not in self._latched:  # the frame's size is known from the first one
            self._latched["/camera/camera_info"] = (self.camera_info, self._calibration(w, h))
            self.camera_info.log(self._latched["/camera/camera_info"][1])
        self.camera.log(m.CompressedImage(timestamp=_stamp(m, t), frame_id=OPTICAL, format="jpeg",
                                          data=jpeg_bytes(obs.rgb)))
        boxes = []
        if report.grounded_box is not None:
            x0, y0, x1, y1 = (float(v) for v in report.grounded_box)
            corners = [m.Point2(x=x0 * w, y=y0 * h), m.Point2(x=x1 * w, y=y0 * h), m.Point2(x=x1 * w, y=y1 * h),
                       m.Point2(x=x0 * w, y=y1 * h)]
            boxes = [m.PointsAnnotation(timestamp=_stamp(m, t), type=m.PointsAnnotationType.LineLoop, points=corners,
                                        outline_color=m.Color(r=0.0, g=1.0, b=0.4, a=1.0), thickness=3.0)]
        self.grounding.log(m.ImageAnnotations(points=boxes))
        self.tf.log(m.FrameTransforms(transforms=[m.FrameTransform(
            timestamp=_stamp(m, t), parent_frame_id=ODOM, child_frame_id=BASE,
            translation=m.Vector3(x=x, y=y, z=0.0), rotation=_quaternion(m, yaw))]))
        self.executed.log(self._poses(t, np.array(self.track)))
        self.json["/phase"].log({"t": t, "phase": report.phase, "phase_index": report.phase_index})

    def decided(self, decision: dict) -> None:
        self.predicted.log(self._poses(float(decision["t"]), np.asarray(decision["waypoints"], float)[:, :2]))

    def ended(self, record) -> None:
        self.json["/outcome"].log({"episode": self.episode, "reason": str(record.outcome.reason),
                                   "stages": [f"{s.kind} {s.status}" for s in record.outcome.stages]})

    def _static_frames(self):
        """map -> odom (the identity: the simulator's odometry does not drift), base_link -> camera (the
        mount; + pitch about y looks down), camera -> camera_optical, as the bags give them."""
        m, mount = self._m, self.camera_model.mount

        def frame(parent, child, xyz, q):
            return m.FrameTransform(timestamp=_stamp(m, 0.0), parent_frame_id=parent, child_frame_id=child,
                                    translation=m.Vector3(x=xyz[0], y=xyz[1], z=xyz[2]),
                                    rotation=m.Quaternion(x=q[0], y=q[1], z=q[2], w=q[3]))

        pitch = (0.0, math.sin(mount.pitch / 2), 0.0, math.cos(mount.pitch / 2))
        return m.FrameTransforms(transforms=[frame(MAP, ODOM, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)),
                                             frame(BASE, CAMERA, (mount.x, mount.y, mount.z), pitch),
                                             frame(CAMERA, OPTICAL, (0.0, 0.0, 0.0), OPTICAL_ROTATION)])

    def _calibration(self, width: int, height: int):
        """The camera model's pinhole at the frame's size, in camera_optical (no distortion)."""
        k, p = camera_matrices(dataclasses.replace(self.camera_model, width=width, height=height))
        return self._m.CameraCalibration(timestamp=_stamp(self._m, 0.0), frame_id=OPTICAL, width=width, height=height,
                                         distortion_model="plumb_bob", D=[0.0] * 5, K=k,
                                         R=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0], P=p)

    def _poses(self, t: float, xy: np.ndarray):
        m = self._m
        heading = polyline_headings(xy) if len(xy) > 1 else np.zeros(len(xy))
        return m.PosesInFrame(timestamp=_stamp(m, t), frame_id="map", poses=[
            m.Pose(position=m.Vector3(x=float(x), y=float(y), z=0.0), orientation=_quaternion(m, float(a)))
            for (x, y), a in zip(xy, heading, strict=True)])

    def _pace(self, t: float) -> None:
        if self.speed is not None:
            ahead = t / self.speed - (time.perf_counter() - self.wall0)
            if ahead > 0:
                time.sleep(ahead)


class _Subscriptions:
    """The server's listener: notes a subscription to a latched topic, for the episode's thread to serve."""

    def __init__(self, view: LiveView):
        self.view = view

    def on_subscribe(self, client, channel) -> None:
        if channel.topic in LATCHED:
            self.view._resend.add(channel.topic)

    def on_unsubscribe(self, client, channel) -> None:
        """Nothing to undo (foxglove-sdk calls it when a client leaves; without it, it prints an error)."""


def _drop_clients(port: int) -> int:
    """Shut down this process's connections accepted on ``port`` (the server's side of each client's
    socket; never the listening one, never this process's own connections to it); returns how many.
    Linux (``/proc/self/fd``); elsewhere none, and closing just stops waiting."""
    try:
        fds = [int(name) for name in os.listdir("/proc/self/fd")]
    except OSError:
        return 0
    dropped = 0
    for fd in fds:
        try:
            dup = os.dup(fd)
        except OSError:
            continue  # closed meanwhile
        try:
            sock = socket.socket(fileno=dup)
        except OSError:
            os.close(dup)  # not a socket
            continue
        try:
            if sock.family in (socket.AF_INET, socket.AF_INET6) and sock.type == socket.SOCK_STREAM \
                    and sock.getsockname()[1] == port:
                sock.getpeername()  # a connection, not the listening socket (OSError there)
                sock.shutdown(socket.SHUT_RDWR)
                dropped += 1
        except OSError:
            pass
        finally:
            sock.close()  # the duplicate only
    return dropped


def _stamp(m, t: float):
    sec = math.floor(t)
    return m.Timestamp(sec=int(sec), nsec=int(round((t - sec) * 1e9)) % 1_000_000_000)


def _quaternion(m, yaw: float):
    x, y, z, w = yaw_quaternion(yaw)
    return m.Quaternion(x=x, y=y, z=z, w=w)
