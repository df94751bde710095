"""What a training run is computed from, so that a resumed run never continues another run as its own.

``train --out OUT`` resumes from ``OUT/last.pt``. The resume state records the run's inputs
(:func:`training_inputs`): the method and policy configuration, the training configuration but its
epochs (a run may be continued for more), the backbone, each dataset by its content (the SHA-256 of
its ``dataset.json``, which records the checksum of every route's episode file: a copy of a dataset
in another folder is the same data, another build is not), the ``--init`` checkpoint by its content
and the model selection; and the cached features the run reads (:func:`features_sha256`: a SHA-256
over every ``features/<backbone>/<route>.npy`` of its splits, by content, so features re-made or edited
since the run began are another input). A resume whose inputs differ is refused with a :class:`ConfigError` naming
each input that differs (:func:`differences`), before anything is loaded or written.

The datasets of one run are distinct (:func:`distinct_datasets`): one named twice, through a link,
or a copy of it, would have its routes counted twice; each one after the first holds train routes
(:func:`extra_datasets_hold_train`): one without adds nothing.
"""

from __future__ import annotations

import hashlib
import json
import os
import stat
from dataclasses import asdict
from pathlib import Path

from rivervln.data import DatasetFormatError, RiverVLNDataset
from rivervln.errors import ConfigError
from rivervln.perception.feature_cache import feature_path
from rivervln.perception.feature_file import leaves_dataset
from rivervln.tasks.splits import TRAIN, VAL
from rivervln.utils.checksums import sha256_file

RESUMABLE = ("epochs",)  # training-config fields a resumed run may change (it trains on to the new count)
CHECKPOINT_FILES = ("config.json", "model.safetensors")  # what a checkpoint's loader reads (policies/checkpoint.py)


def dataset_sha256(root: str | Path) -> str | None:
    """SHA-256 of a dataset's manifest (None where it has none: its loader names that)."""
    path = Path(root) / "dataset.json"
    return sha256_file(path) if path.is_file() else None


def features_sha256(roots: list, backbone: str) -> list[str | None]:
    """Per dataset, the SHA-256 over the cached ``backbone`` features a training run reads (every route of
    the train split, and of the first dataset's val split: the files :class:`~.feature_samples.FeatureSamples`
    loads), each route by its id and its file's SHA-256, in the manifest's order (missing: "missing", not a
    regular file: "special", a link out of the dataset: "outside", never opened; their loader names them).
    None for a dataset whose manifest does not load (its loader names that). Read once per run: about the
    bytes training loads anyway (paper scale: ~1.5 GB)."""
    out: list[str | None] = []
    for i, root in enumerate(roots):
        try:
            ds = RiverVLNDataset(root)
        except DatasetFormatError:
            out.append(None)
            continue
        digest = hashlib.sha256()
        for split in (TRAIN, VAL) if i == 0 else (TRAIN,):
            for route in ds.route_ids(split):
                digest.update(f"{split}/{route}:{_file_digest(feature_path(root, backbone, route), root)}\n".encode())
        out.append(digest.hexdigest())
    return out


def _file_digest(path: Path, root) -> str:
    if leaves_dataset(path, Path(root)):
        return "outside"  # a link out of the dataset: never read (its loader refuses it)
    try:
        st = os.stat(path)
    except OSError:
        return "missing"
    return sha256_file(path) if stat.S_ISREG(st.st_mode) else "special"  # a FIFO is never opened


def checkpoint_content(directory: str | Path | None) -> str | None:
    """SHA-256 over what a checkpoint's loader reads (its config and weights), by content, not by path."""
    if directory is None:
        return None
    parts = [f"{name}:{sha256_file(Path(directory) / name) if (Path(directory) / name).is_file() else None}"
             for name in CHECKPOINT_FILES]
    return ";".join(parts)


def distinct_datasets(roots: list) -> None:
    """Refuse (:class:`ConfigError`) a dataset given twice: the same folder (by any path to it) or a copy of
    it (the same manifest): its routes would be counted twice in training and statistics."""
    seen: list[tuple[str, str | None, Path]] = []
    for root in roots:
        real, sha = os.path.realpath(root), dataset_sha256(root)
        for real_before, sha_before, before in seen:
            if real == real_before or (sha is not None and sha == sha_before):
                how = "folder" if real == real_before else "manifest (a copy)"
                raise ConfigError(f"{root} is the same dataset as {before} (the same {how}); its routes would be "
                                  "counted twice: name each dataset once (--data, --extra-data)")
        seen.append((real, sha, Path(root)))


def extra_datasets_hold_train(roots: list) -> None:
    """Refuse (:class:`ConfigError`) a dataset after the first (``--extra-data``) whose manifest lists no
    train route: only its train split joins the run, so the run would train as if it were not given."""
    for root in roots[1:]:
        if not RiverVLNDataset(root).route_ids(TRAIN):
            raise ConfigError(f"--extra-data {root} holds no train routes (its manifest lists none): it would add "
                              "nothing to the run; name a dataset with train routes or leave it out")


def training_inputs(roots: list, method: str, policy, cfg, backbone: str, init, selection) -> dict:
    """The inputs of a training run, JSON-ready (what its resume state records)."""
    train = {k: v for k, v in asdict(cfg).items() if k not in RESUMABLE}
    return json.loads(json.dumps({
        "method": method, "policy": policy.to_dict(), "train": train, "backbone": backbone,
        "data": [dataset_sha256(r) for r in roots], "features": features_sha256(roots, backbone),
        "init": checkpoint_content(init), "selection": selection}))


HASHED = ("data", "features", "init")  # inputs known by their content's checksum: named, not quoted
_LABELS = {"method": "method", "policy": "policy configuration", "train": "training configuration",
           "backbone": "backbone", "data": "data (--data, --extra-data)",
           "features": "cached features (features/<backbone>/ of --data and --extra-data: re-made or edited since "
                       "the run began)",
           "init": "--init checkpoint", "selection": "selection (--select-sr)"}


def _value(v) -> str:
    return json.dumps(v) if isinstance(v, str) else str(v)


def differences(saved: dict, inputs: dict) -> list[str]:
    """Each input that differs between ``saved`` and ``inputs``, in words (``seed (0 then, 1 now)``)."""
    out = []
    for key in inputs:
        then, now = saved.get(key), inputs[key]
        if then == now:
            continue
        if key == "train" and isinstance(then, dict):
            out += [f"{k} ({_value(then.get(k))} then, {_value(now.get(k))} now)"
                    for k in sorted(set(then) | set(now)) if then.get(k) != now.get(k)]
        elif key == "policy" and isinstance(then, dict):
            names = sorted(k for k in set(then) | set(now) if then.get(k) != now.get(k))
            out.append(f"policy configuration (differs in {', '.join(names)})")
        elif key == "features" and then is None:
            out.append("cached features (not recorded: an older rivervln wrote the resume state)")
        elif key in HASHED or isinstance(now, (dict, list)) or isinstance(then, (dict, list)):
            out.append(_LABELS.get(key, key))
        else:
            out.append(f"{_LABELS.get(key, key)} ({_value(then)} then, {_value(now)} now)")
    return out
