"""The phase manager's view of a recorded route: the phase, phase age and G_t the closed loop would feed.

The phase oracle labels a route's frames with the true phase, which begins exactly where the route's
geometry says (a stop-near-target phase 15 m before the stop point). Online the phase manager (eq. 3)
decides from detections and enters phases tens of metres early or late (docs/history.md), so a policy
trained on the oracle's phases and ages learns timings it never gets in the closed loop: it stops where
the oracle's age says, not where the target is. Here a route's stored ground-truth boxes go through the
simulated detector (seeded per route and instruction, as the closed loop seeds one detector per
episode) and that instruction's phase manager, frame by frame, as an agent's
:class:`~rivervln.perception.onboard.OnboardPerception` runs them online (G_t in the same form,
:func:`~rivervln.perception.target_fix.policy_grounding`). The training targets stay the
clean expert's intent from each frame's state, so the policy learns to act right in the world whatever
the manager says, reading where it is from vision and G_t.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np

from rivervln.data.loader import Episode
from rivervln.perception.grounding import GROUNDING_DIM
from rivervln.perception.phase_manager import PhaseManager, PhaseManagerConfig
from rivervln.perception.target_fix import FIX_SIZE, TargetLocator, policy_grounding
from rivervln.sensors import DetectorConfig, SimulatedDetector, public_detections
from rivervln.sensors.boxes import box_from_dict
from rivervln.tasks.plan import PHASES
from rivervln.world.chart import ForkChart


@dataclass(frozen=True)
class OnlinePhases:
    """Per frame of one (route, instruction): ``phase`` (n,) index into PHASES, ``age`` (n,) m since the
    manager's last transition, ``grounding`` (n, Dg) G_t as the policy reads it (``Grounding.policy_vector``)."""

    phase: np.ndarray
    age: np.ndarray
    grounding: np.ndarray


def detector_seed(seed: int, route_id: str, instruction: int) -> int:
    """The simulated detector's seed for one (route, instruction) of a training run with ``seed``."""
    return int(np.random.default_rng([int(seed), zlib.crc32(route_id.encode()), int(instruction)])
               .integers(2**31 - 1))


def online_phases(episode: Episode, seed: int, grounding_noise: float = 1.0, grounding_memory: bool = False,
                  manager: PhaseManagerConfig | None = None, target_fix: bool = False) -> list[OnlinePhases]:
    """One :class:`OnlinePhases` per instruction of ``episode``: its phase manager run over the frames on
    simulated detections of their boxes (``detector_seed(seed, route, instruction)``, at detector noise
    ``grounding_noise``); ``grounding_memory``: G_t keeps a lost target's last sighting; ``target_fix``: G_t
    carries the manager's triangulated target."""
    boxes = [[box_from_dict(b) for b in episode.boxes(k)] for k in range(episode.n_frames)]  # parsed once
    poses = episode.poses
    steps = np.r_[0.0, np.hypot(*np.diff(poses[:, :2], axis=0).T)]
    n = episode.n_frames
    chart = ForkChart(episode.world)
    forks = [chart.fork_ahead(poses[k, :2]) for k in range(n)]
    out = []
    for j, plan in enumerate(episode.plans):
        detector = SimulatedDetector(DetectorConfig(noise=grounding_noise),
                                     seed=detector_seed(seed, episode.route_id, j))
        pm = PhaseManager(plan, manager or PhaseManagerConfig.per_metre())
        phase, age = np.empty(n, np.int64), np.empty(n, np.float32)
        grounding = np.empty((n, GROUNDING_DIM + (FIX_SIZE if target_fix else 0)), np.float32)
        for k in range(n):
            pm.update(public_detections(detector.detect(None, boxes[k], frame_index=k)), float(steps[k]),
                      float(poses[k, 2]), poses[k, :2], forks[k])
            phase[k], age[k] = PHASES.index(pm.phase), pm.distance
            grounding[k] = policy_grounding(pm.grounding, pm.fix, grounding_memory, target_fix)
        out.append(OnlinePhases(phase, age, grounding))
    return out


def oracle_fixes(episode: Episode, seed: int, grounding_noise: float = 1.0) -> np.ndarray:
    """(n_frames, 3) the triangulated target fix (:meth:`TargetFix.vector`, zeros without one) of the
    route's annotated active target, frame by frame, from the simulated detector's boxes of that object
    (its jitter and misses at detector noise ``grounding_noise``; seeded as instruction 0's detector): the
    fix a policy trained on the oracle's phases reads beside the annotated G_t. The locator restarts when
    the active target changes."""
    detector = SimulatedDetector(DetectorConfig(noise=grounding_noise), seed=detector_seed(seed, episode.route_id, 0))
    locator, poses = TargetLocator(), episode.poses
    out = np.zeros((episode.n_frames, FIX_SIZE), np.float32)
    active_id = None
    for k in range(episode.n_frames):
        stored = episode.boxes(k)
        now = next((b["object_id"] for b in stored if b.get("active")), active_id)
        if now != active_id:
            locator.reset()
            active_id = now
        seen = [d for d in detector.detect(None, [box_from_dict(b) for b in stored], frame_index=k)
                if d.object_id == active_id and active_id is not None]
        if seen:
            locator.add(poses[k], max(seen, key=lambda d: d.score).box_norm)
        found = locator.fix(poses[k])
        if found is not None:
            out[k] = found.vector()
    return out
