"""The closed loop's speed: one full episode's real-time factor, where its wall time goes, and the bound
that rendering and the backbone alone leave (issue 35's figures; ``python benchmarks/closed_loop.py``)."""

from __future__ import annotations

import os
from collections.abc import Iterator, Mapping
from pathlib import Path

GOAL_RTF = 50.0  # x real time on one thread (issue 35)
FLOOR_RTF = 20.0
GOAL_OF_BOUND = 0.8  # the fraction of the render + backbone bound issue 35 asks for


def closed_loop(checkpoint: str | None = None, runtime: str = "auto") -> Iterator[str]:
    """Real-time factor of one full closed-loop episode (render + detector + phase manager + backbone +
    policy + planner + 20 Hz control + dynamics) in one process on 1 torch thread, with a breakdown and
    the same run's bound. Uses the shipped PGT-NAV checkpoint if present, else an untrained full-size
    PGT-NAV (same cost); ``runtime`` is the backbone's ("auto": ONNX Runtime where installed; "torch":
    eager, the baseline)."""
    import torch

    from rivervln.closed_loop import PartTimes, PolicyAgent, Scenario, run_episode
    from rivervln.evaluation.demo import DEMO_SPEC
    from rivervln.language import decompose
    from rivervln.language.text_encoder import TextEncoder
    from rivervln.perception.backbone import backbone_from_name
    from rivervln.perception.backbone_spec import backbone_name_for
    from rivervln.policies.factory import DEFAULT_CHECKPOINT, load_policy
    from rivervln.policies.modeling import build_policy
    from rivervln.policies.onnx_policy import OnnxPolicy
    from rivervln.policies.processor import IncrementStats
    from rivervln.policies.registry import config_of
    from rivervln.sensors import Renderer

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    times = PartTimes()

    def timed_backbone(frames):  # the backbone is passed in to the agent, timed
        with times.part("backbone"):
            return backbone(frames)

    try:
        ck = Path(checkpoint) if checkpoint else DEFAULT_CHECKPOINT
        if (ck / "config.json").exists():
            model, policy, backbone, processor = load_policy(ck, {}, runtime)
            source = "the shipped PGT-NAV" if ck == DEFAULT_CHECKPOINT else ck.name
        else:
            policy = config_of("pgt-nav")
            backbone = backbone_from_name(backbone_name_for(policy.visual_tokens), runtime=runtime)
            model, source = build_policy(policy, IncrementStats.nominal()).eval(), "untrained PGT-NAV"
            processor = None  # the agent makes its family's own
            if runtime == "auto":
                model = OnnxPolicy.export(model, policy) or model
        scenario = Scenario(DEMO_SPEC)
        agent = PolicyAgent(model, policy, timed_backbone, TextEncoder(), processor=processor)
        with Renderer() as renderer:
            result = run_episode(scenario, agent, renderer, plan=decompose(scenario.instruction), times=times)
    finally:
        torch.set_num_threads(threads)
    rec = result.episode
    label = "closed_loop" if runtime == "auto" else f"closed_loop_{runtime}"
    what = (f"{len(rec.observations)} observations, {len(rec.decisions)} decisions; {source}; backbone on "
            f"{backbone.runtime}, policy on {getattr(model, 'runtime', 'torch')}; 1 thread, {os.cpu_count()} cores")
    yield from speed_lines(label, rec.duration_s, rec.wall_s, times.seconds, what)


def speed_lines(label: str, simulated_s: float, wall_s: float, seconds: Mapping[str, float],
                what: str = "") -> Iterator[str]:
    """The benchmark's three lines from one episode: ``simulated_s`` of simulated time run in ``wall_s``
    of wall time, ``seconds`` the episode's :class:`~rivervln.closed_loop.PartTimes` (render, backbone,
    observe, act, planner, shield). The bound is the real-time factor the episode would reach if
    rendering and the backbone were all it spent (the rest of the loop free)."""
    rtf = simulated_s / wall_s
    floor = f"the {FLOOR_RTF:.0f}x floor"
    verdict = "meets" if rtf >= GOAL_RTF else (f"above {floor}" if rtf >= FLOOR_RTF else f"BELOW {floor}")
    yield (f"{label}_rtf: {rtf:.1f}x real time ({simulated_s:.0f} s simulated in {wall_s:.1f} s"
           f"{', ' + what if what else ''}; goal >= {GOAL_RTF:.0f}x: {verdict})")
    t = {k: float(seconds.get(k, 0.0)) for k in ("render", "backbone", "observe", "act", "planner", "shield")}
    spent = {"render": t["render"], "backbone": t["backbone"], "phase manager and history":
             t["observe"] - t["backbone"], "policy": t["act"], "planner": t["planner"], "shield": t["shield"]}
    spent["rest"] = wall_s - sum(spent.values())
    parts = ", ".join(f"{k} {v / wall_s * 100:.0f}%" for k, v in spent.items())
    yield f"{label}_breakdown: {parts} of the episode's wall time"
    floor_s = t["render"] + t["backbone"]
    if floor_s <= 0.0:
        yield f"{label}_bound: not measured (no render or backbone time recorded)"
        return
    bound = simulated_s / floor_s
    reached = rtf / bound
    yield (f"{label}_bound: {bound:.1f}x real time with render + backbone alone ({floor_s:.2f} s of the "
           f"{wall_s:.2f} s); this run reached {reached * 100:.0f}% of it (goal >= {GOAL_OF_BOUND * 100:.0f}%: "
           f"{'meets' if reached >= GOAL_OF_BOUND else 'below'})")
