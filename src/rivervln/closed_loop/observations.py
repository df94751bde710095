"""What ``RiverVLN-v0`` observes, chosen by config as HighwayEnv does:
``gym.make("RiverVLN-v0", config={"observation": {"type": "numeric", "visual": "features"}})``.

- ``"full"`` (the default): exactly what a closed-loop Agent gets, the newest camera frame, the pose,
  the detector's output, the time, the chart's fork distance and the instruction as text (a
  ``Text`` space, which RL libraries that want arrays do not take).
- ``"numeric"``: arrays only (Stable-Baselines3's ``check_env`` accepts it), the perception a
  :class:`~rivervln.closed_loop.PolicyAgent` computes for itself done by the env: ``instruction`` the
  frozen MiniLM embedding (TEXT_DIM,), ``phase`` a one-hot of the online phase manager's phase
  (len(PHASES),) following the rule decomposer's plan on every observation's detections,
  ``grounding`` G_t in the policy's form (GROUNDING_DIM,), ``pose`` world (x m, y m, yaw rad),
  ``speed`` (m/s over the last metre), ``time`` (s), ``fork_ahead`` (m, capped at FORK_HORIZON); and
  by ``visual``: ``"pixels"`` the frame as ``image`` (H, W, 3) uint8, ``"features"`` the frozen
  backbone's features (``backbone``, default the pooled EfficientNet-Lite0, 1280 per frame) as
  ``visual``, or ``"none"``. Its phase manager's reports are attached to the episode record (P-Acc
  and G-Acc in ``info["metrics"]``) and a stop phase makes the executor keep station, as in
  :func:`~rivervln.closed_loop.run_episode`.
"""

from __future__ import annotations

import string
from dataclasses import dataclass

import numpy as np
from gymnasium import spaces

from rivervln.closed_loop.agent import AgentReport, Observation, terminal_intent
from rivervln.config import from_dict
from rivervln.errors import ConfigError
from rivervln.language.minilm_shape import TEXT_DIM
from rivervln.perception.backbone_spec import DEFAULT_BACKBONE, feature_dim
from rivervln.perception.grounding import GROUNDING_DIM
from rivervln.perception.onboard import OnboardPerception
from rivervln.perception.phase_manager import PhaseManager
from rivervln.planning.terminal import NO_STOP, TerminalIntent
from rivervln.tasks.plan import PHASES, PhasePlan
from rivervln.world.categories import CATEGORIES

INSTRUCTION_CHARS = string.ascii_letters + string.digits + " ,.;:'-!?()"
POSE_BOUND = 1e5  # m (and rad: headings are unwrapped)
FORK_HORIZON = 10_000.0  # m: the fork_ahead of a branch that ends without a fork
MAX_DETECTIONS = 32  # rows of the detections array (a frame has far fewer)
OBSERVATION_TYPES = ("full", "numeric")
VISUALS = ("pixels", "features", "none")


@dataclass(frozen=True)
class ObservationConfig:
    type: str = "full"  # one of OBSERVATION_TYPES
    visual: str = "pixels"  # numeric only: one of VISUALS
    backbone: str = DEFAULT_BACKBONE  # numeric with visual "features": the frozen backbone's name

    def __post_init__(self) -> None:
        if self.type not in OBSERVATION_TYPES:
            raise ConfigError(f"observation type {self.type!r} is not one of {list(OBSERVATION_TYPES)}")
        if self.visual not in VISUALS:
            raise ConfigError(f"observation visual {self.visual!r} is not one of {list(VISUALS)}")
        feature_dim(self.backbone)  # a name this rivervln knows (BackboneUnavailable otherwise)

    @classmethod
    def from_dict(cls, data: dict) -> ObservationConfig:
        return from_dict(cls, data, where="observation config")


def make_observer(config: ObservationConfig, image_shape: tuple[int, int, int]):
    """The observation type of ``config`` for a camera giving (H, W, 3) frames."""
    return FullObservation(image_shape) if config.type == "full" else NumericObservation(config, image_shape)


class FullObservation:
    """The Agent's own observation (the default)."""

    terminal = NO_STOP  # no phase of its own: the executor's stop rule alone decides

    def __init__(self, image_shape: tuple[int, int, int]):
        self.space = spaces.Dict({
            "image": spaces.Box(0, 255, image_shape, np.uint8),
            "pose": spaces.Box(-POSE_BOUND, POSE_BOUND, (3,), np.float64),
            "instruction": spaces.Text(max_length=1000, min_length=1, charset=INSTRUCTION_CHARS),
            "detections": spaces.Box(-1.0, float(len(CATEGORIES)), (MAX_DETECTIONS, 6), np.float32),
            "time": spaces.Box(0.0, 1e6, (1,), np.float64),  # s
            "fork_ahead": spaces.Box(0.0, FORK_HORIZON, (1,), np.float64),  # m
        })

    def reset(self, instruction: str, plan: PhasePlan) -> None:
        self.text = "".join(c for c in instruction if c in INSTRUCTION_CHARS)[:1000]

    def observe(self, obs: Observation) -> None:
        """Nothing to follow between frames."""

    def report(self) -> AgentReport | None:
        return None  # no phase, no grounding: the record keeps the truth only

    def __call__(self, last: Observation) -> dict:
        dets = np.full((MAX_DETECTIONS, 6), -1.0, np.float32)
        for row, d in zip(dets, last.detections[:MAX_DETECTIONS], strict=False):
            row[:] = (CATEGORIES.index(d.category), *d.box_norm, d.score)
        return {"image": last.rgb.copy(), "pose": np.array(last.pose, np.float64), "detections": dets,
                "time": np.array([last.t], np.float64), "instruction": self.text,
                "fork_ahead": np.array([min(last.fork_ahead, FORK_HORIZON)], np.float64)}


class NumericObservation:
    """Arrays only: the instruction embedded, the online phase and G_t, the pose and the visual input."""

    def __init__(self, config: ObservationConfig, image_shape: tuple[int, int, int]):
        from rivervln.language.text_encoder import TextEncoder

        self.config = config
        self.backbone = None
        box = {"instruction": spaces.Box(-1.0, 1.0, (TEXT_DIM,), np.float32),
               "phase": spaces.Box(0.0, 1.0, (len(PHASES),), np.float32),
               "grounding": spaces.Box(-1.0, float(len(CATEGORIES)), (GROUNDING_DIM,), np.float32),
               "pose": spaces.Box(-POSE_BOUND, POSE_BOUND, (3,), np.float32),
               "speed": spaces.Box(0.0, 100.0, (1,), np.float32),  # m/s
               "time": spaces.Box(0.0, 1e6, (1,), np.float32),
               "fork_ahead": spaces.Box(0.0, FORK_HORIZON, (1,), np.float32)}
        if config.visual == "pixels":
            box["image"] = spaces.Box(0, 255, image_shape, np.uint8)
        elif config.visual == "features":
            from rivervln.perception.backbone import backbone_from_name

            self.backbone = backbone_from_name(config.backbone)
            box["visual"] = spaces.Box(-np.inf, np.inf, (self.backbone.dim,), np.float32)
        self.space = spaces.Dict(box)
        self.perception = OnboardPerception(TextEncoder())

    @property
    def manager(self) -> PhaseManager | None:
        return self.perception.manager

    def reset(self, instruction: str, plan: PhasePlan) -> None:
        self.perception.reset(instruction, plan)

    def observe(self, obs: Observation) -> None:
        """One frame through the perception a PolicyAgent uses (its phase manager, the step and speed)."""
        self.perception.observe(obs)

    def report(self) -> AgentReport:
        return self.perception.report()

    @property
    def terminal(self) -> TerminalIntent:
        """The executor's view of the manager's stop (its phase, fix and a bare stop's distance)."""
        return terminal_intent(self.report())

    def __call__(self, last: Observation) -> dict:
        phase = np.zeros(len(PHASES), np.float32)
        phase[PHASES.index(self.manager.phase)] = 1.0
        out = {"instruction": self.perception.text.copy(), "phase": phase,
               "grounding": self.manager.grounding.policy_vector(False).astype(np.float32),
               "pose": np.asarray(last.pose, np.float32), "speed": np.array([self.perception.speed], np.float32),
               "time": np.array([last.t], np.float32),
               "fork_ahead": np.array([min(last.fork_ahead, FORK_HORIZON)], np.float32)}
        if self.config.visual == "pixels":
            out["image"] = last.rgb.copy()
        elif self.backbone is not None:
            out["visual"] = self.backbone(last.rgb[None])[0].astype(np.float32)
        return out
