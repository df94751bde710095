"""A policy's decisions on ONNX Runtime: the same increments as eager PyTorch for every model kind and
history length, the model left in eval mode, sessions that follow torch's threads, and PyTorch where
ONNX Runtime is missing."""

import sys

import numpy as np
import pytest
import torch

from rivervln.policies import onnx_policy
from rivervln.policies.inputs import PolicyInputs
from rivervln.policies.modeling import build_policy
from rivervln.policies.onnx_policy import OnnxPolicy
from rivervln.policies.processor import IncrementStats
from rivervln.policies.registry import config_of

pytest.importorskip("onnxruntime")


@pytest.mark.parametrize("method", ["pgt-nav", "gnm-style", "vint-style", "no-temporal"])
def test_decisions_match_eager_pytorch_at_every_history_length(method):
    torch.manual_seed(0)
    cfg = config_of(method)
    model = build_policy(cfg, IncrementStats.nominal()).eval()
    fast = OnnxPolicy.export(model, cfg)
    assert fast is not None and fast.runtime == "onnxruntime" and fast.model is model
    assert not model.training, "the export leaves the model in eval mode"
    rng = np.random.default_rng(1)
    for valid in sorted({1, 2, cfg.history // 2, cfg.history} - {0}):
        x = PolicyInputs(*onnx_policy._random_inputs(cfg, valid, rng))
        with torch.inference_mode():
            want = model(x).numpy()
        got = fast(x).numpy()
        assert got.shape == want.shape == (1, cfg.horizon, 3)
        assert np.abs(got - want).max() < onnx_policy.MAX_DIFF, (valid, np.abs(got - want).max())


def test_no_phase_age_reads_as_zero_and_sessions_follow_threads():
    cfg = config_of("pgt-nav")
    model = build_policy(cfg, IncrementStats.nominal()).eval()
    fast = OnnxPolicy.export(model, cfg)
    x = PolicyInputs(*onnx_policy._random_inputs(cfg, 4, np.random.default_rng(2))[:6])  # phase_age None
    with torch.inference_mode():
        want = model(x).numpy()
    before = torch.get_num_threads()
    try:
        for threads in (1, 2):
            torch.set_num_threads(threads)
            assert np.abs(fast(x).numpy() - want).max() < onnx_policy.MAX_DIFF
    finally:
        torch.set_num_threads(before)
    assert {1, 2} <= set(fast._sessions)


def test_without_onnx_runtime_the_policy_stays_on_pytorch(monkeypatch):
    cfg = config_of("pgt-nav")
    model = build_policy(cfg, IncrementStats.nominal()).eval()
    monkeypatch.setitem(sys.modules, "onnxruntime", None)
    assert OnnxPolicy.export(model, cfg) is None
