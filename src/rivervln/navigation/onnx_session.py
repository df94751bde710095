"""The one way rivervln opens an ONNX Runtime session (the backbone's and the policy's): the CPU
provider, every graph optimisation, as many intra-op threads as torch has now (one inter-op thread),
so that ``torch.set_num_threads`` keeps governing the networks that run outside torch."""

from __future__ import annotations

import torch


def torch_threads() -> int:
    """The thread count a session made now gets (the key its owner keeps sessions under)."""
    return torch.get_num_threads()


def cpu_session(model: bytes):
    """An ``onnxruntime.InferenceSession`` for the serialized ONNX ``model``, on torch's thread count."""
    import onnxruntime as ort

    options = ort.SessionOptions()
    options.intra_op_num_threads, options.inter_op_num_threads = torch_threads(), 1
    options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    return ort.InferenceSession(model, options, providers=["CPUExecutionProvider"])
