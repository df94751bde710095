"""``rivervln eval language``: decomposition exact-match, and the phase manager's P-Acc and G-Acc
along the recorded expert trajectories, on the simulated detector's output.

- Exact-match: the decomposed plan equals the ground-truth plan (phases, targets, attributes).
- P-Acc: the fraction of frames where the manager's phase is the oracle's true phase (also per true phase).
- G-Acc: among frames where grounding returned a detection, the fraction that is the active step's
  true object.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

from rivervln.data import RiverVLNDataset
from rivervln.evaluation.phase_diagnostics import PhaseDiagnostics
from rivervln.language import UnreadableInstruction, decompose
from rivervln.perception.phase_manager import PhaseManager, PhaseManagerConfig
from rivervln.sensors import DetectorConfig, SimulatedDetector
from rivervln.sensors.boxes import box_from_dict
from rivervln.tasks.oracle import PhaseOracle
from rivervln.tasks.plan import PHASES
from rivervln.world.chart import ForkChart


def evaluate_language(root: str | Path, split: str, detector: DetectorConfig | None = None,
                      manager: PhaseManagerConfig | None = None, seed: int = 0) -> dict:
    ds = RiverVLNDataset(root)
    exact = instructions = 0
    unreadable: list[str] = []
    frames = correct = 0
    per_total, per_correct = Counter(), Counter()
    g_total = g_correct = 0
    diagnostics = PhaseDiagnostics()
    for r, ep in enumerate(ds.episodes(split)):
        decoded = []
        for gt in ep.plans:
            instructions += 1
            try:
                plan = decompose(gt.instruction)
            except UnreadableInstruction:
                unreadable.append(gt.instruction)
                continue
            exact += plan.to_dict() == gt.to_dict()
            decoded.append(plan)
        plan = decoded[0] if decoded else ep.plans[0]
        stages = PhaseOracle(ep.world, ep.route, ep.plans[0])
        pm = PhaseManager(plan, manager or PhaseManagerConfig.per_metre())
        det = SimulatedDetector(detector, seed=seed * 100_003 + r)
        f = ep.frames
        chart = ForkChart(ep.world)
        true_seq, predicted_seq = [], []
        for k in range(ep.n_frames):
            detections = det.detect(None, [box_from_dict(b) for b in ep.boxes(k)], frame_index=k)
            step = float(f["travel"][k] - f["travel"][k - 1]) if k else 0.0
            xy = (float(f["x"][k]), float(f["y"][k]))
            idx = pm.update(detections, step, float(f["yaw"][k]), xy, chart.fork_ahead(xy))
            true_idx = int(f["phase_index"][k])
            true_seq.append(true_idx)
            predicted_seq.append(idx)
            true_name = ep.plans[0].phases[true_idx].phase
            frames += 1
            per_total[true_name] += 1
            same_shape = len(plan.phases) == len(ep.plans[0].phases)
            hit = idx == true_idx if same_shape else plan.phases[idx].phase == true_name
            correct += hit
            per_correct[true_name] += hit
            g = pm.grounding
            if g.visible and g.detection is not None and idx < len(stages.stage_of):
                g_total += 1
                g_correct += g.detection.object_id == stages.zones[stages.stage_of[idx]].target_id
        diagnostics.add_route(ep.plans[0], plan, true_seq, predicted_seq)
    return {
        "split": split, "instructions": instructions, "exact_match": exact / max(instructions, 1),
        "unreadable": unreadable, "frames": frames, "p_acc": correct / max(frames, 1),
        "p_acc_by_phase": {p: per_correct[p] / per_total[p] for p in PHASES if per_total[p]},
        "g_acc": g_correct / max(g_total, 1), "grounded_frames": g_total, **diagnostics.to_dict(),
    }


def language_markdown(results: list[dict]) -> str:
    phases = [p for p in PHASES if any(p in r["p_acc_by_phase"] for r in results)]
    head = "| Split | Exact-match | P-Acc | " + " | ".join(f"P-Acc {p}" for p in phases) + " | G-Acc |"
    lines = [head, "| --- | ---: | ---: | " + " | ".join("---:" for _ in phases) + " | ---: |"]
    for r in results:
        cells = " | ".join(f"{r['p_acc_by_phase'][p]:.3f}" if p in r["p_acc_by_phase"] else "–" for p in phases)
        lines.append(f"| {r['split']} ({r['instructions']} instr., {r['frames']} frames) | {r['exact_match']:.3f} | "
                     f"{r['p_acc']:.3f} | {cells} | {r['g_acc']:.3f} |")
    return "\n".join(lines)
