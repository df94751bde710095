"""Copy trained runs into src/rivervln/checkpoints/ (the shipped checkpoints, package data; weights as
float16) and write the model card.

    python scripts/ship_checkpoints.py --runs RUNS --table1 TABLE1.json [--closed-loop EVAL_INFO.json]

RUNS holds one `rivervln train` output folder per method; TABLE1.json is `rivervln eval offline --out`.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import shutil
from pathlib import Path

from rivervln.evaluation.offline import NAMES, PAPER_TABLE_I
from rivervln.policies import checkpoint

ROOT = Path(__file__).resolve().parents[1]


def ship(run: Path, dest: Path) -> dict:
    dest.mkdir(parents=True, exist_ok=True)
    weights = run / checkpoint.WEIGHTS_FILE
    state = checkpoint.read_weights(weights, limit=2 * weights.stat().st_size)
    checkpoint.write_weights(dest / checkpoint.WEIGHTS_FILE,
                             {k: v.half() if v.is_floating_point() else v for k, v in state.items()})
    shutil.copy(run / "config.json", dest / "config.json")  # the datasets by name and digest: no path
    shutil.copy(run / "metrics.csv", dest / "metrics.csv")
    checkpoint.load(dest)  # the shipped copy loads and validates
    rows = list(csv.DictReader((run / "metrics.csv").open()))
    return {"epochs": len(rows), "seconds": sum(float(r["seconds"]) for r in rows),
            "size_mb": (dest / checkpoint.WEIGHTS_FILE).stat().st_size / 2**20,
            "config": json.loads((run / "config.json").read_text())}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=Path, required=True)
    ap.add_argument("--table1", type=Path, required=True)
    ap.add_argument("--out", type=Path, default=ROOT / "src" / "rivervln" / "checkpoints")
    args = ap.parse_args()
    table = json.loads(args.table1.read_text())
    info = {m: ship(args.runs / m, args.out / m) for m in PAPER_TABLE_I if (args.runs / m / "config.json").exists()}
    lines = [
        "# Shipped checkpoints (model card)",
        "",
        "One folder per method of the paper's Table I: `model.safetensors` (the weights in safetensors, float16; "
        "`rivervln.policies.checkpoint.load(folder)` validates `config.json` and loads it), "
        "`config.json` (checkpoint format v3: method, policy config, the processor's statistics from the train "
        "split, training config, the datasets by folder name and manifest digest (no path), backbone, the best "
        "epoch's metrics; docs/models.md) and "
        "`metrics.csv` (one row per epoch). `rivervln demo` and `rivervln eval closed-loop` use them.",
        "",
        "## How they were made",
        "",
        "- Data: the `paper`-scale build, dataset seed 0: `rivervln dataset build --out DIR --scale paper "
        "--workers 2` (260 routes; docs/dataset.md), then `rivervln features DIR` "
        "(EfficientNet-Lite0 at 256x144, float16).",
        "- Training, each method M: `OMP_NUM_THREADS=1 rivervln train --data DIR --method M --config cpu "
        "--seed 0 --out RUNS/M`. The `cpu` config: AdamW, lr 3e-4, weight decay 1e-4, batch 32, no "
        "accumulation, 4 epochs, one of each frame's four instructions per epoch, best-Val checkpoint "
        "(docs/models.md).",
        f"- Machine: {os.cpu_count()} CPU cores ({platform.processor() or platform.machine()}), no GPU; two "
        "trainings ran side by side, one thread each.",
        "- Then: `python scripts/ship_checkpoints.py --runs RUNS --table1 TABLE1.json` (this file); "
        "TABLE1.json from `rivervln eval offline --data DIR --runs RUNS --out TABLE1.json`.",
        "",
        "## The checkpoints and their Table I rows (Val, ours / the paper's)",
        "",
        "| Method | Epochs (best) | Wall time | Size | Teacher ADE (m) | Anchor Yaw Err. (°) | Rec. ADE (m) | "
        "Rec. FDE (m) | Exec. Yaw Err. (°) |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    keys = ("teacher_ade", "anchor_yaw_err", "rec_ade", "rec_fde", "exec_yaw_err")
    for m, i in info.items():
        row, paper = table.get(m, {}), PAPER_TABLE_I[m]
        cells = " | ".join(f"{row[k]:.3f} / {p:.3f}" if k in row else f"– / {p:.3f}" for k, p in zip(keys, paper,
                                                                                                   strict=True))
        best = i["config"]["best"].get("epoch")
        lines.append(f"| {NAMES[m]} | {i['epochs']} ({best}) | {i['seconds'] / 60:.1f} min | {i['size_mb']:.1f} MB | "
                     f"{cells} |")
    (args.out / "README.md").write_text("\n".join(lines) + "\n")
    print((args.out / "README.md").read_text())


if __name__ == "__main__":
    main()
