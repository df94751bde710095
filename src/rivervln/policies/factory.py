"""The one factory of learned policies for agents: a checkpoint folder -> a policy ready for an agent.

:func:`load_policy` reads a checkpoint (:mod:`rivervln.policies.checkpoint`), builds the frozen
backbone its features came from (once per name and runtime, into a caller's cache), chooses the
runtime of both (ONNX Runtime where it is installed and matches the eager model, else eager PyTorch)
and pairs the model with its family's processor. The closed loop's jobs, DAgger, the demo and the
bench load policies here; the offline scores (Table I, sensitivity) read checkpoints in batches with
:func:`~rivervln.policies.checkpoint.load_runs`, eager, with no agent. The checkpoints shipped with
rivervln (one ``<method>/`` folder each) are package data, found from any folder of an installed wheel.
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path
from typing import NamedTuple

from torch import nn

from rivervln.errors import CheckpointError, ConfigError
from rivervln.perception.backbone import backbone_from_name
from rivervln.perception.backbone_spec import BackboneUnavailable
from rivervln.policies import checkpoint as ck
from rivervln.policies.configuration import PolicyConfig
from rivervln.policies.modeling import make_processor
from rivervln.policies.onnx_policy import OnnxPolicy
from rivervln.policies.processor import PolicyProcessor

SHIPPED_CHECKPOINTS = Path(str(importlib.resources.files("rivervln") / "checkpoints"))
DEFAULT_CHECKPOINT = SHIPPED_CHECKPOINTS / "pgt-nav"  # the demo's, the bench's and `eval instruction-swap`'s policy
RUNTIMES = ("auto", "onnx", "torch")  # ONNX Runtime where installed; ONNX Runtime or an error; eager PyTorch


class LoadedPolicy(NamedTuple):
    model: nn.Module | OnnxPolicy  # eval mode; ``runtime`` "onnxruntime" on an OnnxPolicy, none on a module
    policy: PolicyConfig
    backbone: object  # the frozen feature extractor: frames (N, H, W, 3) uint8 -> (N, D) float32
    processor: PolicyProcessor  # perception -> the model's inputs


def checkpoint_backbone(checkpoint: str | Path, backbones: dict, runtime: str = "auto"):
    """The frozen backbone a checkpoint was trained on, built once per (name, runtime) into ``backbones``:
    "torch" eager PyTorch, else ONNX Runtime where it is installed."""
    name = ck.read_config(checkpoint).get("backbone")  # CheckpointError names a bad checkpoint
    key = (name, "torch" if runtime == "torch" else "auto")
    if key not in backbones:
        try:
            backbones[key] = backbone_from_name(name, runtime=key[1])
        except BackboneUnavailable as e:
            raise CheckpointError(f"{checkpoint} was trained on features this rivervln cannot compute ({e}); "
                                  f"retrain it on features of a known backbone") from None
    return backbones[key]


def load_policy(checkpoint: str | Path, backbones: dict, runtime: str = "auto") -> LoadedPolicy:
    """A learned policy's checkpoint with its backbone (cached in ``backbones``) and processor. ``runtime``
    "auto": the backbone and the model's decisions on ONNX Runtime where it is installed and matches
    (:class:`~rivervln.policies.onnx_policy.OnnxPolicy`); "onnx": the same, and a :class:`ConfigError`
    where it cannot; "torch": eager PyTorch for both. A bad checkpoint is a :class:`CheckpointError`."""
    if runtime not in RUNTIMES:
        raise ConfigError(f"unknown runtime {runtime!r}; choose one of {list(RUNTIMES)}")
    backbone = checkpoint_backbone(checkpoint, backbones, runtime)
    loaded = ck.load(checkpoint, backbone=backbone.name)
    model, policy = loaded.model, loaded.policy
    if runtime != "torch":
        model = OnnxPolicy.export(model, policy) or model
    if runtime == "onnx" and (backbone.runtime != "onnxruntime" or getattr(model, "runtime", "torch") != "onnxruntime"):
        raise ConfigError("--runtime onnx needs ONNX Runtime for the backbone and the policy (pip install "
                          "'rivervln[fast]'); or run with --runtime torch")
    return LoadedPolicy(model, policy, backbone, make_processor(policy))
