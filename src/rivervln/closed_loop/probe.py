"""The evaluator's side of an episode: ground truth the agent never sees, and the episode record.

An :class:`EpisodeProbe` follows the vessel with the phase oracle (the true phase and target at
each observation, for P-Acc and G-Acc) and the stage tracker (which sub-goals the track completed or
got wrong), keeps one entry per observation (the truth, plus what the agent reported about it) and
one per decision, and writes the record that metrics, tables and media read.
"""

from __future__ import annotations

import time

import numpy as np

from rivervln.closed_loop.agent import AgentReport
from rivervln.closed_loop.episodes import Scenario
from rivervln.geometry import path_length
from rivervln.tasks.oracle import PhaseOracle
from rivervln.tasks.plan import PhasePlan
from rivervln.tasks.progress import StageTracker
from rivervln.tasks.route import RouteGeometry


class EpisodeProbe:
    def __init__(self, scenario: Scenario, plan: PhasePlan):
        self.scenario, self.plan = scenario, plan
        self.geo = RouteGeometry(scenario.world, scenario.route)
        self.oracle = PhaseOracle(scenario.world, scenario.route, scenario.plan)
        self.tracker = StageTracker(scenario.world, scenario.route)
        self.observations: list[dict] = []
        self.decisions: list[dict] = []
        self._reported = 0
        self._shown: list[tuple[list, list]] = []  # per observation: the agent's detections, their true objects
        self.wall = time.perf_counter()

    def track(self, xy) -> None:
        self.tracker.update(xy)

    def observation(self, pose: np.ndarray, t: float, boxes, image_area: int, detections: list,
                    true_ids: list) -> None:
        """The truth at a new observation: the oracle's phase and target, and the true object of each of
        the ``detections`` the agent is given (``true_ids``, None for a false positive); the agent's
        report is attached by :meth:`attach`."""
        true_index = self.oracle.update(pose[:2], boxes, image_area)
        self._shown.append((detections, true_ids))
        self.observations.append({"t": round(t, 3), "pose": np.round(pose, 4).tolist(), "phase": None,
                                  "phase_index": None, "true_phase": self.oracle.phase,
                                  "true_phase_index": true_index, "grounded": None, "grounded_box": None,
                                  "grounded_label": None, "true_target": self.oracle.target_id,
                                  "detections": len(detections)})

    def attach(self, report: AgentReport) -> None:
        """What the agent reported after the oldest observation it has not reported on yet."""
        if self._reported >= len(self.observations):
            raise RuntimeError("attach() without an observation to attach to")
        entry = self.observations[self._reported]
        self._reported += 1
        det = report.grounded
        entry.update(phase=report.phase, phase_index=report.phase_index, grounded=self._true_object(det),
                     grounded_box=report.grounded_box, grounded_label=det.category if det is not None else None)

    def _true_object(self, det) -> int | None:
        """The true object of a detection the agent was shown (newest observation first)."""
        if det is None:
            return None
        for shown, ids in reversed(self._shown[:self._reported]):
            for d, i in zip(shown, ids, strict=True):
                if d is det:
                    return i
        return None  # not one of the detector's: counts as a wrong grounding

    def decision(self, t: float, record: dict) -> None:
        self.decisions.append({"t": round(t, 3), **record})

    def record(self, states: list, final, outcome: str | None) -> dict:
        sc = self.scenario
        traj = np.array(states) if states else np.array([(final.x, final.y, final.yaw, 0, 0, 0, 0.0)])
        reported = [o for o in self.observations if o["phase"] is not None]
        return {
            "episode_id": sc.spec.episode_id, "spec": sc.spec.to_dict(), "task": sc.route.task,
            "instruction": sc.instruction, "plan": self.plan.to_dict(), "true_plan": sc.plan.to_dict(),
            "world_seed": sc.world.seed, "family": sc.world.family,
            "outcome": {"reason": outcome,
                        "terminal_satisfied": bool(self.geo.terminal_satisfied(final.x, final.y, final.speed)),
                        "stages": [{"kind": st.kind, "status": st.status, "detail": st.detail,
                                    "wrong_entered": st.wrong_entered}
                                   for st in self.tracker.stages],
                        "final_phase": reported[-1]["phase"] if reported else None,
                        "plan_complete": bool(reported) and reported[-1]["phase_index"] == len(self.plan.phases) - 1},
            "reference_path": np.round(sc.reference_path, 3).tolist(), "reference_length": sc.reference_length,
            "executed_length": path_length(traj[:, :2]), "duration_s": float(final.t),
            "wall_s": time.perf_counter() - self.wall,
            "trajectory": np.round(traj[::2], 4).tolist(),  # 10 Hz: x, y, yaw, u, v, r, t
            "observations": self.observations, "decisions": self.decisions,
        }
