"""What an evaluation's episodes were computed from, so that a resumed run never reports one thing as another.

``eval closed-loop`` reuses the episode records already in ``OUT/episodes/<method>/`` (a run that was
interrupted resumes). A record is only this run's result if every input of its episode is this run's:
its spec (compared per record) and, for the whole method folder, the method, the content of its
checkpoint (SHA-256 over every file of the folder, not its path), the runtime, the closed-loop
configuration and the rivervln version. Those are kept beside the folder, in
``OUT/episodes/<method>.inputs.json``; a folder holding records of other inputs (or records without
that file) is refused with
:class:`EvaluationInputsError` before any episode runs. The file is one of the evaluation's outputs,
written through OUT's ledger (:mod:`rivervln.utils.owned_outputs`): a file of its name that the
evaluation did not write is never overwritten, records or not.
"""

from __future__ import annotations

import hashlib
import json
from importlib import metadata
from pathlib import Path

from rivervln.data.integrity import sha256_file
from rivervln.errors import RiverVLNError
from rivervln.utils.bounded_read import read_text_bounded
from rivervln.utils.owned_outputs import OwnedOutputs

INPUTS_SUFFIX = ".inputs.json"
INPUT_KEYS = ("method", "checkpoint_sha256", "runtime", "config", "rivervln")  # what method_inputs records


class EvaluationInputsError(RiverVLNError, ValueError):
    """An output folder holds episode records computed from other inputs than this run's."""


def checkpoint_sha256(checkpoint: str | Path | None) -> str | None:
    """SHA-256 over a checkpoint folder's files (their names and bytes), or of a checkpoint file; None for none."""
    if checkpoint is None:
        return None
    root = Path(checkpoint)
    files = sorted(p for p in root.rglob("*") if p.is_file()) if root.is_dir() else [root]
    digest = hashlib.sha256()
    for path in files:
        digest.update(path.relative_to(root).as_posix().encode() if root.is_dir() else b"")
        digest.update(b"\0" + sha256_file(path).encode())
    return digest.hexdigest()


def method_inputs(method: str, checkpoint: str | Path | None, runtime: str, config: dict) -> dict:
    """The inputs every episode of ``method`` in one run shares (JSON-ready)."""
    try:
        version = metadata.version("rivervln")
    except metadata.PackageNotFoundError:  # pragma: no cover - run from a bare source tree
        version = "unknown"
    return {"method": method, "checkpoint_sha256": checkpoint_sha256(checkpoint), "runtime": runtime,
            "config": json.loads(json.dumps(config)), "rivervln": version}


def inputs_path(folder: Path) -> Path:
    """Where the inputs of the episodes in ``folder`` (``OUT/episodes/<method>``) are kept."""
    return Path(folder).parent / f"{Path(folder).name}{INPUTS_SUFFIX}"


def inputs_name(method: str) -> str:
    """The inputs file of ``method``'s episodes, relative to OUT (a name in OUT's ledger)."""
    return f"episodes/{method}{INPUTS_SUFFIX}"


def is_inputs_record(path: Path, method: str) -> bool:
    """Whether ``path`` is a record of ``method``'s inputs as :func:`method_inputs` writes it (how an
    evaluation knows its own where the ledger does not record it)."""
    try:
        data = json.loads(read_text_bounded(path, EvaluationInputsError, "record of inputs"))
    except (OSError, ValueError, RecursionError):
        return False
    return isinstance(data, dict) and set(data) == set(INPUT_KEYS) and data["method"] == method


def inputs_records(out: Path) -> list[Path]:
    """The records of methods' inputs in ``out/episodes`` (an evaluation's own, known by their content)."""
    return [p for p in sorted((Path(out) / "episodes").glob(f"*{INPUTS_SUFFIX}"))
            if is_inputs_record(p, p.name[:-len(INPUTS_SUFFIX)])]


def claim_method_folder(folder: Path, inputs: dict, owned: OwnedOutputs) -> bool:
    """Make ``folder`` (``OUT/episodes/<method>``) this run's: record ``inputs`` where it holds no episodes
    yet, check them where it does; :class:`EvaluationInputsError` names what differs otherwise. The
    record is written through ``owned``, OUT's ledger (a file there that the ledger does not vouch for
    is a :class:`~rivervln.utils.owned_outputs.ForeignOutputError`). Returns whether the record of the
    inputs is new (a failed run removes it again: :func:`release_unused`)."""
    folder = Path(folder)
    saved_path = inputs_path(folder)
    records = list(folder.glob("*.json")) if folder.is_dir() else []
    saved = None
    if saved_path.is_file():
        try:
            saved = json.loads(read_text_bounded(saved_path, EvaluationInputsError, "record of inputs"))
        except (OSError, ValueError, RecursionError):
            saved = None
    if records and saved != inputs:
        if not isinstance(saved, dict):
            what = f"no readable {saved_path.name} (they may be of another checkpoint or configuration)"
        else:
            what = "another " + ", ".join(k.replace("_sha256", "") for k in inputs if saved.get(k) != inputs[k])
        raise EvaluationInputsError(
            f"{folder} holds {len(records)} episode records of {what}; this run's results would be mixed with "
            f"them. Choose a new --out, or delete {folder} to run {inputs['method']} again")
    new = not saved_path.exists()
    owned.write_json(saved_path.relative_to(owned.root).as_posix(), inputs)
    return new


def release_unused(folder: Path) -> None:
    """Remove the record of ``folder``'s inputs where no episode was written under it (a run that failed
    before its first episode leaves nothing behind)."""
    folder = Path(folder)
    if not (folder.is_dir() and any(folder.glob("*.json"))):
        inputs_path(folder).unlink(missing_ok=True)
