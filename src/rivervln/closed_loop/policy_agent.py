"""The learned policy as an :class:`~rivervln.closed_loop.agent.Agent`: a model, its processor and the
agent's own perception.

Each observation (one frame per metre of travel, as the dataset's history) goes through the agent's
:class:`~rivervln.perception.onboard.OnboardPerception`: the frozen backbone once, its detections
through the phase manager (eq. 3) and target grounding. A decision is the family's processor
(:func:`rivervln.policies.modeling.make_processor`) on that perception, which builds the inputs with
:func:`rivervln.policies.inputs.policy_sample`, the same builder training uses: the latest H features
and motion increments, the instruction embedding, the online phase and G_t. Increments are body-frame
(x forward, y left, yaw counter-clockwise): the motion inputs from each observation's previous pose, the
predictions from the newest observation's pose.
"""

from __future__ import annotations

import numpy as np
import torch

from rivervln.closed_loop.agent import AgentReport, Observation
from rivervln.errors import CallOrderError
from rivervln.perception.onboard import OnboardPerception
from rivervln.perception.phase_manager import PhaseManager, PhaseManagerConfig
from rivervln.policies.configuration import PolicyConfig
from rivervln.policies.inputs import PolicyInputs
from rivervln.policies.modeling import make_processor
from rivervln.policies.processor import PolicyProcessor
from rivervln.tasks.plan import PhasePlan


class PolicyAgent:
    """A trained ``model`` (eval mode) with its ``policy`` config, the frozen ``backbone`` (frames ->
    features), ``text_encoder`` (``encode(list[str]) -> (N, D)``) and the family's ``processor`` (default:
    the registry's for ``policy``; :func:`rivervln.policies.factory.load_policy` gives it).
    ``terminal_goal``: its report carries the stop target's fix and a bare stop's expected distance, so
    the executor brings the vessel to rest there (a policy that tracks no phase never does); False leaves
    the stop to the predictions (the "learned stop" row)."""

    def __init__(self, model: torch.nn.Module, policy: PolicyConfig, backbone, text_encoder,
                 manager: PhaseManagerConfig | None = None, terminal_goal: bool = True,
                 processor: PolicyProcessor | None = None):
        self.model, self.policy, self.backbone, self.text_encoder = model, policy, backbone, text_encoder
        self.terminal_goal = terminal_goal and policy.use_phase
        self.perception = OnboardPerception(text_encoder, manager, backbone, policy.history)
        self.processor = processor or make_processor(policy)

    @property
    def manager(self) -> PhaseManager | None:
        return self.perception.manager

    @property
    def policy_runtime(self) -> str:
        """What runs the decisions: "onnxruntime" (an OnnxPolicy says so) or "torch"."""
        return getattr(self.model, "runtime", "torch")

    def reset(self, instruction: str, plan: PhasePlan) -> None:
        """A new episode: the instruction's text and its PhasePlan (another type: ConfigError)."""
        self.perception.reset(instruction, plan)

    def observe(self, obs: Observation) -> None:
        self.perception.observe(obs)

    def inputs(self) -> PolicyInputs:
        if self.perception.manager is None:
            raise CallOrderError("act() before reset(): reset(instruction, plan) starts an episode, then observe() "
                                 "its first frame, then act()")
        if not self.perception.features:
            raise CallOrderError("act() before the first observe(): observe the first frame, then decide")
        return self.processor(self.perception)

    @torch.inference_mode()
    def act(self) -> np.ndarray:
        """(horizon, 3) predicted body-frame increments from the newest observation's pose."""
        return self.model(self.inputs())[0].double().numpy()

    def report(self) -> AgentReport:
        return self.perception.report(self.terminal_goal)
