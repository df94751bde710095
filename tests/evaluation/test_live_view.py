"""The live Foxglove view: a WebSocket client (the Foxglove WebSocket protocol, subprotocol foxglove.sdk.v1 or its older
name foxglove.websocket.v1) connects, sees the channels advertised, subscribes and receives an episode's messages as it
runs."""

import json
import struct
import threading
import time

import pytest

from rivervln.closed_loop import ClosedLoopConfig, EpisodeSpec, Scenario, run_episode
from rivervln.closed_loop.agent import StraightAgent
from rivervln.data import RouteSpec
from rivervln.errors import ConfigError
from rivervln.evaluation.live_view import LATCHED, TOPICS, LiveView
from rivervln.sensors import Renderer

SPEC = EpisodeSpec(RouteSpec(0, "val", 2, "left", ("urban", "rural"), "train"), 0, 2)


def _client(port: int, got: dict, ready: threading.Event, done: threading.Event, subprotocols=("foxglove.sdk.v1",)):
    from websockets.sync.client import connect

    with connect(f"ws://127.0.0.1:{port}", subprotocols=list(subprotocols), open_timeout=10) as ws:
        got["subprotocol"] = ws.subprotocol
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


@pytest.mark.parametrize("subprotocols", [("foxglove.sdk.v1",), ("foxglove.websocket.v1",)])
def test_a_websocket_client_receives_the_episode_on_every_channel(subprotocols):
    """Also a client that offers only the subprotocol's older name (Lichtblick, older Foxglove Studio): foxglove-sdk
    0.30's server alone answers it HTTP 400; the view's proxy renames the offer and the answer."""
    got, ready, done = {}, threading.Event(), threading.Event()
    with LiveView(port=0) as view:
        thread = threading.Thread(target=_client, args=(view.port, got, ready, done, subprotocols), daemon=True)
        thread.start()
        assert ready.wait(20), "the client connected and subscribed"
        with Renderer() as renderer:
            rec = run_episode(Scenario(SPEC), StraightAgent(), renderer, ClosedLoopConfig(time_limit_factor=0.1),
                              watch=view).episode
        done.set()
        thread.join(20)
    assert got["subprotocol"] == subprotocols[0], "the client sees the subprotocol it offered"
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
        deadline = time.monotonic() + 20  # until the server has taken the subscriptions (a fixed 0.3 s flaked)
        while self.view._resend != set(LATCHED) and time.monotonic() < deadline:
            time.sleep(0.02)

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


def test_the_port_is_checked_before_anything_binds():
    for port in (70000, -1, "8765"):
        with pytest.raises(ConfigError, match="port is an integer"):
            LiveView(port=port)


def _advertised(port: int, subprotocols: list[str]) -> tuple[str, set]:
    """The subprotocol a client offering ``subprotocols`` gets, and the topics advertised to it."""
    from websockets.sync.client import connect

    with connect(f"ws://127.0.0.1:{port}", subprotocols=subprotocols, open_timeout=10) as ws:
        topics: set = set()
        while len(topics) < len(TOPICS):
            msg = json.loads(ws.recv(timeout=10))
            if msg["op"] == "advertise":
                topics |= {c["topic"] for c in msg["channels"]}
        return ws.subprotocol, topics


def test_a_client_offering_both_names_gets_the_current_one_and_other_offers_pass_through():
    import base64
    import os
    import socket

    with LiveView(port=0) as view:
        assert _advertised(view.port, ["foxglove.websocket.v1", "foxglove.sdk.v1"]) == ("foxglove.sdk.v1", set(TOPICS))
        # the older name among other offers, the header's name in lower case: renamed in place, the others kept
        with socket.create_connection(("127.0.0.1", view.port), timeout=10) as sock:
            key = base64.b64encode(os.urandom(16)).decode()
            sock.sendall(f"GET / HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                         f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
                         "sec-websocket-protocol: chat ,foxglove.websocket.v1\r\n\r\n".encode())
            buf = b""
            while b"\r\n\r\n" not in buf:
                buf += sock.recv(4096)
        head = buf.split(b"\r\n\r\n")[0].lower()
        assert head.startswith(b"http/1.1 101") and b"sec-websocket-protocol: foxglove.websocket.v1" in head


def _dropped(sock) -> bool:
    """Whether the proxy closed this connection (it answers nothing: an end of stream or a reset)."""
    try:
        return sock.recv(4096) == b""
    except ConnectionResetError:
        return True
    except TimeoutError:
        return False


def test_an_oversized_slow_or_garbage_handshake_is_dropped_and_holds_up_no_other_client(monkeypatch):
    import os
    import socket

    from rivervln.evaluation import ws_subprotocol_proxy as proxy

    with LiveView(port=0) as view:
        monkeypatch.setattr(proxy, "HANDSHAKE_S", 60.0)  # longer than the clients below wait to connect
        silent = socket.create_connection(("127.0.0.1", view.port), timeout=10)  # sends nothing
        garbage = socket.create_connection(("127.0.0.1", view.port), timeout=10)
        garbage.sendall(b"GET / HTTP/1.1\r\nX: " + os.urandom(1000).replace(b"\r\n", b".."))
        # both handshakes pending: clients get in all the same (a proxy reading handshakes in turn would time them out)
        assert _advertised(view.port, ["foxglove.websocket.v1"]) == ("foxglove.websocket.v1", set(TOPICS))
        try:
            garbage.sendall(os.urandom(20_000).replace(b"\r\n", b".."))  # more than 16 KiB of header
        except ConnectionError:
            pass  # dropped while it sent
        assert _dropped(garbage), "a header over 16 KiB is dropped"
        assert _advertised(view.port, ["foxglove.sdk.v1"]) == ("foxglove.sdk.v1", set(TOPICS))
        monkeypatch.setattr(proxy, "HANDSHAKE_S", 1.0)
        slow = socket.create_connection(("127.0.0.1", view.port), timeout=10)
        slow.sendall(b"GET / HTTP/1.1\r\n")  # and no more
        assert _dropped(slow), "a handshake not complete within HANDSHAKE_S is dropped"
        for sock in (silent, garbage, slow):
            sock.close()
        deadline = time.monotonic() + 10
        while view.proxy.connections and time.monotonic() < deadline:
            time.sleep(0.05)
        assert view.proxy.connections == 0, "the proxy forgets the connections it dropped or that ended"
