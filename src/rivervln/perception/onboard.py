"""What the boat believes: the one perception a closed-loop agent and the env's numeric observation share.

:class:`OnboardPerception` takes one observation at a time (one frame per metre of travel, as the
dataset's history) and keeps: the instruction's frozen embedding, the online phase manager (eq. 3:
the phase, target grounding G_t, the target's fix, the stop point), the metres travelled since the
previous observation (``step``), the speed over it (m/s) and, with a ``backbone`` and a ``history``
length H, the latest H frame features, body-frame motion increments (dx m, dy m, dyaw rad from the
previous pose; REP-103: x forward, y left, yaw counter-clockwise) and intervals (s). Its
:meth:`report` is :class:`AgentReport`, what an agent tells the evaluator and the executor.

An observation is anything with ``rgb`` (H, W, 3) uint8, ``pose`` world (x m, y m, yaw rad),
``detections``, ``t`` (s), ``fork_ahead``, ``channel_offset`` and ``channel_s`` (m; None without a
chart): :class:`rivervln.closed_loop.agent.Observation`.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from rivervln.errors import CallOrderError, ConfigError, VesselStateError
from rivervln.geometry import increments_from_poses
from rivervln.perception.phase_manager import PhaseManager, PhaseManagerConfig
from rivervln.perception.target_fix import TargetFix
from rivervln.sensors import Detection
from rivervln.tasks.plan import PhasePlan


@dataclass(frozen=True)
class AgentReport:
    """What an agent believes after its latest observation: its phase (name and index in its plan),
    the detection it grounded the phase's target in, its fix of that target (bearings + odometry;
    :class:`~rivervln.perception.target_fix.TargetFix`, with the world point) and, in a bare stop, the
    metres down the channel it expects are left to the stop point (the chart's channel metres where
    its observations carry them, else metres of travel), and the category its plan gives the phase's
    target (``target``, e.g. ``"moored_boat"``). None where it has no such notion; the executor takes a
    stop phase's stop point from the fix or the distance (DESIGN.md §8)."""

    phase: str | None = None
    phase_index: int | None = None
    grounded: Detection | None = None
    fix: TargetFix | None = None
    stop_in: float | None = None
    target: str | None = None

    @property
    def grounded_box(self) -> list[float] | None:
        return None if self.grounded is None else [round(v, 4) for v in self.grounded.box_norm]


class OnboardPerception:
    """``text_encoder`` (``encode(list[str]) -> (N, D)``, cached per instruction), the phase manager's
    ``manager`` config (default: one observation per metre), and optionally the frozen ``backbone``
    (frames -> features) whose latest ``history`` features are kept with their motion."""

    def __init__(self, text_encoder, manager: PhaseManagerConfig | None = None, backbone=None,
                 history: int | None = None):
        if (backbone is None) != (history is None) or (history is not None and history < 1):
            raise ConfigError(f"OnboardPerception keeps features with both a backbone and a history of at least 1 "
                              f"observation, or neither (got backbone {backbone is not None}, history {history!r})")
        self.text_encoder, self.backbone, self.history = text_encoder, backbone, history
        self.manager_config = manager or PhaseManagerConfig.per_metre()
        self.manager: PhaseManager | None = None

    def reset(self, instruction: str, plan: PhasePlan) -> None:
        """A new episode: ``instruction`` its text (a str) and ``plan`` the :class:`PhasePlan` decomposed from
        it (``rivervln.language.decompose(instruction)``); another type is a :class:`ConfigError`."""
        if not isinstance(instruction, str) or not isinstance(plan, PhasePlan):
            raise ConfigError(f"reset(instruction, plan) takes the instruction's text (a str) and its PhasePlan "
                              f"(rivervln.language.decompose(instruction)); got {type(instruction).__name__} and "
                              f"{type(plan).__name__}")
        self.text = np.asarray(self.text_encoder.encode([instruction])[0], np.float32)
        self.manager = PhaseManager(plan, self.manager_config)
        self.features: deque[np.ndarray] = deque(maxlen=self.history)
        self.motion: deque[np.ndarray] = deque(maxlen=self.history)
        self.dt: deque[float] = deque(maxlen=self.history)
        self.last_pose: np.ndarray | None = None
        self.last_t = 0.0
        self.step = 0.0  # m since the previous observation
        self.speed = 0.0  # m/s over the last observation interval that took time

    def observe(self, obs) -> None:
        """One frame: its features (with a backbone and a history), the motion since the previous pose,
        and its detections through the phase manager."""
        if self.manager is None:
            raise CallOrderError("observe() before reset(): reset(instruction, plan) starts an episode")
        pose, t = _pose_and_time(obs)
        first = self.last_pose is None
        self.step = 0.0 if first else float(np.hypot(*(pose[:2] - self.last_pose[:2])))
        if not first and t > self.last_t:
            self.speed = self.step / (t - self.last_t)
        if self.backbone is not None:
            inc = np.zeros(3) if first else increments_from_poses(np.stack([self.last_pose, pose]))[0]
            self.features.append(self.backbone(obs.rgb[None])[0].astype(np.float32))
            self.motion.append(inc.astype(np.float32))
            self.dt.append(0.0 if first else t - self.last_t)
        self.manager.update(obs.detections, self.step, float(pose[2]), pose[:2], obs.fork_ahead, obs.channel_offset,
                            obs.channel_s)
        self.last_pose, self.last_t = pose, t

    def report(self, terminal_goal: bool = True) -> AgentReport:
        """The phase and its grounded detection; with ``terminal_goal`` also the stop's fix, a bare
        stop's expected distance and the target's category (what the executor stops on)."""
        m = self.manager
        if m is None:
            return AgentReport()
        g = m.grounding
        grounded = g.detection if g.visible else None
        if not terminal_goal:
            return AgentReport(m.phase, m.index, grounded)
        return AgentReport(m.phase, m.index, grounded, m.stop_fix(), m.stop_in(), m.step.target)


def _pose_and_time(obs) -> tuple[np.ndarray, float]:
    """An observation's pose (x m, y m, yaw rad) and time (s) as the motion history keeps them: three finite
    numbers and one; else a :class:`VesselStateError` before anything is kept (a NaN pose made NaN
    increments, speeds and phase distances, silently)."""
    try:
        pose = np.asarray(obs.pose, float)
        t = float(obs.t)
    except (TypeError, ValueError) as exc:
        raise VesselStateError(f"an observation's pose is (x m, y m, yaw rad) and its t a time (s); got pose "
                               f"{obs.pose!r:.80}, t {obs.t!r:.40} ({exc})") from None
    if pose.shape != (3,) or not np.isfinite(pose).all() or not np.isfinite(t):
        raise VesselStateError(f"an observation's pose is three finite numbers (x m, y m, yaw rad) and its t a finite "
                               f"time (s); got pose {pose.tolist()!r:.80}, t {t!r}: the perception keeps no NaN or "
                               f"infinite motion")
    return pose, t
