"""Copy the recipe's DAgger runs into src/rivervln/checkpoints/ (the shipped checkpoints, package data) and
write the model card.

    python scripts/ship_checkpoints.py --dagger WORK/dg --table1 TABLE1.json [--times WORK/times.txt]

WORK/dg holds one `rivervln dagger` output folder per run (`bash scripts/retrain_all.sh WORK`): named
after its method, or `<method>-s<seed>` where a method ran from several training seeds; each method's
shipped checkpoint is the `best/` of its run with the highest selection SR (ties: the lower seed).
TABLE1.json is `rivervln eval offline --data WORK/paper --runs src/rivervln/checkpoints --out TABLE1.json`,
run on the shipped copies (so: this script without --table1, that command, then this script again).
Weights are copied as they were evaluated (float32), byte for byte.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import shutil
from pathlib import Path

from rivervln.evaluation.offline import NAMES, PAPER_TABLE_I
from rivervln.policies import checkpoint

ROOT = Path(__file__).resolve().parents[1]
FILES = ("config.json", "metrics.csv", checkpoint.WEIGHTS_FILE)


def runs_of(dagger: Path) -> dict[str, list[dict]]:
    """method -> its finished DAgger runs: name, seed, rounds (from dagger.json), best round and SR."""
    out: dict[str, list[dict]] = {}
    for folder in sorted(p for p in dagger.iterdir() if (p / "dagger.json").is_file() and (p / "best").is_dir()):
        log = json.loads((folder / "dagger.json").read_text())
        method = log["inputs"]["method"]
        if not re.fullmatch(rf"{re.escape(method)}(-s\d+)?", folder.name):
            raise SystemExit(f"{folder}: a run of {method} must be named {method} or {method}-s<seed>")
        rounds = sorted(log["rounds"], key=lambda r: r["round"])
        best = max(rounds, key=lambda r: (r["val_sr"], r["round"]))
        out.setdefault(method, []).append({"name": folder.name, "folder": folder, "seed": log["inputs"]["seed"],
                                           "rounds": rounds, "best": best})
    return out


def pick(runs: list[dict]) -> dict:
    return max(runs, key=lambda r: (r["best"]["val_sr"], -r["seed"]))


def ship(run: dict, dest: Path) -> None:
    dest.mkdir(parents=True, exist_ok=True)
    for name in FILES:
        shutil.copyfile(run["folder"] / "best" / name, dest / name)
    checkpoint.load(dest)  # the shipped copy loads and validates


def card(chosen: dict[str, dict], every: dict[str, list[dict]], table: dict, times: str) -> list[str]:
    lines = [
        "# Shipped checkpoints (model card)",
        "",
        "One folder per method of the paper's Table I: `model.safetensors` (the weights, float32, exactly the "
        "evaluated ones), `config.json` (checkpoint format v3: method, policy config, the processor's statistics "
        "from the train split, training config, the datasets by name and manifest digest, backbone, the best "
        "epoch's metrics; docs/models.md) and `metrics.csv` (one row per epoch of the shipped round). "
        "`rivervln.policies.checkpoint.load(folder)` validates and loads one; `rivervln demo` and `rivervln eval "
        "closed-loop` use them.",
        "",
        "## How they were made: one recipe, six methods",
        "",
        "`bash scripts/retrain_all.sh WORK` (the script says each step): the `paper`-scale build of dataset seed 0 "
        "and its features; then per method one `rivervln dagger --rounds 1 --betas 0.5 --init-epochs 3 "
        "--round-epochs 3 --selection-trials 6` run, every epoch scored by closed-loop SR on the same 36 Val "
        "selection episodes and the best epoch of either round kept; PGT-NAV from two training seeds, the one "
        "with the higher selection SR shipped. Then `rivervln eval offline --data WORK/paper --runs "
        "src/rivervln/checkpoints --out TABLE1.json` and `python scripts/ship_checkpoints.py --dagger WORK/dg "
        "--table1 TABLE1.json --times WORK/times.txt` (this file).",
        "",
        f"Machine: {os.cpu_count()} CPU cores ({platform.processor() or platform.machine()}), no GPU, one thread "
        "per process (`OMP_NUM_THREADS=1`).",
        "",
        "## The runs",
        "",
        "| Run | Round | β | Rollouts (frames, expert-mixed success) | Best epoch | Selection SR | Wall time |",
        "| --- | ---: | ---: | --- | ---: | ---: | ---: |",
    ]
    for method in PAPER_TABLE_I:
        for run in every.get(method, []):
            for r in run["rounds"]:
                rollouts = (f"{r['routes']} ({r['frames']:,}, {r['success']:.2f})" if r["round"] else "–")
                mark = " **shipped**" if run is chosen[method] and r is run["best"] else ""
                beta = "–" if r["beta"] is None else r["beta"]
                lines.append(f"| {run['name']} | {r['round']} | {beta} | {rollouts} | {r['best_epoch']} | "
                             f"{r['val_sr']:.3f}{mark} | {r['seconds'] / 60:.1f} min |")
    lines += ["", "The build's and the features' times, and each run's in all (`WORK/times.txt`):", "", "```",
              times.strip(), "```", "",
              "## Table I of the shipped checkpoints (Val, ours / the paper's)", "",
              "| Method | Teacher ADE (m) | Anchor Yaw Err. (°) | Rec. ADE (m) | Rec. FDE (m) | Exec. Yaw Err. (°) |",
              "| --- | ---: | ---: | ---: | ---: | ---: |"]
    keys = ("teacher_ade", "anchor_yaw_err", "rec_ade", "rec_fde", "exec_yaw_err")
    for m in chosen:
        row, paper = table.get(m, {}), PAPER_TABLE_I[m]
        cells = " | ".join(f"{row[k]:.3f} / {p:.3f}" if k in row else f"– / {p:.3f}"
                           for k, p in zip(keys, paper, strict=True))
        lines.append(f"| {NAMES[m]} | {cells} |")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--dagger", type=Path, required=True)
    ap.add_argument("--table1", type=Path, help="Table I of the shipped copies (run this script once without it)")
    ap.add_argument("--times", type=Path)
    ap.add_argument("--out", type=Path, default=ROOT / "src" / "rivervln" / "checkpoints")
    args = ap.parse_args()
    every = runs_of(args.dagger)
    missing = [m for m in PAPER_TABLE_I if m not in every]
    if missing:
        raise SystemExit(f"{args.dagger}: no finished run of {', '.join(missing)}")
    chosen = {m: pick(every[m]) for m in PAPER_TABLE_I}
    for m, run in chosen.items():
        ship(run, args.out / m)
    times = args.times.read_text() if args.times else ""
    text = "\n".join(card(chosen, every, json.loads(args.table1.read_text()) if args.table1 else {}, times)) + "\n"
    (args.out / "README.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
