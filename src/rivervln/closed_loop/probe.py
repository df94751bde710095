"""The evaluator's side of an episode: ground truth the agent never sees, and the episode record.

An :class:`EpisodeProbe` follows the vessel with the phase oracle (the true phase and target at
each observation, for P-Acc and G-Acc) and the stage tracker (which sub-goals the track completed or
got wrong), keeps one entry per observation (the truth, plus what the agent reported about it) and
one per decision, counts P-Acc's and G-Acc's hits as the agent reports, and writes the
:class:`~rivervln.closed_loop.record.EpisodeRecord` that metrics, tables and media read.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from rivervln.closed_loop.agent import AgentReport
from rivervln.closed_loop.episodes import Scenario
from rivervln.closed_loop.metrics import ObservationCounts, RunningNDTW, score
from rivervln.closed_loop.record import EpisodeEnd, EpisodeRecord, ObservationEntry
from rivervln.errors import CallOrderError
from rivervln.geometry import path_length
from rivervln.tasks.oracle import PhaseOracle
from rivervln.tasks.plan import PhasePlan
from rivervln.tasks.progress import StageTracker
from rivervln.tasks.route import RouteGeometry


class EpisodeProbe:
    def __init__(self, scenario: Scenario, plan: PhasePlan | None):
        self.scenario, self.plan = scenario, plan
        self.geo = RouteGeometry(scenario.world, scenario.route)
        self.oracle = PhaseOracle(scenario.world, scenario.route, scenario.plan)
        self.tracker = StageTracker(scenario.world, scenario.route)
        self.observations: list[ObservationEntry] = []
        self.decisions: list[dict] = []
        self.counts = ObservationCounts(plan is not None and len(plan.phases) == len(scenario.plan.phases))
        self.reference_path = np.round(scenario.reference_path, 3)  # as the record keeps it
        self._ndtw: RunningNDTW | None = None  # made on the first running score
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
        self.observations.append(ObservationEntry(
            t=round(t, 3), pose=np.round(pose, 4).tolist(), phase=None, phase_index=None,
            true_phase=self.oracle.phase, true_phase_index=true_index, grounded=None, grounded_box=None,
            grounded_label=None, true_target=self.oracle.target_id, detections=len(detections)))

    def attach(self, report: AgentReport) -> None:
        """What the agent reported after the oldest observation it has not reported on yet."""
        if self._reported >= len(self.observations):
            raise CallOrderError("attach() without an observation to attach to: observation() first")
        entry = self.observations[self._reported]
        self._reported += 1
        det = report.grounded
        entry.phase, entry.phase_index = report.phase, report.phase_index
        entry.grounded, entry.grounded_box = self._true_object(det), report.grounded_box
        entry.grounded_label = det.category if det is not None else None
        self.counts.add(entry)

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

    def end(self, final, outcome: str | None) -> EpisodeEnd:
        """The episode's end as of the ``final`` vessel state (``outcome`` None while it runs)."""
        reported = [o for o in self.observations if o.phase is not None]
        return EpisodeEnd(reason=outcome,
                          terminal_satisfied=bool(self.geo.terminal_satisfied(final.x, final.y, final.speed)),
                          stages=[dataclasses.replace(st) for st in self.tracker.stages],
                          final_phase=reported[-1].phase if reported else None,
                          plan_complete=bool(reported) and self.plan is not None
                          and reported[-1].phase_index == len(self.plan.phases) - 1)

    def running_metrics(self, states: np.ndarray, final, outcome: str | None) -> dict:
        """The metrics so far, from the counts kept as the agent reported and the running nDTW: equal
        to the metrics of :meth:`record` at this point, without writing it."""
        traj = _track(states, final)
        if self._ndtw is None:
            self._ndtw = RunningNDTW(self.reference_path)
        return score(self.end(final, outcome), self.counts, self.scenario.reference_length,
                     path_length(traj[:, :2]), self._ndtw.update(np.round(traj[::2, :2], 4)))

    def record(self, states: np.ndarray, final, outcome: str | None) -> EpisodeRecord:
        """``states`` (N, 7) the 20 Hz track (x, y, yaw, u, v, r, t); ``final`` the last vessel state."""
        sc = self.scenario
        traj = _track(states, final)
        return EpisodeRecord(
            episode_id=sc.spec.episode_id, spec=sc.spec, task=sc.route.task, instruction=sc.instruction,
            plan=self.plan, true_plan=sc.plan, world_seed=sc.world.seed, family=sc.world.family,
            outcome=self.end(final, outcome), reference_path=self.reference_path,
            reference_length=sc.reference_length, executed_length=path_length(traj[:, :2]),
            duration_s=float(final.t), wall_s=time.perf_counter() - self.wall,
            trajectory=np.round(traj[::2], 4),  # 10 Hz
            observations=self.observations, decisions=self.decisions)


def _track(states: np.ndarray, final) -> np.ndarray:
    return states if len(states) else np.array([(final.x, final.y, final.yaw, 0, 0, 0, 0.0)])
