"""The frozen backbone on ONNX Runtime: the same function as eager PyTorch, two to three times as fast
on one CPU thread (docs/benchmarks.md, "Backbone runtimes").

The whole function from uint8 frames to the feature map (the area resize, ImageNet normalisation and
the folded network: :class:`rivervln.perception.backbone.FramesToFeatureMap`) is exported to ONNX in
memory when a backbone is made (about 1.5 s, 13 MB; nothing is written to disk), for the camera's
frame size, and run by an ONNX Runtime CPU session with as many intra-op threads as torch has when it
is called (a session per thread count, so ``torch.set_num_threads`` keeps governing the backbone).
Before it is used, its feature map is checked against the eager module's on two random frames; below
COSINE_MIN that frame size stays on PyTorch. The features are the same numbers (cosine 1.000000
measured), so the backbone's name, feature caches and checkpoints are the same on either runtime.
"""

from __future__ import annotations

import warnings

import numpy as np
import torch

from rivervln.perception.onnx_session import cpu_session, export_in_memory, torch_threads

COSINE_MIN = 0.9999  # per frame, feature map against the eager network's
_EXPORTED: dict[tuple, bytes | None] = {}  # (frame size, input size) -> the ONNX model, or None: stay on torch


class OnnxTrunk:
    """``trunk(frames)``: (B, H, W, 3) uint8 RGB -> (B, 1280, h, w) feature map, the whole of
    :class:`rivervln.perception.backbone.FramesToFeatureMap` (resize, normalisation, network) on ONNX
    Runtime: one model per frame size, exported on first use; a size that cannot be exported or does
    not match runs eagerly."""

    def __init__(self, module: torch.nn.Module):
        self.module = module
        self._sessions: dict[tuple, object] = {}

    @classmethod
    def export(cls, module: torch.nn.Module, frame_size: tuple[int, int]) -> OnnxTrunk | None:
        """The trunk for ``module`` (a ``FramesToFeatureMap``), its model for ``frame_size`` (width,
        height) made now, or None where onnx or onnxruntime is not installed, the export fails or the
        result does not match eager PyTorch. Exported models are kept per (frame size, input size) for
        the process (the network and its weights are fixed), so later backbones skip the export."""
        trunk = cls(module)
        return None if trunk._model(tuple(frame_size)) is None else trunk

    def _model(self, frame_size: tuple[int, int]) -> bytes | None:
        key = (frame_size, tuple(self.module.input_size))
        if key not in _EXPORTED:
            _EXPORTED[key] = _export(self.module, frame_size)
        return _EXPORTED[key]

    def _session(self, frame_size: tuple[int, int]):
        key = (frame_size, torch_threads())
        if key not in self._sessions:
            self._sessions[key] = cpu_session(self._model(frame_size))
        return self._sessions[key]

    def __call__(self, frames: np.ndarray) -> torch.Tensor:
        frames = np.ascontiguousarray(frames, np.uint8)
        size = (frames.shape[2], frames.shape[1])
        if self._model(size) is None:
            with torch.inference_mode():
                return self.module(torch.from_numpy(frames))
        return torch.from_numpy(self._session(size).run(None, {"frames": frames})[0])


def _export(module: torch.nn.Module, frame_size: tuple[int, int]) -> bytes | None:
    w, h = frame_size
    model = export_in_memory(module, (torch.zeros(1, h, w, 3, dtype=torch.uint8),), ["frames"], ["fmap"],
                             {"frames": {0: "batch"}, "fmap": {0: "batch"}}, f"the backbone for {w}x{h} frames")
    if model is None:
        return None
    frames = np.random.default_rng(0).integers(0, 256, (2, h, w, 3), dtype=np.uint8)
    with torch.inference_mode():
        want = module(torch.from_numpy(frames)).flatten(1).numpy()
    got = cpu_session(model).run(None, {"frames": frames})[0].reshape(len(frames), -1)
    cosine = (want * got).sum(1) / (np.linalg.norm(want, axis=1) * np.linalg.norm(got, axis=1) + 1e-12)
    if cosine.min() < COSINE_MIN:
        warnings.warn(f"the backbone stays on PyTorch for {w}x{h} frames: ONNX Runtime's features differ "
                      f"(cosine {cosine.min():.6f})", stacklevel=3)
        return None
    return model
