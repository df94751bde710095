"""What every tensor rivervln loads into a model must be, and how much a weights file may expand to.

A policy's weights are floating point (float32 parameters): a stored tensor is float16, bfloat16,
float32 or float64 (:data:`FLOAT_DTYPES`; the shipped checkpoints hold float16 and float32), each value
finite once it is the parameter's float32 (a float64 of 1e300 is not). A complex tensor (whose NaN the
real-only checks missed), an integer or boolean one (``load_state_dict`` would copy it into a float
parameter), or a safetensors dtype this rivervln does not know (``F4``, ``F8_E8M0``: a ``KeyError``
in the safetensors loader) is refused by name (:func:`tensor_problem`, :func:`header_problem`).

A torch file (``model.pt`` of checkpoint format v2, a run's ``last.pt``) is a zip: its members'
uncompressed sizes are checked against what the model's state can be (:func:`zip_problem`) before
``torch.load`` inflates them (a 1.5 MB deflated ``model.pt`` expanded to 1.6 GB; a 20 MB ``last.pt``
to 6.7 GB). :func:`state_elements` counts a policy's weights without allocating them.
"""

from __future__ import annotations

import json
import os
import zipfile

import torch

from rivervln.config import quoted
from rivervln.utils.bounded_read import MiB

FLOAT_DTYPES = {"F16": torch.float16, "BF16": torch.bfloat16, "F32": torch.float32, "F64": torch.float64}
ACCEPTED = "float16, bfloat16, float32 or float64"
MAX_ELEMENT_BYTES = 8  # the widest dtype a weight may have (float64): bounds a file by the model's size
TORCH_FILE_SLACK = 4 * MiB  # a torch zip's members besides the tensors (its pickle, version; ours: a few kB)


def state_elements(build) -> int:
    """The number of values in the state dict of the module ``build()`` makes, made on the meta device
    (nothing allocated: a config's size is checked before its model exists)."""
    with torch.device("meta"):
        module = build()
    return sum(v.numel() for v in module.state_dict().values())


def tensor_problem(name: str, tensor) -> str | None:
    """What is wrong with a weight ``name`` of a model's float32 parameters, if anything: not a tensor, not
    of a floating dtype (:data:`FLOAT_DTYPES`), or NaN or infinite as float32."""
    if not torch.is_tensor(tensor):
        return f"{quoted(name)} is a {type(tensor).__name__}, not a tensor"
    if tensor.dtype not in FLOAT_DTYPES.values():
        return f"{quoted(name)} is of dtype {str(tensor.dtype).removeprefix('torch.')}, not {ACCEPTED}"
    if not bool(tensor.float().isfinite().all()):
        return f"{quoted(name)} holds NaN or infinite values"
    return None


def state_problem(state: dict) -> str | None:
    """The first :func:`tensor_problem` of a flat name -> tensor dict, with how many tensors have one."""
    problems = [p for k, v in state.items() if (p := tensor_problem(str(k), v)) is not None]
    if not problems:
        return None
    return problems[0] + (f" (and {len(problems) - 1} more tensors)" if len(problems) > 1 else "")


def header_problem(header: bytes) -> str | None:
    """What is wrong with a safetensors header (its JSON, already bounded) before safetensors parses it: not
    a JSON object of tensor entries, or a tensor whose dtype is none of :data:`FLOAT_DTYPES`."""
    try:
        entries = json.loads(header)
    except (ValueError, RecursionError) as e:
        return f"its header is not JSON ({type(e).__name__})"
    if not isinstance(entries, dict):
        return "its header is not a JSON object"
    for name, entry in entries.items():
        if name == "__metadata__":
            continue
        dtype = entry.get("dtype") if isinstance(entry, dict) else None
        if dtype not in FLOAT_DTYPES:
            return f"tensor {quoted(name)} is of dtype {quoted(dtype)}, not {ACCEPTED} ({', '.join(FLOAT_DTYPES)})"
    return None


def zip_problem(path: str | os.PathLike, limit: int, what: str = "its model's weights") -> str | None:
    """What keeps the torch file ``path`` from being loaded within ``limit`` bytes, if anything: not a zip
    (what ``torch.save`` writes), or members that would inflate past ``limit`` (their declared uncompressed
    sizes, which torch's reader allocates and checks the data against)."""
    try:
        with zipfile.ZipFile(path) as archive:
            members = archive.infolist()
    except (zipfile.BadZipFile, zipfile.LargeZipFile, ValueError, EOFError) as e:
        return f"not a torch zip file ({type(e).__name__})"
    total = sum(m.file_size for m in members)
    if total > limit:
        return (f"its {len(members):,} zip members would take {total:,} bytes uncompressed, more than the {limit:,} "
                f"{what} can be")
    return None
