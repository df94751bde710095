"""The instruction-swap check: does the policy go where it is told, or where it would have gone anyway?

On left/right bridge-opening scenarios, every trial runs twice from the same start, world, appearance
and detector seeds: once with its instruction and once with the instruction mirrored (left <-> right,
leftmost <-> rightmost, port <-> starboard), read by the same rule decomposer. The bridge opening the
vessel passes is taken from the stage tracker of the true route (``opening <side>`` in the stage's
detail). A policy that follows the instruction passes another opening when told the other side; one
that ignores it passes the same one.

    rows: one per (trial, mirrored): the instruction, the opening passed (None: none), success
    summary: trials with an opening passed both times, and the share of them where it changed
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from rivervln.closed_loop import ClosedLoopConfig, EpisodeSpec, Scenario, run_episode
from rivervln.evaluation.closed_loop_jobs import learned_agent, map_jobs, worker_tools
from rivervln.evaluation.closed_loop_metrics import episode_metrics
from rivervln.tasks.progress import StageState
from rivervln.utils.folder_lock import exclusive_folder
from rivervln.utils.owned_outputs import OwnedOutputs, json_with_keys

SWAPS = {"left": "right", "right": "left", "leftmost": "rightmost", "rightmost": "leftmost",
         "port": "starboard", "starboard": "port"}
_SIDE_WORD = re.compile(r"\b(" + "|".join(SWAPS) + r")\b", re.IGNORECASE)
SWAP_TASKS = ("left", "right")


def mirror_instruction(text: str) -> str:
    """``text`` with every side word swapped for its mirror, keeping a leading capital."""
    def swap(m: re.Match) -> str:
        word = m.group(0)
        mirrored = SWAPS[word.lower()]
        return mirrored.capitalize() if word[0].isupper() else mirrored

    return _SIDE_WORD.sub(swap, text)


class _ToldOtherwise(Scenario):
    """The same scenario (world, route, expert, seeds), with another instruction given to the agent."""

    def __init__(self, base: Scenario, instruction: str):
        self.__dict__.update(base.__dict__)
        self._instruction = instruction

    @property
    def instruction(self) -> str:
        return self._instruction


@dataclass(frozen=True)
class SwapJob:
    checkpoint: str
    spec: EpisodeSpec
    mirrored: bool
    config: ClosedLoopConfig


def passed_opening(stages: list[StageState]) -> str | None:
    """The side of the bridge opening an episode's track went through, from its stages as the stage
    tracker judged them (None: it passed none)."""
    for stage in stages:
        if stage.kind == "pass_opening" and stage.status in ("done", "wrong"):
            return stage.detail.split()[1]
    return None


def run_swap_job(job: SwapJob) -> dict:
    from rivervln.language import UnreadableInstruction, decompose

    tools = worker_tools()
    scenario = Scenario(job.spec)
    text = mirror_instruction(scenario.instruction) if job.mirrored else scenario.instruction
    row = {"episode_id": job.spec.episode_id, "task": job.spec.route.task, "mirrored": job.mirrored,
           "instruction": text, "opening": None, "success": False, "readable": True}
    try:
        plan = decompose(text)
    except UnreadableInstruction:
        return row | {"readable": False}
    told = _ToldOtherwise(scenario, text) if job.mirrored else scenario
    record = run_episode(told, learned_agent(job.checkpoint, tools), tools["renderer"], job.config, plan).episode
    return row | {"opening": passed_opening(record.outcome.stages), "success": bool(episode_metrics(record)["success"])}


def _pairs(rows: list[dict]) -> list[tuple[dict, dict]]:
    """(as told, mirrored) rows of every trial that has both."""
    by_trial: dict[str, dict] = {}
    for r in rows:
        by_trial.setdefault(r["episode_id"], {})[r["mirrored"]] = r
    return [(p[False], p[True]) for p in by_trial.values() if False in p and True in p]


def summarise(rows: list[dict]) -> dict:
    """Pairs of one trial's two runs; ``changed``: the share of pairs passing an opening both times whose
    openings differ."""
    pairs = _pairs(rows)
    both = [(a, b) for a, b in pairs if a["opening"] is not None and b["opening"] is not None]
    changed = sum(a["opening"] != b["opening"] for a, b in both)
    return {"trials": len(pairs), "both_passed": len(both), "changed": changed,
            "changed_share": changed / len(both) if both else None,
            "unreadable_mirrors": sum(not b["readable"] for _, b in pairs)}


def evaluate_instruction_swap(checkpoint: str | Path, specs: list[EpisodeSpec], out: str | Path | None = None,
                              workers: int = 1, config: ClosedLoopConfig | None = None,
                              progress: bool = True) -> dict:
    """Both runs of every spec (left/right tasks); writes OUT/instruction_swap.json when ``out`` is given (an
    instruction_swap.json there that no such run wrote is refused before any episode runs:
    :class:`~rivervln.utils.owned_outputs.ForeignOutputError`)."""
    cfg = config or ClosedLoopConfig()
    if out is not None:
        _owned(Path(out)).check([SWAP_FILE])
    jobs = [SwapJob(str(checkpoint), s, m, cfg) for s in specs for m in (False, True)]
    rows = list(tqdm(map_jobs(run_swap_job, jobs, workers), total=len(jobs), unit="episode",
                     disable=not progress, desc="instruction swap"))
    info = {"checkpoint": str(checkpoint), "rows": rows, "summary": summarise(rows)}
    if out is not None:
        with exclusive_folder(out, "eval instruction-swap"):
            _owned(Path(out)).write_json(SWAP_FILE, info)
    return info


SWAP_FILE = "instruction_swap.json"


def _owned(out: Path) -> OwnedOutputs:
    """``out``'s ledger; a folder without one keeps its file where the file is this command's (by its keys)."""
    owned = OwnedOutputs(out, "eval instruction-swap")
    if owned.new and json_with_keys(out / SWAP_FILE, ("checkpoint", "rows", "summary")):
        owned.adopt([SWAP_FILE])
    return owned


def swap_markdown(info: dict) -> str:
    s = info["summary"]
    share = "–" if s["changed_share"] is None else f"{s['changed_share']:.2f}"
    counts: dict[tuple, int] = {}
    for told, mirrored in _pairs(info["rows"]):
        key = (told["task"], told["opening"] or "none", mirrored["opening"] or "none")
        counts[key] = counts.get(key, 0) + 1
    lines = ["| task | opening passed, as told | opening passed, told the mirror | trials |",
             "| --- | --- | --- | ---: |"]
    lines += [f"| {t} | {a} | {b} | {n} |" for (t, a, b), n in sorted(counts.items())]
    lines += ["", f"{s['trials']} trials; an opening passed both times in {s['both_passed']}; it changed in "
                  f"{s['changed']} ({share})."]
    return "\n".join(lines)
