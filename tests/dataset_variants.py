"""Datasets made from the tiny one for tests of what a changed input is refused as."""

import json
import shutil


def other_dataset(root, tmp_path):
    """Another dataset: ``root`` less its train route train_0002 (its manifest differs)."""
    other = tmp_path / "other"
    shutil.copytree(root, other, ignore=shutil.ignore_patterns("train_0002*"))
    manifest = json.loads((other / "dataset.json").read_text())
    manifest["splits"]["train"].remove("train_0002")
    manifest["episode_sha256"].pop("train_0002")
    (other / "dataset.json").write_text(json.dumps(manifest))
    return other
