"""The one way rivervln exports a network to ONNX and opens an ONNX Runtime session on it (the
backbone's and the policy's): exported in memory (nothing written to disk); run by the CPU provider
with every graph optimisation and as many intra-op threads as torch has now (one inter-op thread), so
that ``torch.set_num_threads`` keeps governing the networks that run outside torch."""

from __future__ import annotations

import io
import warnings

import torch


def export_in_memory(module: torch.nn.Module, args: tuple, input_names: list[str], output_names: list[str],
                     dynamic_axes: dict, what: str) -> bytes | None:
    """``module`` (in eval mode) exported to ONNX for inputs like ``args``, or None where onnx or
    onnxruntime is missing or the exporter cannot take it (then ``what`` stays on PyTorch, with a
    warning). The exporter puts ``module`` back in the mode it found it in, so it is put in eval mode
    first."""
    try:
        import onnx  # noqa: F401  (torch's exporter needs it)
        import onnxruntime  # noqa: F401
    except ImportError:
        return None
    buf = io.BytesIO()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            torch.onnx.export(module.eval(), args, buf, input_names=input_names, output_names=output_names,
                              dynamic_axes=dynamic_axes, opset_version=17, dynamo=False)
    except Exception as exc:  # an exporter that cannot take this network: stay on PyTorch
        warnings.warn(f"{what} stays on PyTorch: ONNX export failed ({type(exc).__name__}: {exc})", stacklevel=3)
        return None
    return buf.getvalue()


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
