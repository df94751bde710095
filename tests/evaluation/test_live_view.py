"""The live Foxglove view: a WebSocket client (the Foxglove WebSocket protocol, subprotocol foxglove.sdk.v1) connects,
sees the channels advertised, subscribes and receives an episode's messages as it runs."""

import json
import struct
import threading
import time

import pytest

from rivervln.closed_loop import ClosedLoopConfig, EpisodeSpec, Scenario, run_episode
from rivervln.closed_loop.agent import StraightAgent
from rivervln.data import RouteSpec
from rivervln.errors import ConfigError
from rivervln.evaluation.live_view import TOPICS, LiveView
from rivervln.sensors import Renderer

SPEC = EpisodeSpec(RouteSpec(0, "val", 2, "left", ("urban", "rural"), "train"), 0, 2)


def _client(port: int, got: dict, ready: threading.Event, done: threading.Event):
    from websockets.sync.client import connect

    with connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"], open_timeout=10) as ws:
        channels = {}
        while len(channels) < len(TOPICS):
            msg = ws.recv(timeout=10)
            if isinstance(msg, str) and json.loads(msg)["op"] == "advertise":
                channels |= {c["topic"]: c for c in json.loads(msg)["channels"]}
        got["channels"] = channels
        ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": i, "channelId": c["id"]} for i, c in enumerate(channels.values())]}))
        by_id = dict(enumerate(channels))
        ready.set()
        got["messages"] = []
        while not (done.is_set() and got.get("drained")):
            try:
                msg = ws.recv(timeout=0.5)
            except TimeoutError:
                got["drained"] = done.is_set()
                continue
            if isinstance(msg, bytes) and msg[0] == 0x01:  # MessageData: op, subscription id, log time, payload
                sub, _ = struct.unpack_from("<IQ", msg, 1)
                got["messages"].append((by_id[sub], msg[13:]))


def test_a_websocket_client_receives_the_episode_on_every_channel():
    got, ready, done = {}, threading.Event(), threading.Event()
    with LiveView(port=0) as view:
        thread = threading.Thread(target=_client, args=(view.port, got, ready, done), daemon=True)
        thread.start()
        assert ready.wait(20), "the client connected and subscribed"
        with Renderer() as renderer:
            rec = run_episode(Scenario(SPEC), StraightAgent(), renderer, ClosedLoopConfig(time_limit_factor=0.1),
                              watch=view).episode
        done.set()
        thread.join(20)
    assert set(got["channels"]) == set(TOPICS)
    assert got["channels"]["/camera"]["schemaName"] == "foxglove.CompressedImage"
    assert got["channels"]["/tf"]["schemaName"] == "foxglove.FrameTransforms"
    topics = [t for t, _ in got["messages"]]
    assert topics.count("/camera") == len(rec.observations) == topics.count("/phase")
    assert topics.count("/path/predicted") == len(rec.decisions)
    assert {"/map", "/instruction", "/path/reference", "/outcome", "/tf", "/camera/grounding"} <= set(topics)
    outcome = json.loads(next(p for t, p in got["messages"] if t == "/outcome"))
    assert outcome["reason"] == rec.outcome.reason and outcome["episode"] == SPEC.episode_id
    instruction = json.loads(next(p for t, p in got["messages"] if t == "/instruction"))
    assert instruction["text"] == rec.instruction
    # the bags' frames: map -> odom -> base_link -> camera -> camera_optical, the image and its calibration in the last
    assert topics.count("/tf_static") == topics.count("/camera/camera_info") == 1
    payload = {t: p for t, p in reversed(got["messages"])}  # each topic's first message
    assert all(f in payload["/tf_static"] for f in (b"map", b"odom", b"base_link", b"camera_optical"))
    assert b"odom" in payload["/tf"] and b"base_link" in payload["/tf"] and b"map" not in payload["/tf"]
    assert b"camera_optical" in payload["/camera"] and b"camera_optical" in payload["/camera/camera_info"]
    assert b"plumb_bob" in payload["/camera/camera_info"]


def test_a_live_view_needs_one_local_worker_and_a_positive_speed(tmp_path):
    from rivervln.evaluation.closed_loop_eval import evaluate_closed_loop

    with pytest.raises(ConfigError, match="speed"):
        LiveView(port=0, speed=0)
    with LiveView(port=0) as view, pytest.raises(ConfigError, match="--workers 1"):
        evaluate_closed_loop({"straight": None}, {"left": []}, tmp_path, workers=2, watch=view)


def _stalled_client(port: int):
    """A Foxglove client that connects, subscribes to every channel and then never reads again (a small
    receive buffer, so the server's writes to it stall at once)."""
    import base64
    import os
    import socket

    sock = socket.socket()
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.settimeout(10)
    sock.connect(("127.0.0.1", port))
    key = base64.b64encode(os.urandom(16)).decode()
    sock.sendall(f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                 f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
                 "Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n".encode())
    buf = b""
    while b"\r\n\r\n" not in buf:
        buf += sock.recv(4096)
    assert buf.startswith(b"HTTP/1.1 101"), buf[:80]
    buf = buf.split(b"\r\n\r\n", 1)[1]

    def frame() -> bytes:
        nonlocal buf
        while True:
            if len(buf) >= 2:
                n, head = buf[1] & 0x7F, 2
                if n == 126:
                    n, head = struct.unpack_from(">H", buf, 2)[0], 4
                elif n == 127:
                    n, head = struct.unpack_from(">Q", buf, 2)[0], 10
                if len(buf) >= head + n:
                    payload, buf = buf[head:head + n], buf[head + n:]
                    return payload
            buf += sock.recv(65536)

    channels = {}
    while len(channels) < len(TOPICS):
        try:
            msg = json.loads(frame())
        except ValueError:
            continue
        if msg.get("op") == "advertise":
            channels |= {c["topic"]: c["id"] for c in msg["channels"]}
    payload = json.dumps({"op": "subscribe", "subscriptions": [
        {"id": i, "channelId": c} for i, c in enumerate(channels.values())]}).encode()
    mask = os.urandom(4)
    sock.sendall(bytes([0x81, 0x80 | 126]) + struct.pack(">H", len(payload)) + mask
                 + bytes(b ^ mask[i % 4] for i, b in enumerate(payload)))
    return sock


def test_a_client_that_never_reads_cannot_keep_the_live_view_from_closing():
    import os

    view = LiveView(port=0)
    client = _stalled_client(view.port)
    try:
        time.sleep(0.3)  # the server has the subscription
        m, frame = view._m, os.urandom(200_000)

        def send():  # 60 MB for a client that reads none of it: a blocking send would hang here for good
            for _ in range(300):
                view.camera.log(m.CompressedImage(frame_id="camera", format="jpeg", data=frame))

        sender = threading.Thread(target=send, daemon=True)
        sender.start()
        sender.join(60)  # a liveness bound, generous for a loaded machine (a quiet one takes well under 1 s)
        assert not sender.is_alive(), "sends never wait for a client"
        closer = threading.Thread(target=view.close, daemon=True)
        closer.start()
        closer.join(30)
        assert not closer.is_alive(), "close() waited on a client that does not read"
    finally:
        client.close()


class _JoinLate:
    """A watcher that starts the client only after the episode has sent its once-per-episode messages."""

    def __init__(self, view, got, ready, done):
        self.view, self.args = view, (got, ready, done)
        self.thread = None

    def started(self, scenario, plan):
        self.view.started(scenario, plan)
        self.thread = threading.Thread(target=_client, args=(self.view.port, *self.args), daemon=True)
        self.thread.start()
        assert self.args[1].wait(20), "the late client connected and subscribed"
        time.sleep(0.3)  # the server has taken the subscriptions

    def observed(self, obs, report):
        self.view.observed(obs, report)

    def decided(self, decision):
        self.view.decided(decision)

    def ended(self, record):
        self.view.ended(record)


def test_a_client_that_joins_after_the_episode_began_still_gets_the_map_instruction_and_reference():
    got, ready, done = {}, threading.Event(), threading.Event()
    with LiveView(port=0) as view:
        late = _JoinLate(view, got, ready, done)
        with Renderer() as renderer:
            rec = run_episode(Scenario(SPEC), StraightAgent(), renderer, ClosedLoopConfig(time_limit_factor=0.05),
                              watch=late).episode
        done.set()
        late.thread.join(20)
    topics = [t for t, _ in got["messages"]]
    for topic in ("/map", "/instruction", "/path/reference", "/tf_static", "/camera/camera_info"):
        assert topics.count(topic) == 1, f"{topic} sent again for the client that joined late"
    instruction = json.loads(next(p for t, p in got["messages"] if t == "/instruction"))
    assert instruction == {"episode": SPEC.episode_id, "text": rec.instruction}


def test_a_busy_port_is_a_named_error_that_says_what_to_do():
    with LiveView(port=0) as view, pytest.raises(ConfigError, match="cannot serve.*free port"):
        LiveView(port=view.port)
