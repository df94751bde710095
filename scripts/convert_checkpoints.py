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

A conversion cut short is finished by running it again: ``model.pt`` stays the source until it is gone.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import torch

from rivervln.errors import CheckpointError
from rivervln.policies import checkpoint
from rivervln.policies.configuration import PolicyConfig
from rivervln.policies.processor import IncrementStats
from rivervln.policies.registry import method_of


def current_config(meta: dict) -> dict:
    """``meta`` (a checkpoint config of version 1, 2 or 3) in the current layout."""
    if meta.get("format") != checkpoint.FORMAT:  # version 1
        policy = dict(meta["policy"])
        stats = IncrementStats(tuple(policy.pop("increment_mean")), tuple(policy.pop("increment_std")))
        cfg = PolicyConfig.from_dict(policy)
        meta = {"format": checkpoint.FORMAT, "version": 2, "method": method_of(cfg), "policy": cfg.to_dict(),
                "processor": stats.to_dict(), "train": meta["train"], "data": meta["data"],
                "backbone": meta["backbone"], "best": meta.get("best")}
    if meta.get("version") == 2:
        data = meta.get("data")
        paths = data if isinstance(data, list) else [data]
        if not all(isinstance(p, str) for p in paths):
            raise CheckpointError(f"its version-2 'data' is {data!r}, not a dataset path or a list of them")
        meta = meta | {"version": checkpoint.VERSION, "data": checkpoint.data_record(paths, digest=False)}
    return meta


def legacy_tensors(path: Path) -> dict[str, torch.Tensor]:
    """The flat name -> tensor dict in a version-2 ``model.pt`` (no pickle runs: ``weights_only=True``)."""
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


def convert(directory: Path) -> str:
    directory = Path(directory)
    meta = json.loads((directory / checkpoint.CONFIG_FILE).read_text())
    legacy = directory / checkpoint.LEGACY_WEIGHTS_FILE
    if meta.get("format") == checkpoint.FORMAT and meta.get("version") == checkpoint.VERSION and not legacy.exists():
        return f"{directory}: already version {checkpoint.VERSION}"
    new = current_config(meta)
    weights = directory / checkpoint.WEIGHTS_FILE
    if legacy.exists():
        state = legacy_tensors(legacy)
        checkpoint.write_weights(weights, state)
        differ = differing_tensors(state, checkpoint.read_weights(weights, limit=2 * weights.stat().st_size))
        if differ:
            raise CheckpointError(f"{weights} differs from {legacy} in {differ[:3]}; {legacy} is kept")
    checkpoint.write_config(directory, new)
    checkpoint.load(directory)  # the converted checkpoint loads and validates
    if legacy.exists():
        legacy.unlink()
    return f"{directory}: converted to version {checkpoint.VERSION} ({new['method']})"


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    for arg in sys.argv[1:]:
        try:
            print(convert(Path(arg)))
        except (CheckpointError, OSError, ValueError, KeyError) as e:
            sys.exit(f"{arg}: not converted: {type(e).__name__}: {e}")
