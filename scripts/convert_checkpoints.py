"""Convert version-1 checkpoints (processor statistics inside the policy config, no method recorded)
to the current format (rivervln.policies.checkpoint), in place; the weights are untouched.

    python scripts/convert_checkpoints.py src/rivervln/checkpoints/*
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from rivervln.policies import checkpoint
from rivervln.policies.configuration import PolicyConfig
from rivervln.policies.processor import IncrementStats
from rivervln.policies.registry import method_of


def convert(directory: Path) -> str:
    meta = json.loads((directory / "config.json").read_text())
    if meta.get("format") == checkpoint.FORMAT:
        return f"{directory}: already version {meta.get('version')}"
    policy = dict(meta["policy"])
    stats = IncrementStats(tuple(policy.pop("increment_mean")), tuple(policy.pop("increment_std")))
    cfg = PolicyConfig.from_dict(policy)
    method = method_of(cfg)
    new = {"format": checkpoint.FORMAT, "version": checkpoint.VERSION, "method": method, "policy": cfg.to_dict(),
           "processor": stats.to_dict(), "train": meta["train"], "data": meta["data"], "backbone": meta["backbone"],
           "best": meta.get("best")}
    checkpoint.write_config(directory, new)
    checkpoint.load(directory)  # the converted checkpoint loads and validates
    return f"{directory}: converted ({method})"


if __name__ == "__main__":
    for arg in sys.argv[1:]:
        print(convert(Path(arg)))
