"""Copy the recipe's DAgger runs into src/rivervln/checkpoints/ (the shipped checkpoints, package data), keep
their ledger and write the model card.

    python scripts/ship_checkpoints.py --dagger WORK/dg [--table1 TABLE1.json] [--times WORK/times.txt]

WORK/dg holds `rivervln dagger` output folders (`bash scripts/retrain_all.sh WORK`), each named after its
method, or `<method>-s<seed>` where a method runs from several training seeds. Every finished run there is
entered in the ledger `OUT/recipe_runs.json` (its rounds, selection SR, the digest of its best/ weights, the
commit it was made from, its time), so the recipe may be run a few methods at a time: a method's shipped
checkpoint is the `best/` of its ledger run with the highest selection SR (ties: the lower seed), copied
byte for byte (float32, as evaluated) when that run is in WORK/dg, and otherwise required to be what OUT
already ships. A method with no ledger run keeps the model it has, and the card says it is not retrained.

TABLE1.json is `rivervln eval offline --data WORK/paper --out TABLE1.json`, run on the shipped copies (so:
this script without --table1, that command, then this script again); its rows are kept in the ledger by the
weights' digest, so a row always belongs to the weights it measured.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import shutil
import subprocess
from pathlib import Path

from rivervln.evaluation.offline import NAMES, PAPER_TABLE_I
from rivervln.policies import checkpoint
from rivervln.utils.atomic import atomic_write_all, json_writer
from rivervln.utils.checksums import sha256_file

ROOT = Path(__file__).resolve().parents[1]
FILES = ("config.json", "metrics.csv", checkpoint.WEIGHTS_FILE)
LEDGER = "recipe_runs.json"
KEYS = ("teacher_ade", "anchor_yaw_err", "rec_ade", "rec_fde", "exec_yaw_err")


def digest(folder: Path) -> str | None:
    weights = folder / checkpoint.WEIGHTS_FILE
    return sha256_file(weights) if weights.is_file() else None


def runs_of(dagger: Path) -> dict[str, dict]:
    """run name -> a finished DAgger run in ``dagger``: folder, method, seed, rounds (from dagger.json)."""
    out: dict[str, dict] = {}
    for folder in sorted(p for p in dagger.iterdir() if (p / "dagger.json").is_file() and (p / "best").is_dir()):
        log = json.loads((folder / "dagger.json").read_text())
        method = log["inputs"]["method"]
        if not re.fullmatch(rf"{re.escape(method)}(-s\d+)?", folder.name):
            raise SystemExit(f"{folder}: a run of {method} must be named {method} or {method}-s<seed>")
        out[folder.name] = {"folder": folder, "method": method, "seed": log["inputs"]["seed"],
                            "rounds": sorted(log["rounds"], key=lambda r: r["round"])}
    return out


def best_round(entry: dict) -> dict:
    return max(entry["rounds"], key=lambda r: (r["val_sr"], r["round"]))


def pick(entries: list[dict]) -> dict:
    return max(entries, key=lambda e: (best_round(e)["val_sr"], -e["seed"]))


def times_of(path: Path | None) -> dict[str, str]:
    """times.txt (`NAME SECONDS s DATE` per finished step) -> name -> its line."""
    lines = path.read_text().splitlines() if path else []
    return {line.split()[0]: line.strip() for line in lines if line.strip()}


def portable(value, work: Path):
    """``value`` with every absolute path in it made relative to ``work`` (or cut to its name): the ledger is
    package data, and no shipped file names the training machine's folders."""
    if isinstance(value, dict):
        return {k: portable(v, work) for k, v in value.items()}
    if isinstance(value, list):
        return [portable(v, work) for v in value]
    if isinstance(value, str) and Path(value).is_absolute():
        path = Path(value)
        return str(path.relative_to(work)) if path.is_relative_to(work) else path.name
    return value


def enter(ledger: dict, present: dict[str, dict], times: dict[str, str], commit: str, work: Path) -> None:
    """Record every run in WORK/dg. A run the ledger already holds with the same weights keeps its commit and
    time: a later session that ships beside it did not make it again."""
    for name, run in present.items():
        weights = digest(run["folder"] / "best")
        known = ledger["runs"].get(name)
        if known is not None and known["weights_sha256"] == weights:
            commit_of, time_of = known["commit"], known["time"]
        else:
            commit_of, time_of = commit, times.get(f"dg_{name}", "")
        ledger["runs"][name] = {"method": run["method"], "seed": run["seed"], "rounds": portable(run["rounds"], work),
                                "weights_sha256": weights, "commit": commit_of, "time": time_of}
    for step in ("build", "features"):
        if step in times:
            ledger["steps"][step] = times[step]


def plan(ledger: dict, present: dict[str, dict], out: Path) -> dict[str, dict]:
    """method -> its pick; a SystemExit, before anything is copied, where a pick is neither in WORK/dg nor
    the weights OUT ships."""
    chosen = {}
    for method in PAPER_TABLE_I:
        entries = [dict(e, name=n) for n, e in ledger["runs"].items() if e["method"] == method]
        if not entries:
            continue
        chosen[method] = best = pick(entries)
        if best["name"] not in present and digest(out / method) != best["weights_sha256"]:
            raise SystemExit(f"{method}: its pick {best['name']} (selection SR {best_round(best)['val_sr']:.3f}) is "
                             f"not in the DAgger folder and {out / method} does not hold its weights; put that run "
                             f"in the folder (bash scripts/retrain_all.sh makes it again)")
    return chosen


def ship(run: dict, dest: Path) -> None:
    dest.mkdir(parents=True, exist_ok=True)
    for name in FILES:
        shutil.copyfile(run["folder"] / "best" / name, dest / name)
    checkpoint.load(dest)  # the shipped copy loads and validates


def card(ledger: dict, chosen: dict[str, dict]) -> list[str]:
    older = [NAMES[m] for m in PAPER_TABLE_I if m not in chosen]
    lines = [
        "# Shipped checkpoints (model card)",
        "",
        "One folder per method of the paper's Table I: `model.safetensors` (the weights, exactly the evaluated "
        "ones), `config.json` (checkpoint format v3: method, policy config, the processor's statistics from the "
        "train split, training config, the datasets by name and manifest digest, backbone, the best epoch's "
        "metrics; docs/models.md) and `metrics.csv` (one row per epoch of the shipped round). "
        "`rivervln.policies.checkpoint.load(folder)` validates and loads one; `rivervln demo` and `rivervln eval "
        "closed-loop` use them. This card is written by `scripts/ship_checkpoints.py` from `recipe_runs.json`, "
        "the ledger of the recipe's runs beside it.",
        "",
        "## How they were made: one recipe, six methods",
        "",
        "`bash scripts/retrain_all.sh WORK [RUN ...]` (the script says each step): the `paper`-scale build of "
        "dataset seed 0 and its features; then per method one `rivervln dagger --rounds 1 --betas 0.5 --init-epochs 3 "
        "--round-epochs 3 --selection-trials 6` run, every epoch scored by closed-loop SR on the same 36 Val "
        "selection episodes and the best epoch of either round kept; PGT-NAV from two training seeds, the one "
        "with the higher selection SR shipped. Then `python scripts/ship_checkpoints.py --dagger WORK/dg --times "
        "WORK/times.txt`, `rivervln eval offline --data WORK/paper --out TABLE1.json` and the script again with "
        "`--table1 TABLE1.json`. The runs may be made a few at a time (`retrain_all.sh WORK` with the runs' names, "
        "a pair per session): the ledger keeps each finished run.",
        "",
        f"Machine: {os.cpu_count()} CPU cores ({platform.processor() or platform.machine()}), no GPU, one thread "
        "per process (`OMP_NUM_THREADS=1`), two runs side by side.",
        "",
    ]
    if older:
        lines += [f"**Not yet retrained with the recipe: {', '.join(older)}.** Those folders still hold the older "
                  "models (trained before the recipe; their card is in docs/history.md, \"The model card before "
                  "the one recipe\").", ""]
    lines += ["## The runs", "",
              "| Run | Commit | Round | β | Rollouts (frames, expert-mixed success) | Best epoch | Selection SR | "
              "Wall time |", "| --- | --- | ---: | ---: | --- | ---: | ---: | ---: |"]
    for method in PAPER_TABLE_I:
        for name, e in sorted((n, e) for n, e in ledger["runs"].items() if e["method"] == method):
            for r in e["rounds"]:
                rollouts = f"{r['routes']} ({r['frames']:,}, {r['success']:.2f})" if r["round"] else "–"
                mark = " **shipped**" if chosen[method]["name"] == name and r is best_round(e) else ""
                beta = "–" if r["beta"] is None else r["beta"]
                lines.append(f"| {name} | {e['commit'][:7]} | {r['round']} | {beta} | {rollouts} | {r['best_epoch']} "
                             f"| {r['val_sr']:.3f}{mark} | {r['seconds'] / 60:.1f} min |")
    steps = [ledger["steps"][s] for s in ("build", "features") if s in ledger["steps"]]
    runs = [e["time"] for _, e in sorted(ledger["runs"].items()) if e["time"]]
    lines += ["", "Each step's time in all (`WORK/times.txt`: name, seconds, when it ended):", "", "```",
              *steps, *runs, "```", "",
              "## Table I of the shipped checkpoints (Val, ours / the paper's)", "",
              "| Method | Teacher ADE (m) | Anchor Yaw Err. (°) | Rec. ADE (m) | Rec. FDE (m) | Exec. Yaw Err. (°) |",
              "| --- | ---: | ---: | ---: | ---: | ---: |"]
    for m in chosen:
        row, paper = ledger["table1"].get(chosen[m]["weights_sha256"], {}), PAPER_TABLE_I[m]
        cells = " | ".join(f"{row[k]:.3f} / {p:.3f}" if k in row else f"– / {p:.3f}"
                           for k, p in zip(KEYS, paper, strict=True))
        lines.append(f"| {NAMES[m]} | {cells} |")
    return lines


def head_commit() -> str:
    return subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                          check=True).stdout.strip()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--dagger", type=Path, required=True)
    ap.add_argument("--table1", type=Path, help="Table I of the shipped copies (run this script once without it)")
    ap.add_argument("--times", type=Path)
    ap.add_argument("--commit", help="the commit the runs were made from (default: this checkout's HEAD)")
    ap.add_argument("--out", type=Path, default=ROOT / "src" / "rivervln" / "checkpoints")
    args = ap.parse_args()
    path = args.out / LEDGER
    ledger = json.loads(path.read_text()) if path.exists() else {"runs": {}, "steps": {}, "table1": {}}
    present = runs_of(args.dagger)
    enter(ledger, present, times_of(args.times), args.commit or head_commit(), args.dagger.resolve().parent)
    chosen = plan(ledger, present, args.out)
    for method, run in chosen.items():
        if run["name"] in present:
            ship(present[run["name"]], args.out / method)
    if args.table1:  # OUT/<method> now holds its pick's weights (copied above, or checked by plan)
        for method, row in json.loads(args.table1.read_text()).items():
            if method in chosen:
                ledger["table1"][chosen[method]["weights_sha256"]] = row
    text = "\n".join(card(ledger, chosen)) + "\n"
    atomic_write_all([(path, json_writer(ledger)), (args.out / "README.md", lambda tmp: tmp.write_text(text))])
    print(text)


if __name__ == "__main__":
    main()
