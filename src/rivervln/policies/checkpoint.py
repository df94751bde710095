"""The one home of the policy checkpoint format.

A checkpoint is a directory:

    config.json         {"format": "rivervln-checkpoint", "version": 3, "method": <registered name>,
                         "policy": PolicyConfig, "processor": IncrementStats (from the training data),
                         "train": the training config, "data": the datasets, each {"name": its folder's
                         name, "dataset_sha256": the SHA-256 of its dataset.json or null} (no path: a
                         checkpoint names no machine's folders), "backbone": the feature extractor's
                         name, "best": the selected epoch's metrics}
    model.safetensors   the weights, a flat name -> tensor map in safetensors (no pickle anywhere)

A config of version 2 (the weights in ``model.pt``, a torch pickle, and the datasets' paths) or of
version 1 (the processor's statistics in the policy config) is refused; ``python
scripts/convert_checkpoints.py DIR`` converts either to version 3, tensors untouched.

:func:`load` raises :class:`~rivervln.errors.CheckpointError` naming the problem for a missing,
truncated, hostile or foreign file, a config of another version (for 1 and 2, with the command that
converts it), a backbone that is no name, a recorded method that is not what the policy config builds,
weights of a dtype that is not a float (complex, integer, boolean, or one safetensors' loader does not
map: :mod:`~rivervln.policies.weight_checks`), NaN weights and weights of another size. A bad value is
quoted in at most about 40 characters (:func:`rivervln.config.quoted`).
"""

from __future__ import annotations

import json
import os
import struct
from dataclasses import dataclass
from pathlib import Path

import safetensors.torch
import torch
from safetensors import SafetensorError
from torch import nn

from rivervln.config import quoted
from rivervln.errors import CheckpointError, ConfigError
from rivervln.language.minilm_shape import TEXT_DIM
from rivervln.perception.backbone_spec import BackboneUnavailable, feature_dim
from rivervln.policies.configuration import PolicyConfig
from rivervln.policies.modeling import build_policy
from rivervln.policies.processor import IncrementStats
from rivervln.policies.registry import METHOD_NAMES, METHODS, method_of
from rivervln.policies.run_inputs import dataset_sha256
from rivervln.policies.weight_checks import MAX_ELEMENT_BYTES, header_problem, state_elements, state_problem
from rivervln.utils.atomic import atomic_write, write_json_atomic
from rivervln.utils.bounded_read import MiB, read_bounded, read_text_bounded

FORMAT = "rivervln-checkpoint"
VERSION = 3
CONVERT_HINT = "python scripts/convert_checkpoints.py DIR"
CONFIG_FILE = "config.json"
WEIGHTS_FILE = "model.safetensors"
LEGACY_WEIGHTS_FILE = "model.pt"  # version 2's torch pickle: refused, naming the converter
MAX_HEADER_BYTES = 4 * MiB  # a safetensors header rivervln reads (ours: ~10 kB for 70 tensors)
MAX_BACKBONE_NAME = 128  # characters of a recorded backbone's name (ours: ~35, efficientnet-lite0-256x144-cols8)


@dataclass
class Checkpoint:
    model: nn.Module  # in eval mode
    policy: PolicyConfig
    stats: IncrementStats
    method: str
    meta: dict  # the whole config.json


def save(directory: str | Path, model: nn.Module, method: str, policy: PolicyConfig, stats: IncrementStats,
         *, train: dict, data: str | Path | list, backbone: str, best: dict | None = None) -> None:
    """Write ``model.safetensors`` then ``config.json`` (each atomically) under ``directory``; ``data`` is
    the training dataset's folder (or a list of them), recorded by name and content (:func:`data_record`)."""
    if method not in METHODS or method_of(policy) != method:
        raise CheckpointError(f"method {method!r} does not match its policy config (which builds "
                              f"{method_of(policy)!r})")
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    write_weights(directory / WEIGHTS_FILE, model.state_dict())
    write_config(directory, {"format": FORMAT, "version": VERSION, "method": method, "policy": policy.to_dict(),
                             "processor": stats.to_dict(), "train": train, "data": data_record(data),
                             "backbone": backbone, "best": best})


def data_record(data: str | Path | list, digest: bool = True) -> list[dict]:
    """The datasets a checkpoint was trained on as a config records them: each folder's name and the SHA-256
    of its ``dataset.json`` (the digest a resume state keeps, policies/run_inputs.py), never its path;
    ``digest=False`` records null (the converter's: a path recorded then may hold other data now)."""
    roots = data if isinstance(data, list) else [data]
    return [{"name": Path(os.path.abspath(r)).name, "dataset_sha256": dataset_sha256(r) if digest else None}
            for r in roots]


def write_weights(path: Path, state: dict) -> None:
    """``state`` (name -> tensor) as safetensors at ``path``, atomically; every tensor as it is (dtype, values)."""
    tensors = {k: v.detach().to("cpu").contiguous().clone() for k, v in state.items()}  # no shared storage
    atomic_write(path, lambda tmp: safetensors.torch.save_file(tensors, str(tmp), metadata={"format": "pt"}))


# Policy fields a checkpoint's config may lack: a config without one is read with its value here, the setting
# its model was trained with (pooled features, no motion dropout, no phase age, raw grounding ids, ...).
LEGACY_POLICY_FIELDS = {"visual_tokens": 1, "motion_dropout": 0.0, "phase_age": False,
                        "grounding_id_embeddings": False, "grounding_memory": False,
                        "target_fix": False}


def write_config(directory: Path, meta: dict) -> None:
    write_json_atomic(Path(directory) / CONFIG_FILE, meta, indent=1, sort_keys=False)


def read_config_json(directory: str | Path) -> dict:
    """The JSON object of ``directory``'s config.json, of any version, read bounded (a regular file of at
    most 64 MiB: a link to /dev/zero or a FIFO is refused unread); :class:`CheckpointError` otherwise."""
    path = Path(directory) / CONFIG_FILE
    if not (path.exists() or path.is_symlink()):  # a FIFO or a link to a device is named by the bounded read
        raise CheckpointError(f"no checkpoint at {directory} (no config.json); train one with "
                              f"`rivervln train --method M --out DIR` or pass --checkpoint")
    try:
        meta = json.loads(read_text_bounded(path, CheckpointError, "checkpoint config"))
    except CheckpointError:  # not a regular file, or over the size cap
        raise
    except RecursionError:
        raise CheckpointError(f"{path} is nested too deeply to be a checkpoint config; re-save or retrain the "
                              "checkpoint") from None
    except ValueError as e:  # JSONDecodeError, bad UTF-8, a number of thousands of digits
        raise CheckpointError(f"{path} is not valid JSON ({str(e)[:200]}); re-save or retrain the checkpoint") from None
    except OSError as e:
        raise CheckpointError(f"{path} cannot be read ({e.strerror or type(e).__name__}); check its permissions "
                              "or copy the checkpoint again") from None
    if not isinstance(meta, dict):
        raise CheckpointError(f"{path} must hold a JSON object")
    return meta


def read_config(directory: str | Path) -> dict:
    """``directory``'s config.json, of the current version, with a backbone name (:func:`read_config_json`)."""
    path = Path(directory) / CONFIG_FILE
    meta = read_config_json(directory)
    if meta.get("format") != FORMAT:
        if "policy" in meta and "format" not in meta:
            raise CheckpointError(f"{directory} is a version-1 checkpoint (processor statistics inside the policy "
                                  f"config); convert it with `{CONVERT_HINT}`")
        raise CheckpointError(f"{path} is not a rivervln checkpoint (format {quoted(meta.get('format'))})")
    if meta.get("version") == 2:
        raise CheckpointError(f"{directory} is a version-2 checkpoint (weights in {LEGACY_WEIGHTS_FILE}, a torch "
                              f"pickle; dataset paths); convert it once with `{CONVERT_HINT}`")
    if meta.get("version") != VERSION:
        raise CheckpointError(f"{directory} has checkpoint version {quoted(meta.get('version'))}; this rivervln reads "
                              f"version {VERSION}")
    check_backbone_record(path, meta)
    return meta


def check_backbone_record(path: Path, meta: dict) -> None:
    """A config's ``backbone``: the name of the feature extractor it was trained on, a non-empty string."""
    name = meta.get("backbone")
    if "backbone" not in meta:
        raise CheckpointError(f"{path} lacks 'backbone' (the feature extractor its model was trained on); "
                              "re-save or retrain the checkpoint")
    if not isinstance(name, str) or not 0 < len(name) <= MAX_BACKBONE_NAME:
        raise CheckpointError(f"{path}: 'backbone' must be the name of a feature extractor (a string of 1 to "
                              f"{MAX_BACKBONE_NAME} characters); got {quoted(name)}; re-save or retrain the checkpoint")


def load(directory: str | Path, backbone: str | None = None) -> Checkpoint:
    """The checkpoint at ``directory``, validated; ``backbone`` (a feature extractor's name) must match
    the one it was trained on when given."""
    meta = read_config(directory)
    policy, stats, method = parse_config(directory, meta, backbone)
    weights = Path(directory) / WEIGHTS_FILE
    _check_present(weights)  # before the model is built
    model = build_policy(policy, stats)
    state = read_weights(weights, limit=weights_limit(model))
    check_state(weights, model, state, method)
    return Checkpoint(model.eval(), policy, stats, method, meta)


def weights_limit(model: nn.Module) -> int:
    """The most bytes a safetensors file of ``model``'s weights can take: its header and every value float64."""
    return MAX_HEADER_BYTES + 8 + MAX_ELEMENT_BYTES * sum(v.numel() for v in model.state_dict().values())


def policy_elements(policy: PolicyConfig, stats: IncrementStats) -> int:
    """The number of values in the state of ``policy``'s model, counted without allocating it."""
    return state_elements(lambda: build_policy(policy, stats))


def check_state(path: Path, model: nn.Module, state: dict, method: str) -> None:
    """Load ``state`` (name -> tensor, read from ``path``) into ``model``: each tensor of a floating dtype
    and finite (:func:`~.weight_checks.state_problem`) and of the model's names and shapes; else
    :class:`CheckpointError`. A float16 or float32 tensor is loaded bit for bit (float16 widened exactly)."""
    problem = state_problem(state)
    if problem is not None and "NaN" in problem:
        raise CheckpointError(f"{path} holds NaN or infinite weights (tensor {problem}): the run that wrote it "
                              "diverged; retrain")
    if problem is not None:
        raise CheckpointError(f"{path}: tensor {problem}; it is not rivervln's weights: copy the checkpoint again "
                              "or retrain")
    try:
        model.load_state_dict({k: v.float() for k, v in state.items()})
    except RuntimeError as e:
        raise CheckpointError(f"{path} does not fit a {method} model with this config "
                              f"({str(e).splitlines()[0][:200]}); it belongs to another method or size") from None


def parse_config(directory, meta: dict, backbone: str | None = None) -> tuple[PolicyConfig, IncrementStats, str]:
    """The policy config, processor statistics and method of the (current-version) config ``meta`` of
    ``directory``, each checked (types, ranges, the method the policy builds, the backbone's and text
    encoder's sizes) before any weight is allocated; :class:`CheckpointError` otherwise."""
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
        raise CheckpointError(f"{directory}/config.json records method {quoted(method)} but its policy config builds "
                              f"{built!r}; fix the record or retrain")
    if backbone is not None and meta.get("backbone") != backbone:
        raise CheckpointError(f"{directory} was trained on {quoted(meta.get('backbone'))} features but this run uses "
                              f"{backbone!r}; retrain on features of the current backbone")
    _check_sizes(directory, policy, meta.get("backbone"))
    return policy, stats, method


def _check_present(path: Path) -> None:
    if not path.is_file() or path.stat().st_size == 0:
        if (path.parent / LEGACY_WEIGHTS_FILE).is_file():
            raise CheckpointError(f"{path.parent} holds {LEGACY_WEIGHTS_FILE} (the version-2 torch pickle) but no "
                                  f"{WEIGHTS_FILE}; convert it once with `{CONVERT_HINT}`")
        raise CheckpointError(f"{path} is missing or empty; copy the checkpoint again or retrain")


def read_weights(path: Path, limit: int) -> dict[str, torch.Tensor]:
    """The tensors of the safetensors file ``path`` (at most ``limit`` bytes, a regular file), each as
    stored. A missing, empty, oversized or truncated file, or one whose header is declared past the file or
    past :data:`MAX_HEADER_BYTES`, is a :class:`CheckpointError` before it is parsed; tensors declared beyond
    the file (or of sizes that overflow) are refused by safetensors' own check, before any is allocated."""
    _check_present(path)
    data = read_bounded(path, CheckpointError, "weights file", limit)  # names a FIFO and an oversized file
    if len(data) < 8:
        raise CheckpointError(f"{path} is {len(data)} bytes, too short for safetensors weights; it is truncated: "
                              "copy the checkpoint again or retrain")
    (header,) = struct.unpack("<Q", data[:8])
    if header > min(MAX_HEADER_BYTES, len(data) - 8):
        raise CheckpointError(f"{path} declares a {header:,}-byte header in a {len(data):,}-byte file (at most "
                              f"{MAX_HEADER_BYTES:,}): it is truncated or no safetensors weights rivervln wrote; "
                              "copy the checkpoint again or retrain")
    problem = header_problem(data[8:8 + header])  # a dtype safetensors does not map (F4) was a KeyError
    if problem is not None:
        raise CheckpointError(f"{path} cannot be read as rivervln's weights ({problem}); copy the checkpoint again "
                              "or retrain")
    try:
        state = safetensors.torch.load(data)
    except (SafetensorError, ValueError, RuntimeError, TypeError, KeyError) as e:
        raise CheckpointError(f"{path} cannot be read as safetensors weights ({type(e).__name__}: "
                              f"{str(e).splitlines()[0][:200] if str(e) else ''}); it is truncated or not "
                              "rivervln's weights: copy the checkpoint again or retrain") from None
    return state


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
    for m, ck in found.items():
        require_method(runs / m, ck.method, m)
    return found


def require_method(directory: str | Path, recorded: str | None, wanted: str) -> None:
    """A checkpoint's results are reported under the method it records, never under another's name: a
    :class:`CheckpointError` where ``recorded`` (its config's ``method``) is not ``wanted``."""
    if recorded != wanted:
        raise CheckpointError(f"{directory} holds a {quoted(recorded)} checkpoint, not {wanted!r}: its results would "
                              f"be reported as {wanted}'s; pass a {wanted} checkpoint (or evaluate it as "
                              f"{quoted(recorded)})")
