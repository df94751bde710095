"""The learned policy as an :class:`~rivervln.closed_loop.agent.Agent`: it owns its perception.

Each observation (one frame per metre of travel, as the dataset's history) goes through the frozen
backbone once, and its detections through the agent's own phase manager (eq. 3) and target grounding.
A decision builds the policy's inputs with :func:`rivervln.policies.inputs.policy_sample`,
the same builder training uses: the latest H features and motion increments, the instruction
embedding, the online phase and G_t. Increments are body-frame (x forward, y left, yaw
counter-clockwise) relative to the newest observation's pose.
"""

from __future__ import annotations

from collections import deque

import numpy as np
import torch

from rivervln.closed_loop.agent import AgentReport, Observation
from rivervln.geometry import increments_from_poses
from rivervln.perception.phase_manager import PhaseManager, PhaseManagerConfig
from rivervln.perception.target_fix import with_fix
from rivervln.policies.configuration import PolicyConfig
from rivervln.policies.inputs import batch_of_one, policy_sample
from rivervln.policies.modeling import PolicyInputs
from rivervln.tasks.plan import PhasePlan


class PolicyAgent:
    """A trained ``model`` (eval mode) with its ``policy`` config, the frozen ``backbone`` (frames ->
    features) and ``text_encoder`` (``encode(list[str]) -> (N, D)``). ``terminal_goal``: its report
    carries the stop target's fix and a bare stop's expected distance, so the executor brings the vessel
    to rest there (a policy that tracks no phase never does); False leaves the stop to the predictions
    (the "learned stop" row)."""

    def __init__(self, model: torch.nn.Module, policy: PolicyConfig, backbone, text_encoder,
                 manager: PhaseManagerConfig | None = None, terminal_goal: bool = True):
        self.model, self.policy, self.backbone, self.text_encoder = model, policy, backbone, text_encoder
        self.terminal_goal = terminal_goal and policy.use_phase
        self.manager_config = manager or PhaseManagerConfig.per_metre()
        self._texts: dict[str, np.ndarray] = {}
        self.manager: PhaseManager | None = None

    def reset(self, instruction: str, plan: PhasePlan) -> None:
        if instruction not in self._texts:
            self._texts[instruction] = np.asarray(self.text_encoder.encode([instruction])[0], np.float32)
        self.text = self._texts[instruction]
        self.manager = PhaseManager(plan, self.manager_config)
        self.features: deque[np.ndarray] = deque(maxlen=self.policy.history)
        self.motion: deque[np.ndarray] = deque(maxlen=self.policy.history)
        self.dt: deque[float] = deque(maxlen=self.policy.history)
        self.last_pose: np.ndarray | None = None
        self.last_t = 0.0

    def observe(self, obs: Observation) -> None:
        if self.manager is None:
            raise RuntimeError("reset() before observe()")
        pose = np.asarray(obs.pose, float)
        inc = np.zeros(3) if self.last_pose is None else increments_from_poses(np.stack([self.last_pose, pose]))[0]
        step = 0.0 if self.last_pose is None else float(np.hypot(*(pose[:2] - self.last_pose[:2])))
        self.features.append(self.backbone(obs.rgb[None])[0].astype(np.float32))
        self.motion.append(inc.astype(np.float32))
        self.dt.append(0.0 if self.last_pose is None else float(obs.t) - self.last_t)
        self.manager.update(obs.detections, step, float(pose[2]), pose[:2], obs.fork_ahead, obs.channel_offset,
                            obs.channel_s)
        self.last_pose, self.last_t = pose, float(obs.t)

    def inputs(self) -> PolicyInputs:
        if not self.features:
            raise RuntimeError("act() before the first observe()")
        m = self.manager
        grounding = m.grounding.policy_vector(self.policy.grounding_memory)
        if self.policy.target_fix:
            grounding = with_fix(grounding, m.fix)
        return batch_of_one(policy_sample(np.stack(self.features), np.stack(self.motion), self.text, m.phase,
                                          grounding, self.policy.history, np.array(self.dt), m.distance))

    @torch.inference_mode()
    def act(self) -> np.ndarray:
        """(horizon, 3) predicted body-frame increments from the newest observation's pose."""
        return self.model(self.inputs())[0].double().numpy()

    def report(self) -> AgentReport:
        if self.manager is None:
            return AgentReport()
        m = self.manager
        g = m.grounding
        if not self.terminal_goal:
            return AgentReport(m.phase, m.index, g.detection if g.visible else None)
        return AgentReport(m.phase, m.index, g.detection if g.visible else None, m.stop_fix(), m.stop_in(),
                           m.step.target)
