"""``rivervln demo``: one closed-loop PGT-NAV episode on a fixed world and instruction.

The scenario is the first trial of the first Val Long route of dataset seed 1 (worlds not part of the
shipped models' paper-scale build, which uses seed 0) with its first instruction: a three-opening
bridge taken through a named opening, a light gate, a turn at a fork and a stop. Writes
OUT/episode.gif (camera view with the grounded box and phases), OUT/map.png (top-down),
OUT/metrics.json and OUT/episode.json; a file of one of these names that no demo wrote there is refused
(:class:`~rivervln.utils.owned_outputs.ForeignOutputError`) before the episode runs.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from pathlib import Path

import torch

from rivervln.closed_loop import ClosedLoopConfig, EpisodeSpec, PolicyAgent, Scenario, run_episode
from rivervln.data import RouteSpec
from rivervln.evaluation.closed_loop_metrics import episode_metrics
from rivervln.evaluation.episode_media import save_episode_gif, save_episode_map
from rivervln.policies.factory import DEFAULT_CHECKPOINT, load_policy
from rivervln.policies.registry import method_of
from rivervln.tasks.splits import TRAIN, VAL
from rivervln.utils.folder_lock import exclusive_folder
from rivervln.utils.owned_outputs import OwnedOutputs, json_with_keys

DEMO_SPEC = EpisodeSpec(RouteSpec(1, VAL, 0, "long", ("urban", "rural"), TRAIN, turn_side="left"),
                        instruction=0, trial=0)  # episode_specs(VAL, ["long"], 1, seed=1)[0], tested


DEMO_FILES = ("episode.gif", "map.png", "episode.json", "metrics.json")  # what a demo writes into OUT
DEMO_SUMMARY_KEYS = ("episode", "method", "instruction", "outcome", "metrics")  # what its metrics.json always has


def run_demo(out: str | Path = "demo", checkpoint: str | Path | None = None, spec: EpisodeSpec = DEMO_SPEC,
             threads: int = 1, config: ClosedLoopConfig | None = None, watch=None, runtime: str = "auto",
             progress: bool = False) -> str:
    """The demo episode; ``watch`` (an EpisodeWatcher, e.g. a LiveView) is told of it as it runs;
    ``runtime`` what runs the backbone and the decisions (:func:`~rivervln.policies.factory.load_policy`: auto,
    onnx, torch).
    It holds ``out``'s writer lock while it runs: a second demo into the same folder is refused at once
    (:class:`~rivervln.utils.folder_lock.FolderBusyError`)."""
    start = time.perf_counter()
    previous_threads = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        with exclusive_folder(out, "demo"):  # one demo at a time writes into ``out``
            return _demo(out, checkpoint, spec, config, start, DemoProgress(watch) if progress else watch, runtime)
    finally:
        torch.set_num_threads(previous_threads)


def _demo(out, checkpoint, spec: EpisodeSpec, config: ClosedLoopConfig | None, start: float, watch,
          runtime: str = "auto") -> str:
    from rivervln.language.text_encoder import TextEncoder
    from rivervln.sensors import Renderer

    out = Path(out)
    owned = OwnedOutputs(out, "demo")
    if owned.new and json_with_keys(out / "metrics.json", DEMO_SUMMARY_KEYS):  # a demo's, in a folder without a ledger
        owned.adopt(DEMO_FILES)
    owned.check(DEMO_FILES)  # before the episode runs
    checkpoint = Path(checkpoint) if checkpoint else DEFAULT_CHECKPOINT
    model, policy, backbone, processor = load_policy(checkpoint, {}, runtime)
    scenario = Scenario(spec)
    agent = PolicyAgent(model, policy, backbone, TextEncoder(), processor=processor)
    plan, source = scenario.decomposed_plan()
    with Renderer() as renderer:
        cfg = dataclasses.replace(config or ClosedLoopConfig(), record_images=True)
        result = run_episode(scenario, agent, renderer, cfg, plan, watch=watch, decompose=False)
    record = dataclasses.replace(result.episode, method=method_of(policy), checkpoint=str(checkpoint),
                                 plan_source=source)
    record.metrics = metrics = episode_metrics(record)
    owned.write("episode.gif", lambda tmp: save_episode_gif(record, result.images, tmp))
    owned.write("map.png", lambda tmp: save_episode_map(scenario.world, record, tmp))
    owned.write_json("episode.json", record.to_dict())
    summary = {"episode": spec.episode_id, "method": record.method, "instruction": scenario.instruction,
               "outcome": record.outcome.to_dict(),
               "metrics": metrics, "sim_s": record.duration_s, "episode_wall_s": record.wall_s,
               "real_time_factor": record.duration_s / max(record.wall_s, 1e-9),
               "total_wall_s": time.perf_counter() - start}
    owned.write_json("metrics.json", summary)
    stages = ", ".join(f"{s.kind} {s.status}" for s in record.outcome.stages)
    return (f"{record.method} on: {scenario.instruction}\n"
            f"outcome: {record.outcome.reason}; stages: {stages}; terminal "
            f"{'met' if record.outcome.terminal_satisfied else 'not met'}; success {metrics['success']}\n"
            f"SCR {metrics['scr']:.2f}  PLR {metrics['plr']:.2f}  P-Acc "
            f"{metrics['p_correct'] / max(metrics['p_total'], 1):.2f}  nDTW {metrics['ndtw']:.2f}\n"
            f"{record.duration_s:.0f} s simulated in {record.wall_s:.1f} s "
            f"({summary['real_time_factor']:.0f}x real time); wrote {out}/episode.gif, map.png, metrics.json\n"
            + json.dumps({"checkpoint": str(checkpoint)}))


class DemoProgress:
    """An EpisodeWatcher that shows the episode's progress on stderr (decisions so far, the simulated
    time and the agent's phase) and passes everything on to ``inner`` (another watcher, or None)."""

    def __init__(self, inner=None):
        self.inner, self.bar = inner, None

    def started(self, scenario, plan) -> None:
        from tqdm import tqdm

        self.bar = tqdm(unit=" decisions", desc="demo episode", file=sys.stderr, mininterval=0.5)
        if self.inner is not None:
            self.inner.started(scenario, plan)

    def observed(self, obs, report) -> None:
        self.bar.set_postfix_str(f"t {float(obs.t):.0f} s, {report.phase or 'no phase'}", refresh=False)
        if self.inner is not None:
            self.inner.observed(obs, report)

    def decided(self, decision: dict) -> None:
        self.bar.update(1)
        if self.inner is not None:
            self.inner.decided(decision)

    def ended(self, record) -> None:
        self.bar.close()
        if self.inner is not None:
            self.inner.ended(record)
