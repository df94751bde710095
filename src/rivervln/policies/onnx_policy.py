"""A trained policy's forward pass on ONNX Runtime for closed-loop decisions (batch 1): the same
function as eager PyTorch (max difference about 2e-7 on increments of about 1), 1.8-1.9x as fast on one
CPU thread (docs/benchmarks.md, "The policy on ONNX Runtime too").

The model in eval mode is exported in memory once (about 1 s), with the batch and history lengths left
free, and checked against eager PyTorch on random inputs with 1, 5 and all history frames present;
a model that cannot be exported or does not match stays on PyTorch. Training never uses this: it is
for the closed loop's one decision at a time, where PyTorch's per-operator overhead dominates.
"""

from __future__ import annotations

import warnings

import numpy as np
import torch

from rivervln.perception.onnx_session import cpu_session, export_in_memory, torch_threads
from rivervln.policies.configuration import PolicyConfig
from rivervln.policies.inputs import PolicyInputs

MAX_DIFF = 1e-4  # largest allowed |ORT - eager| in a predicted increment (their scale is about 1)
INPUTS = ("visual", "motion", "mask", "text", "phase", "grounding", "phase_age")
DTYPES = {"mask": np.bool_, "phase": np.int64}  # the rest are float32


class _Forward(torch.nn.Module):
    def __init__(self, model: torch.nn.Module):
        super().__init__()
        self.model = model

    def forward(self, visual, motion, mask, text, phase, grounding, phase_age):
        return self.model(PolicyInputs(visual, motion, mask, text, phase, grounding, phase_age))


class OnnxPolicy:
    """``policy(PolicyInputs) -> (B, horizon, 3)`` increments, on ONNX Runtime; ``model`` is the eager
    network it came from, ``runtime`` says "onnxruntime"."""

    runtime = "onnxruntime"

    def __init__(self, model: torch.nn.Module, onnx_model: bytes):
        self.model = model
        self._model_bytes = onnx_model
        self._sessions: dict[int, object] = {}  # torch thread count -> onnxruntime.InferenceSession
        self._names: tuple[str, ...] = ()

    @classmethod
    def export(cls, model: torch.nn.Module, cfg: PolicyConfig) -> OnnxPolicy | None:
        """``model`` (eval mode) on ONNX Runtime, or None where onnx or onnxruntime is missing, the export
        fails or the result differs from eager PyTorch by more than MAX_DIFF."""
        model = model.eval()
        rng = np.random.default_rng(0)
        samples = [_random_inputs(cfg, valid, rng) for valid in (1, 5, cfg.history)]
        free = {name: {0: "batch"} for name in INPUTS} | {n: {0: "batch", 1: "history"} for n in INPUTS[:3]}
        free["motion"][2] = "motion"  # a model reads its motion_dim first columns of however many come
        # traced on the 5-frame sample, so that the history mask has padding in it
        onnx_model = export_in_memory(_Forward(model), samples[1], list(INPUTS), ["increments"],
                                      free | {"increments": {0: "batch"}}, "the policy")
        if onnx_model is None:
            return None
        policy = cls(model, onnx_model)
        with torch.inference_mode():
            for x in samples:
                want, got = model(PolicyInputs(*x)).numpy(), policy(PolicyInputs(*x)).numpy()
                if not np.abs(want - got).max() <= MAX_DIFF:
                    warnings.warn(f"the policy stays on PyTorch: ONNX Runtime's increments differ by "
                                  f"{np.abs(want - got).max():.2e}", stacklevel=2)
                    return None
        return policy

    def _session(self):
        threads = torch_threads()
        if threads not in self._sessions:
            session = cpu_session(self._model_bytes)
            self._names = tuple(i.name for i in session.get_inputs())  # an input the model never reads is dropped
            self._sessions[threads] = session
        return self._sessions[threads]

    def __call__(self, x: PolicyInputs) -> torch.Tensor:
        session = self._session()
        values = {"visual": x.visual, "motion": x.motion, "mask": x.mask, "text": x.text, "phase": x.phase,
                  "grounding": x.grounding,
                  "phase_age": torch.zeros(len(x.phase)) if x.phase_age is None else x.phase_age}
        feed = {n: np.ascontiguousarray(values[n].numpy(), DTYPES.get(n, np.float32)) for n in self._names}
        return torch.from_numpy(session.run(None, feed)[0])


def _random_inputs(cfg: PolicyConfig, valid: int, rng: np.random.Generator) -> tuple[torch.Tensor, ...]:
    """One random batch-of-one input with the newest ``valid`` history frames present."""
    h = cfg.history

    def normal(*shape):
        return torch.from_numpy(rng.normal(0.0, 1.0, shape).astype(np.float32))

    mask = torch.zeros(1, h, dtype=torch.bool)
    mask[:, -valid:] = True
    return (normal(1, h, cfg.visual_dim * cfg.visual_tokens), normal(1, h, 4), mask, normal(1, cfg.text_dim),
            torch.tensor([int(rng.integers(cfg.phases))]), normal(1, cfg.grounding_dim),
            torch.tensor([float(rng.uniform(0.0, 60.0))]))
