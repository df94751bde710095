"""Convert older checkpoints to the current format (rivervln.policies.checkpoint, version 3), in place;
every tensor is kept as it is (the same names, dtypes and bytes).

    python scripts/convert_checkpoints.py src/rivervln/checkpoints/*/

- version 1 (the processor's statistics inside the policy config, no method recorded): the config is
  rewritten in the current layout;
- version 2 (the weights in ``model.pt``, a torch pickle read with ``weights_only=True``; the datasets'
  paths): ``model.pt`` becomes ``model.safetensors``, checked tensor by tensor against it, and
  ``model.pt`` is removed only once the new file is written, read back equal and the checkpoint loads;
  each dataset path is recorded by its folder's name (a path names one machine's folders), its digest
  null (what that path holds now need not be what the checkpoint was trained on).

Everything is checked before anything is written: the config read bounded (a regular file of at most
64 MiB) and in the current layout as the loader checks it (types, ranges, method, backbone), the weights
(``model.pt``'s zip members at most what the config's model can take uncompressed, every tensor a finite
float of the model's names and shapes). A version-3 folder is left as it is; one that also holds a
``model.pt`` is refused untouched, unless that ``model.pt`` holds exactly its weights (a conversion cut
short after its config was written), which is then removed. A ``model.safetensors`` found beside
``model.pt`` is kept only where it holds exactly ``model.pt``'s tensors (one this converter wrote), and
refused otherwise, never overwritten. A conversion that fails leaves the folder as it was.

A conversion cut short is finished by running it again: ``model.pt`` stays the source until it is gone.
"""

from __future__ import annotations

import sys
from pathlib import Path

import torch

from rivervln.config import quoted
from rivervln.errors import CheckpointError, ConfigError
from rivervln.policies import checkpoint
from rivervln.policies.configuration import PolicyConfig
from rivervln.policies.modeling import build_policy
from rivervln.policies.processor import IncrementStats
from rivervln.policies.registry import method_of
from rivervln.policies.weight_checks import MAX_ELEMENT_BYTES, TORCH_FILE_SLACK, zip_problem
from rivervln.utils.atomic import atomic_write
from rivervln.utils.bounded_read import read_bounded, regular_file


def current_config(meta: dict) -> dict:
    """``meta`` (a checkpoint config of version 1, 2 or 3) in the current layout; :class:`CheckpointError`
    for one that lacks a key or has one of the wrong type."""
    try:
        return _current_config(meta)
    except KeyError as e:
        raise CheckpointError(f"its config lacks {quoted(e.args[0] if e.args else e)}; nothing to convert") from None
    except ConfigError as e:
        raise CheckpointError(f"its config: {e}") from None


def _current_config(meta: dict) -> dict:
    if meta.get("format") != checkpoint.FORMAT:  # version 1
        policy = meta["policy"]
        if not isinstance(policy, dict):
            raise CheckpointError(f"its version-1 'policy' is {quoted(policy)}, not an object")
        policy = dict(policy)
        stats = IncrementStats.from_dict({"increment_mean": policy.pop("increment_mean", None),
                                          "increment_std": policy.pop("increment_std", None)})
        cfg = PolicyConfig.from_dict(policy)
        meta = {"format": checkpoint.FORMAT, "version": 2, "method": method_of(cfg), "policy": cfg.to_dict(),
                "processor": stats.to_dict(), "train": meta["train"], "data": meta["data"],
                "backbone": meta["backbone"], "best": meta.get("best")}
    if meta.get("version") == 2:
        data = meta.get("data")
        paths = data if isinstance(data, list) else [data]
        if not all(isinstance(p, str) for p in paths):
            raise CheckpointError(f"its version-2 'data' is {quoted(data)}, not a dataset path or a list of them")
        meta = meta | {"version": checkpoint.VERSION, "data": checkpoint.data_record(paths, digest=False)}
    if meta.get("version") != checkpoint.VERSION:
        raise CheckpointError(f"it has checkpoint version {quoted(meta.get('version'))}; this converter reads "
                              f"versions 1 to {checkpoint.VERSION}")
    return meta


def legacy_tensors(path: Path, limit: int | None = None) -> dict[str, torch.Tensor]:
    """The flat name -> tensor dict in a version-2 ``model.pt`` (no pickle runs: ``weights_only=True``): a
    regular file whose zip members take at most ``limit`` bytes uncompressed (a deflated one of 1.5 MB
    held 1.6 GB), checked before torch inflates them."""
    try:
        size = regular_file(path, CheckpointError, "legacy weights file").st_size
    except OSError as e:
        raise CheckpointError(f"{path} cannot be read ({e.strerror or type(e).__name__})") from None
    if limit is not None:
        problem = f"{size:,} bytes, more than the {limit:,}" if size > limit else zip_problem(path, limit)
        if problem:
            raise CheckpointError(f"{path} cannot be read as this checkpoint's weights ({problem}); it is not the "
                                  "weights of the model its config describes: nothing is converted")
    try:
        state = torch.load(path, weights_only=True, map_location="cpu")
    except Exception as e:  # torch.load raises many kinds for a damaged file
        raise CheckpointError(f"{path} cannot be read as plain weights ({type(e).__name__}); it is truncated or "
                              "not a state dict, so there is nothing to convert: retrain") from None
    if not isinstance(state, dict) or not all(isinstance(k, str) and torch.is_tensor(v) for k, v in state.items()):
        raise CheckpointError(f"{path} is not a flat name -> tensor dict; nothing to convert")
    return dict(state)


def _raw(t: torch.Tensor) -> bytes:
    return t.detach().contiguous().reshape(-1).view(torch.uint8).numpy().tobytes()


def differing_tensors(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor]) -> list[str]:
    """The names whose tensors differ between ``a`` and ``b`` in anything (missing, dtype, shape, bytes)."""
    return sorted(k for k in set(a) | set(b) if k not in a or k not in b or a[k].dtype != b[k].dtype
                  or a[k].shape != b[k].shape or _raw(a[k]) != _raw(b[k]))


def _present(path: Path) -> bool:
    return path.exists() or path.is_symlink()


def _weights_of(directory: Path, meta: dict):
    """(the model the current-layout ``meta`` describes, the most bytes its weights take as float64)."""
    policy, stats, _ = checkpoint.parse_config(directory, meta)
    model = build_policy(policy, stats)
    return model, MAX_ELEMENT_BYTES * sum(v.numel() for v in model.state_dict().values())


def _existing_weights(weights: Path, model) -> dict[str, torch.Tensor]:
    if weights.is_symlink() or not weights.is_file():
        raise CheckpointError(f"{weights} is a link or not a file; the converter writes no weights through it: "
                              "move it away")
    return checkpoint.read_weights(weights, limit=checkpoint.weights_limit(model))


def _finish_v3(directory: Path, legacy: Path) -> str:
    """A version-3 folder that also holds ``model.pt``: that file removed only where it holds exactly the
    checkpoint's weights (a conversion cut short after its config), else refused, nothing touched."""
    keep = (f"{directory} is already version {checkpoint.VERSION} (its weights are {checkpoint.WEIGHTS_FILE}) but "
            f"also holds {legacy.name}, which is not those weights; nothing was changed: move {legacy.name} away")
    try:
        model = checkpoint.load(directory).model
        limit = checkpoint.weights_limit(model)
        old = legacy_tensors(legacy, limit + TORCH_FILE_SLACK)
        new = checkpoint.read_weights(directory / checkpoint.WEIGHTS_FILE, limit)
    except CheckpointError as e:
        raise CheckpointError(f"{keep} ({e})") from None
    if differing_tensors(old, new):
        raise CheckpointError(keep)
    legacy.unlink()
    return f"{directory}: finished an interrupted conversion to version {checkpoint.VERSION} (removed {legacy.name})"


def convert(directory: Path) -> str:
    """Convert the checkpoint folder ``directory`` in place (the module's doc); :class:`CheckpointError`,
    with the folder as it was, for one it cannot convert."""
    directory = Path(directory)
    config = directory / checkpoint.CONFIG_FILE
    meta = checkpoint.read_config_json(directory)  # bounded: a link to /dev/zero or a FIFO is refused unread
    legacy = directory / checkpoint.LEGACY_WEIGHTS_FILE
    weights = directory / checkpoint.WEIGHTS_FILE
    if meta.get("format") == checkpoint.FORMAT and meta.get("version") == checkpoint.VERSION:
        if not _present(legacy):
            return f"{directory}: already version {checkpoint.VERSION}"
        return _finish_v3(directory, legacy)
    new = current_config(meta)
    checkpoint.check_backbone_record(config, new)
    model, limit = _weights_of(directory, new)  # before any weight is read: what the config's model can take
    if _present(legacy):
        source, state = legacy, legacy_tensors(legacy, limit + TORCH_FILE_SLACK)
    elif _present(weights):
        source, state = weights, _existing_weights(weights, model)
    else:
        raise CheckpointError(f"{directory} holds neither {legacy.name} nor {weights.name}: there are no weights to "
                              "convert; copy the checkpoint again")
    checkpoint.check_state(source, model, state, new["method"])  # finite floats that fit, before anything is written
    write = source == legacy and not _present(weights)
    if source == legacy and not write and differing_tensors(state, _existing_weights(weights, model)):
        raise CheckpointError(f"{directory} holds {legacy.name} and a {weights.name} with other weights; the converter "
                              "overwrites no file it did not write: nothing was changed; move one of them away")
    original = read_bounded(config, CheckpointError, "checkpoint config")
    rewritten = False
    try:
        if write:
            checkpoint.write_weights(weights, state)
            differ = differing_tensors(state, checkpoint.read_weights(weights, limit=checkpoint.weights_limit(model)))
            if differ:
                raise CheckpointError(f"{weights} differs from {legacy} in {differ[:3]}; {legacy} is kept")
        rewritten = True
        checkpoint.write_config(directory, new)
        checkpoint.load(directory)  # the converted checkpoint loads and validates
    except BaseException:  # the folder as it was: its config, and no weights file of this run's
        if rewritten:
            atomic_write(config, lambda tmp: tmp.write_bytes(original))
        if write:
            weights.unlink(missing_ok=True)
        raise
    if source == legacy:
        legacy.unlink()
    return f"{directory}: converted to version {checkpoint.VERSION} ({new['method']})"


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    for arg in sys.argv[1:]:
        try:
            print(convert(Path(arg)))
        except (CheckpointError, OSError, ValueError) as e:
            sys.exit(f"{arg}: not converted: {type(e).__name__}: {e}")
