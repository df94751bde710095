"""What ``eval closed-loop`` writes under OUT besides its episode records, and how it knows its own.

The fixed-name files (``eval_info.json``, the tables, each method's ``episodes/<method>.inputs.json``)
and the episodes' media are checked against OUT's
ledger (:mod:`rivervln.utils.owned_outputs`) before any episode runs: a file of such a name that the
evaluation did not write is a :class:`~rivervln.utils.owned_outputs.ForeignOutputError`, never
overwritten. An episode record it reads back (to resume) must be one it wrote.
"""

from __future__ import annotations

import json
from pathlib import Path

from rivervln.evaluation.episode_inputs import EvaluationInputsError, inputs_name, inputs_records
from rivervln.evaluation.variants import VARIANTS
from rivervln.utils.owned_outputs import OwnedOutputs, json_with_keys


def saved_record(path: Path) -> dict:
    """An episode record this evaluation wrote (its ``spec`` and ``row``); a file there that is none is an
    :class:`EvaluationInputsError` naming it, never a traceback in a worker."""
    try:
        saved = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        saved = None
    if not isinstance(saved, dict) or not isinstance(saved.get("row"), dict):
        raise EvaluationInputsError(f"{path} is not an episode record of `rivervln eval closed-loop` (unreadable, or "
                                    "without its metrics row); delete it to run the episode again, or choose a new "
                                    "--out")
    return saved


INFO_FILE = "eval_info.json"
INFO_KEYS = ("per_episode", "aggregated", "config", "checkpoints")  # what it always has


def table2_suffix(method: str) -> str:
    """The name suffix of a PGT-NAV variant's Table II files ("" for PGT-NAV's own)."""
    return "" if method == "pgt-nav" else "_" + method.removeprefix("pgt-nav-").replace("-", "_")


def table_files() -> list[str]:
    """Every file :func:`write_tables` may write (each table as Markdown and CSV)."""
    stems = [f"table2{table2_suffix(m)}" for m in ("pgt-nav", *(v for v in VARIANTS if VARIANTS[v].base == "pgt-nav"))]
    return [f"{stem}.{ext}" for stem in (*stems, "task_sr", "table3") for ext in ("md", "csv")]


def own_outputs(out: Path, checkpoints: dict, groups: dict, videos: int) -> OwnedOutputs:
    """The ledger of ``out`` (:mod:`rivervln.utils.owned_outputs`), with every fixed-name file this run may
    write there checked first: the info file, the tables and the episodes' media; the media folders are
    then given to the run (its workers write them). A folder of an evaluation from before the ledger (its
    episodes' inputs records, or its info file) keeps its outputs."""
    owned = OwnedOutputs(out, "eval closed-loop")
    records = inputs_records(out)  # the evaluation's own, known by their content where the ledger does not record them
    if owned.new and (records or json_with_keys(out / INFO_FILE, INFO_KEYS)):
        owned.adopt([INFO_FILE, *table_files()],
                    folders=[f"media/{p.name}" for p in (out / "media").iterdir() if p.is_dir()]
                    if (out / "media").is_dir() else [])
    owned.recognise(p.relative_to(out).as_posix() for p in records)
    media = {m: [f"media/{m}/{spec.episode_id}.{ext}" for specs in groups.values() for spec in specs[:videos]
                 for ext in ("png", "gif")] for m in checkpoints}
    owned.check([INFO_FILE, *table_files(), *(inputs_name(m) for m in checkpoints),
                 *(name for names in media.values() for name in names)])
    owned.claim(f"media/{m}" for m, names in media.items() if names)
    return owned
