"""The live Foxglove view: a WebSocket client (the Foxglove WebSocket protocol, subprotocol foxglove.sdk.v1) connects,
sees the channels advertised, subscribes and receives an episode's messages as it runs."""

import json
import struct
import threading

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


def test_a_live_view_needs_one_local_worker_and_a_positive_speed(tmp_path):
    from rivervln.evaluation.closed_loop_eval import evaluate_closed_loop

    with pytest.raises(ConfigError, match="speed"):
        LiveView(port=0, speed=0)
    with LiveView(port=0) as view, pytest.raises(ConfigError, match="--workers 1"):
        evaluate_closed_loop({"straight": None}, {"left": []}, tmp_path, workers=2, watch=view)
