"""The frozen backbone's convolutional trunk on ONNX Runtime: the same function as eager PyTorch, about
twice as fast on one CPU thread (docs/benchmarks.md, "Backbone runtimes").

The folded network (:func:`rivervln.navigation.backbone.fold_for_inference`) is exported to ONNX in
memory when a backbone is made (about 1.4 s, 13 MB; nothing is written to disk) and run by an ONNX
Runtime CPU session with as many intra-op threads as torch has when it is called (a session per
thread count, so ``torch.set_num_threads`` keeps governing the backbone). Before it is used, its
feature map is checked against the eager network's on two frames; below COSINE_MIN the backbone
stays on PyTorch. The features are the same numbers (cosine 1.000000 measured), so the backbone's
name, feature caches and checkpoints do not change.
"""

from __future__ import annotations

import io
import warnings

import numpy as np
import torch

COSINE_MIN = 0.9999  # per frame, feature map against the eager network's
_EXPORTED: dict[tuple[int, int], bytes | None] = {}  # (width, height) -> the ONNX model, or None: stay on torch


class _Trunk(torch.nn.Module):
    def __init__(self, net: torch.nn.Module):
        super().__init__()
        self.net = net

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net.extract_features(x)


class OnnxTrunk:
    """``trunk(x)``: (B, 3, H, W) normalised float32 -> (B, 1280, h, w) feature map, on ONNX Runtime."""

    def __init__(self, model: bytes):
        self.model = model
        self._sessions: dict[int, object] = {}

    @classmethod
    def export(cls, net: torch.nn.Module, input_size: tuple[int, int]) -> OnnxTrunk | None:
        """The trunk of ``net`` (the frozen, folded EfficientNet-Lite0) at ``input_size`` (width,
        height), or None where onnx or onnxruntime is not installed, the export fails or the result does
        not match eager PyTorch. The exported model is kept per input size for the process (the network
        and its weights are fixed), so later backbones of the same size skip the export."""
        key = tuple(input_size)
        if key not in _EXPORTED:
            _EXPORTED[key] = cls._export(net, key)
        model = _EXPORTED[key]
        return None if model is None else cls(model)

    @classmethod
    def _export(cls, net: torch.nn.Module, input_size: tuple[int, int]) -> bytes | None:
        try:
            import onnx  # noqa: F401  (torch's exporter needs it)
            import onnxruntime  # noqa: F401
        except ImportError:
            return None
        w, h = input_size
        buf = io.BytesIO()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                torch.onnx.export(_Trunk(net).eval(), (torch.zeros(1, 3, h, w),), buf, input_names=["x"],
                                  output_names=["fmap"], dynamic_axes={"x": {0: "batch"}, "fmap": {0: "batch"}},
                                  opset_version=17, dynamo=False)
        except Exception as exc:  # an exporter that cannot take this network: stay on PyTorch
            warnings.warn(f"the backbone stays on PyTorch: ONNX export failed ({type(exc).__name__}: {exc})",
                          stacklevel=2)
            return None
        trunk = cls(buf.getvalue())
        x = torch.from_numpy(np.random.default_rng(0).normal(0.0, 1.0, (2, 3, h, w)).astype(np.float32))
        with torch.inference_mode():
            want = net.extract_features(x.contiguous(memory_format=torch.channels_last)).flatten(1).numpy()
        got = trunk(x).flatten(1).numpy()
        cosine = (want * got).sum(1) / (np.linalg.norm(want, axis=1) * np.linalg.norm(got, axis=1) + 1e-12)
        if cosine.min() < COSINE_MIN:
            warnings.warn(f"the backbone stays on PyTorch: ONNX Runtime's features differ (cosine {cosine.min():.6f})",
                          stacklevel=2)
            return None
        return trunk.model

    def _session(self):
        import onnxruntime as ort

        threads = torch.get_num_threads()
        if threads not in self._sessions:
            options = ort.SessionOptions()
            options.intra_op_num_threads, options.inter_op_num_threads = threads, 1
            options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
            self._sessions[threads] = ort.InferenceSession(self.model, options, providers=["CPUExecutionProvider"])
        return self._sessions[threads]

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        fmap = self._session().run(None, {"x": np.ascontiguousarray(x.numpy(), np.float32)})[0]
        return torch.from_numpy(fmap)
