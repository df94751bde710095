"""The online policy side of the receding-horizon loop: observations in, six SE(2) increments out.

Each observation (one frame per metre of travel, as the dataset's history) goes through the frozen
backbone once; its detections update the phase manager and target grounding. A decision stacks the
latest H features and motion increments (oldest first, current last, masked where the episode is
younger than H), the instruction embedding, the online phase and G_t, and runs the policy.
Increments are body-frame (x forward, y left, yaw counter-clockwise) relative to the newest frame.
"""

from __future__ import annotations

from collections import deque

import numpy as np
import torch

from rivervln.geometry import increments_from_poses
from rivervln.navigation.phase_manager import PhaseManager, PhaseManagerConfig
from rivervln.navigation.policy_config import PolicyConfig
from rivervln.navigation.policy_models import PolicyInputs
from rivervln.sensors import Detection
from rivervln.tasks.plan import PHASES, PhasePlan


class PolicyAgent:
    """One episode's online state around a trained policy (``model`` in eval mode)."""

    def __init__(self, model: torch.nn.Module, policy: PolicyConfig, backbone, text_embedding: np.ndarray,
                 plan: PhasePlan, manager: PhaseManagerConfig | None = None):
        self.model, self.policy, self.backbone = model, policy, backbone
        self.text = torch.as_tensor(np.asarray(text_embedding, np.float32))[None]
        self.manager = PhaseManager(plan, manager or PhaseManagerConfig.per_metre())
        h = policy.history
        self.features: deque[np.ndarray] = deque(maxlen=h)
        self.motion: deque[np.ndarray] = deque(maxlen=h)
        self.last_pose: np.ndarray | None = None

    @property
    def phase(self) -> str:
        return self.manager.phase

    @property
    def phase_index(self) -> int:
        return self.manager.index

    @property
    def grounding(self):
        return self.manager.grounding

    @property
    def anchor(self) -> np.ndarray:
        """World pose of the newest observation: the frame the next decision's increments start from."""
        if self.last_pose is None:
            raise RuntimeError("decide() before the first observe()")
        return self.last_pose

    def observe(self, rgb: np.ndarray, pose_world, detections: list[Detection]) -> None:
        pose = np.asarray(pose_world, float)
        if self.last_pose is None:
            inc, dist = np.zeros(3), 0.0
        else:
            inc = increments_from_poses(np.stack([self.last_pose, pose]))[0]
            dist = float(np.hypot(inc[0], inc[1]))
        self.features.append(self.backbone(rgb[None])[0].astype(np.float32))
        self.motion.append(inc.astype(np.float32))
        self.manager.update(detections, dist, float(pose[2]))
        self.last_pose = pose

    def inputs(self) -> PolicyInputs:
        h, n = self.policy.history, len(self.features)
        visual = np.zeros((h, self.policy.visual_dim), np.float32)
        motion = np.zeros((h, 3), np.float32)
        mask = np.zeros(h, bool)
        visual[h - n:] = np.stack(self.features)
        motion[h - n:] = np.stack(self.motion)
        mask[h - n:] = True
        grounding = self.grounding.for_policy().vector()
        return PolicyInputs(torch.from_numpy(visual)[None], torch.from_numpy(motion)[None],
                            torch.from_numpy(mask)[None], self.text,
                            torch.tensor([PHASES.index(self.phase)]), torch.from_numpy(grounding)[None])

    @torch.inference_mode()
    def decide(self) -> np.ndarray:
        """(horizon, 3) predicted body-frame increments from :attr:`anchor`."""
        return self.model(self.inputs())[0].double().numpy()
