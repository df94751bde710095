"""The one home of the policy checkpoint format.

A checkpoint is a directory:

    config.json   {"format": "rivervln-checkpoint", "version": 2, "method": <registered name>,
                   "policy": PolicyConfig, "processor": IncrementStats (from the training data),
                   "train": the training config, "data": the dataset, "backbone": the feature
                   extractor's name, "best": the selected epoch's metrics}
    model.pt      the weights, a plain state dict (read with ``weights_only=True``: no pickle runs)

:func:`load` raises :class:`~rivervln.errors.CheckpointError` naming the problem for a missing,
truncated or foreign file, a config of an older version (with the command that converts it), and a
recorded method that is not what the policy config builds.
"""

from __future__ import annotations

import json
import pickle
from dataclasses import dataclass
from pathlib import Path

import torch
from torch import nn

from rivervln.errors import CheckpointError, ConfigError
from rivervln.language.minilm_shape import TEXT_DIM
from rivervln.perception.backbone_spec import BackboneUnavailable, feature_dim
from rivervln.policies.configuration import PolicyConfig
from rivervln.policies.modeling import build_policy
from rivervln.policies.processor import IncrementStats
from rivervln.policies.registry import METHOD_NAMES, METHODS, method_of
from rivervln.utils.atomic import atomic_write, write_json_atomic
from rivervln.utils.bounded_read import read_text_bounded

FORMAT = "rivervln-checkpoint"
VERSION = 2
CONVERT_HINT = "python scripts/convert_checkpoints.py DIR"


@dataclass
class Checkpoint:
    model: nn.Module  # in eval mode
    policy: PolicyConfig
    stats: IncrementStats
    method: str
    meta: dict  # the whole config.json


def save(directory: str | Path, model: nn.Module, method: str, policy: PolicyConfig, stats: IncrementStats,
         *, train: dict, data: str, backbone: str, best: dict | None = None) -> None:
    """Write ``model.pt`` then ``config.json`` (each atomically) under ``directory``."""
    if method not in METHODS or method_of(policy) != method:
        raise CheckpointError(f"method {method!r} does not match its policy config (which builds "
                              f"{method_of(policy)!r})")
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    state = model.state_dict()
    atomic_write(directory / "model.pt", lambda tmp: torch.save(state, tmp))
    write_config(directory, {"format": FORMAT, "version": VERSION, "method": method, "policy": policy.to_dict(),
                             "processor": stats.to_dict(), "train": train, "data": data, "backbone": backbone,
                             "best": best})


# Policy fields added after checkpoint format v2 was written: a config without them predates them and
# was trained with these values (pooled features, no motion dropout, no phase age, raw grounding ids).
LEGACY_POLICY_FIELDS = {"visual_tokens": 1, "motion_dropout": 0.0, "phase_age": False,
                        "grounding_id_embeddings": False, "grounding_memory": False,
                        "target_fix": False}


def write_config(directory: Path, meta: dict) -> None:
    write_json_atomic(Path(directory) / "config.json", meta, indent=1, sort_keys=False)


def read_config(directory: str | Path) -> dict:
    path = Path(directory) / "config.json"
    if not path.is_file():
        raise CheckpointError(f"no checkpoint at {directory} (no config.json); train one with "
                              f"`rivervln train --method M --out DIR` or pass --checkpoint")
    try:
        meta = json.loads(read_text_bounded(path, CheckpointError, "checkpoint config"))
    except CheckpointError:  # not a regular file, or over the size cap
        raise
    except ValueError as e:  # JSONDecodeError, bad UTF-8, a number of thousands of digits
        raise CheckpointError(f"{path} is not valid JSON ({e}); re-save or retrain the checkpoint") from None
    if not isinstance(meta, dict):
        raise CheckpointError(f"{path} must hold a JSON object")
    if meta.get("format") != FORMAT:
        if "policy" in meta and "format" not in meta:
            raise CheckpointError(f"{directory} is a version-1 checkpoint (processor statistics inside the policy "
                                  f"config); convert it with `{CONVERT_HINT}`")
        raise CheckpointError(f"{path} is not a rivervln checkpoint (format {meta.get('format')!r})")
    if meta.get("version") != VERSION:
        raise CheckpointError(f"{directory} has checkpoint version {meta.get('version')!r}; this rivervln reads "
                              f"version {VERSION}")
    return meta


def load(directory: str | Path, backbone: str | None = None) -> Checkpoint:
    """The checkpoint at ``directory``, validated; ``backbone`` (a feature extractor's name) must match
    the one it was trained on when given."""
    meta = read_config(directory)
    for key in ("policy", "processor"):
        if key in meta and not isinstance(meta[key], dict):
            raise CheckpointError(f"{directory}/config.json: {key!r} must be an object; got "
                                  f"{type(meta[key]).__name__}")
    try:
        policy = PolicyConfig.from_dict(LEGACY_POLICY_FIELDS | meta["policy"])
        stats = IncrementStats.from_dict(meta["processor"])
    except KeyError as e:
        raise CheckpointError(f"{directory}/config.json lacks {e}") from None
    except ConfigError as e:
        raise CheckpointError(f"{directory}/config.json: {e}") from None
    except (TypeError, ValueError) as e:
        raise CheckpointError(f"{directory}/config.json: malformed processor statistics ({e})") from None
    method = meta.get("method")
    built = method_of(policy)
    if built is None:
        raise CheckpointError(f"{directory}/config.json: its policy config is no registered method's "
                              f"({sorted(METHODS)})")
    if method != built:
        raise CheckpointError(f"{directory}/config.json records method {method!r} but its policy config builds "
                              f"{built!r}; fix the record or retrain")
    if backbone is not None and meta.get("backbone") != backbone:
        raise CheckpointError(f"{directory} was trained on {meta.get('backbone')!r} features but this run uses "
                              f"{backbone!r}; retrain on features of the current backbone")
    _check_sizes(directory, policy, meta.get("backbone"))
    weights = Path(directory) / "model.pt"
    if not weights.is_file() or weights.stat().st_size == 0:
        raise CheckpointError(f"{weights} is missing or empty; copy the checkpoint again or retrain")
    try:
        state = torch.load(weights, weights_only=True, map_location="cpu")
    except (RuntimeError, EOFError, pickle.UnpicklingError, ValueError, OSError) as e:
        raise CheckpointError(f"{weights} cannot be read as plain weights ({type(e).__name__}: "
                              f"{str(e).splitlines()[0][:200]}); it is truncated or not a state dict") from None
    model = build_policy(policy, stats)
    if not isinstance(state, dict):
        raise CheckpointError(f"{weights} holds a {type(state).__name__}, not a state dict")
    broken = [k for k, v in state.items()
              if torch.is_tensor(v) and v.is_floating_point() and not bool(v.isfinite().all())]
    if broken:
        raise CheckpointError(f"{weights} holds NaN or infinite weights ({len(broken)} tensors, first {broken[0]!r}): "
                              "the run that wrote it diverged; retrain")
    try:
        model.load_state_dict({k: v.float() if torch.is_tensor(v) and v.is_floating_point() else v
                               for k, v in state.items()})
    except RuntimeError as e:
        raise CheckpointError(f"{weights} does not fit a {method} model with this config ({str(e).splitlines()[0]}); "
                              f"it belongs to another method or size") from None
    return Checkpoint(model.eval(), policy, stats, method, meta)


def _check_sizes(directory, policy: PolicyConfig, backbone: str | None) -> None:
    """The policy's input sizes against their owners: the recorded backbone's features (a name this
    rivervln parses; a stand-in backbone's width is the caller's) and the text encoder's embedding."""
    try:
        features = feature_dim(backbone)
    except BackboneUnavailable:
        features = None
    if features is not None and policy.visual_dim * policy.visual_tokens != features:
        raise CheckpointError(f"{directory}/config.json: its policy reads {policy.visual_tokens} visual token(s) of "
                              f"{policy.visual_dim} but its backbone {backbone!r} gives {features} features per frame; "
                              "fix the record or retrain")
    if policy.text_dim != TEXT_DIM:
        raise CheckpointError(f"{directory}/config.json: its policy reads {policy.text_dim}-d instruction embeddings "
                              f"but the text encoder gives {TEXT_DIM}; retrain with this rivervln")


def load_runs(runs: str | Path) -> dict[str, Checkpoint]:
    """Every registered method's checkpoint found under ``runs/<method>/``, in table order."""
    runs = Path(runs)
    found = {m: load(runs / m) for m in METHOD_NAMES if (runs / m / "config.json").exists()}
    if not found:
        raise CheckpointError(f"no checkpoints under {runs} (expected e.g. {runs / 'pgt-nav'}/config.json)")
    return found
