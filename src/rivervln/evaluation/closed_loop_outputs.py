"""What ``eval closed-loop`` writes under OUT besides its episode records, and how it knows its own.

The fixed-name files (``eval_info.json``, the tables, each method's ``episodes/<method>.inputs.json``)
and the episodes' media are checked against OUT's
ledger (:mod:`rivervln.utils.owned_outputs`) before any episode runs: a file of such a name that the
evaluation did not write is a :class:`~rivervln.utils.owned_outputs.ForeignOutputError`, never
overwritten. An episode record it reads back (to resume) must be one it wrote.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from rivervln.closed_loop import EpisodeSpec
from rivervln.closed_loop.metrics import episode_metrics
from rivervln.closed_loop.record import EpisodeRecord, RecordFormatError
from rivervln.evaluation.episode_inputs import EvaluationInputsError, inputs_name, inputs_records
from rivervln.evaluation.record_inputs import input_differences
from rivervln.evaluation.variants import VARIANTS
from rivervln.utils.bounded_read import read_text_bounded
from rivervln.utils.owned_outputs import OwnedOutputs, json_with_keys


def saved_record(path: Path) -> dict:
    """An episode record this evaluation wrote (its ``spec`` and ``row``); a file there that is none is an
    :class:`EvaluationInputsError` naming it, never a traceback in a worker."""
    try:
        saved = json.loads(read_text_bounded(path, EvaluationInputsError, "episode record"))
    except (OSError, ValueError, RecursionError):
        saved = None
    if not isinstance(saved, dict) or not isinstance(saved.get("row"), dict):
        raise EvaluationInputsError(f"{path} is not an episode record of `rivervln eval closed-loop` (unreadable, or "
                                    "without its metrics row); delete it to run the episode again, or choose a new "
                                    "--out")
    return saved


ROW_KEYS = ("episode_id", "method", "group", "task", "reason", "duration_s", "wall_s", "backbone_runtime",
            "policy_runtime")  # and the episode's metrics


def episode_row(episode_id: str, method: str, group: str, record: EpisodeRecord, metrics: dict,
                backbone_runtime: str | None, policy_runtime: str | None) -> dict:
    """An episode's row of ``eval_info.json``'s ``per_episode`` (what the tables add up)."""
    return {"episode_id": episode_id, "method": method, "group": group, "task": record.task,
            "reason": record.outcome.reason, "duration_s": record.duration_s, "wall_s": record.wall_s,
            "backbone_runtime": backbone_runtime, "policy_runtime": policy_runtime, **metrics}


def reused_row(path: Path, saved: dict, method: str, group: str, spec: EpisodeSpec) -> dict:
    """The row of a record of this episode found on disk (to resume), once it is shown to be what the
    record says: the record reads (:class:`EpisodeRecord`), its inputs are what ``spec`` makes (its
    instruction, world seed, plans, reference path and start: :func:`input_differences`), its metrics
    are the metrics of its run, and its row is the row of them, of this method and group. A record
    whose inputs, row or metrics disagree (edited by hand, or of another method's folder) is an
    :class:`EvaluationInputsError` naming it, never added to the tables."""
    what = "delete it to run the episode again, or choose a new --out"
    try:
        record = EpisodeRecord.from_dict(saved)
    except RecordFormatError as exc:
        raise EvaluationInputsError(f"{path}: {exc}; {what}") from None
    foreign = input_differences(record, spec)
    if foreign:
        raise EvaluationInputsError(f"{path} is no episode of this run's inputs ({'; '.join(foreign[:3])}): its "
                                    f"results are not this run's; {what}")
    wrong = own_run_differences(record, saved, spec.episode_id, method, group)[1]
    if wrong:
        raise EvaluationInputsError(f"{path} disagrees with its own run ({'; '.join(wrong[:3])}): a record this "
                                    f"evaluation wrote never does; {what}")
    return saved["row"]


def own_run_differences(record: EpisodeRecord, saved: dict, episode_id: str, method: str,
                        group: str) -> tuple[dict, list[str]]:
    """The row of ``record`` (its JSON ``saved``) as its run makes it, of ``method`` and ``group``: its
    metrics recomputed from the record (:func:`episode_metrics`), the runtimes its stored row names; and
    each way the record's stored row and metrics, its method or its group differ from that (empty for a
    record this evaluation wrote). What a reused record and ``rivervln report``'s records must pass."""
    metrics, row = episode_metrics(record), saved.get("row")
    stored = row if isinstance(row, dict) else {}
    runtimes = {k: stored.get(k) if isinstance(stored.get(k), str) else None
                for k in ("backbone_runtime", "policy_runtime")}
    want = episode_row(episode_id, method, group, record, metrics, **runtimes)
    wrong = (differences("row", row, want) + differences("metrics", saved.get("metrics"), metrics)
             + [f"its {k} is {getattr(record, k)!r:.40}, not {v!r}" for k, v in (("method", method), ("group", group))
                if getattr(record, k) != v])
    return want, wrong


def differences(name: str, got, want: dict, theirs: str = "the run's") -> list[str]:
    """Each way the object ``got`` (the ``name``) differs from ``want``: a key missing or unknown, a value
    other (numbers within 1e-9, relative; an object's values each compared, ``name.key.key``)."""
    if not isinstance(got, dict):
        return [f"its {name} is not an object"]
    if set(got) != set(want):
        missing, unknown = sorted(set(want) - set(got)), sorted(set(got) - set(want))
        return [f"its {name} " + (f"lacks {missing}" if missing else f"has unknown key(s) {unknown}")]
    wrong = []
    for k, v in want.items():
        if isinstance(v, dict):
            wrong += differences(f"{name}.{k}", got[k], v, theirs)
        elif not _same(got[k], v):
            wrong.append(f"its {name}.{k} is {got[k]!r:.40}, {theirs} {v!r:.40}")
    return wrong


def _same(a, b) -> bool:
    if isinstance(a, bool) or isinstance(b, bool) or not isinstance(a, (int, float)) or not isinstance(b, (int, float)):
        return type(a) is type(b) and a == b
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)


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
    then given to the run (its workers write them). A folder without a ledger that holds an evaluation's
    own files (its episodes' inputs records, or its info file) keeps its outputs."""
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
