"""The backbone on ONNX Runtime (frames to feature map, resize and normalisation included): the same
features as eager PyTorch at the camera's and at other frame sizes, threads that follow torch's, and
PyTorch when ONNX Runtime is missing or asked not to run."""

import numpy as np
import pytest
import torch

from rivervln.perception import onnx_trunk
from rivervln.perception.backbone import backbone_from_name
from rivervln.perception.backbone_spec import POLICY_BACKBONE, BackboneUnavailable

pytest.importorskip("onnxruntime")


def _frames():
    from rivervln.sensors import Renderer
    from rivervln.world import sample_world

    world = sample_world(4)
    line = world.centerline(world.leaves()[0])
    with Renderer() as renderer:
        renderer.load_world(world)
        return np.stack([renderer.render((*line[i], np.arctan2(*(line[i + 1] - line[i])[::-1]))).rgb
                         for i in (5, 40, 80)])


def test_onnx_runtime_gives_the_eager_features_under_the_same_name():
    fast = backbone_from_name(POLICY_BACKBONE)
    slow = backbone_from_name(POLICY_BACKBONE, runtime="torch")
    assert (fast.runtime, slow.runtime) == ("onnxruntime", "torch") and fast.name == slow.name == POLICY_BACKBONE
    frames = _frames()
    a, b = fast(frames), slow(frames)
    assert a.shape == b.shape == (3, fast.dim)
    cosine = (a * b).sum(1) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    assert cosine.min() >= 0.9999, cosine
    assert np.allclose(fast(frames[:1]), a[:1], atol=1e-5), "batch 1 as in the closed loop"
    half = frames[:, ::2, ::2]  # frames already at the network's input size: a second model, made on first use
    c, d = fast(half), slow(half)
    assert np.allclose(c, d, atol=1e-4)
    assert {size for size, _ in fast.trunk._sessions} == {(512, 288), (256, 144)}


def test_its_sessions_follow_torchs_thread_count():
    fast = backbone_from_name(POLICY_BACKBONE)
    frame = np.zeros((1, 288, 512, 3), np.uint8)
    before = torch.get_num_threads()
    try:
        for threads in (1, 2):
            torch.set_num_threads(threads)
            fast(frame)
    finally:
        torch.set_num_threads(before)
    assert {1, 2} <= {threads for _, threads in fast.trunk._sessions}


def test_without_onnx_runtime_the_backbone_runs_on_pytorch(monkeypatch):
    monkeypatch.setattr(onnx_trunk, "_EXPORTED", {})
    monkeypatch.setitem(__import__("sys").modules, "onnxruntime", None)
    bb = backbone_from_name(POLICY_BACKBONE)
    assert bb.runtime == "torch" and bb.trunk is None and bb(np.zeros((1, 288, 512, 3), np.uint8)).shape == (1, bb.dim)
    with pytest.raises(BackboneUnavailable, match="unknown backbone runtime 'tensorrt'"):
        backbone_from_name(POLICY_BACKBONE, runtime="tensorrt")
