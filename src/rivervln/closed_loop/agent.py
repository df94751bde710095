"""The policy side of the receding-horizon loop: observations in, six SE(2) increments out.

Each observation (one frame per metre of travel, as the dataset's history) goes through the frozen
backbone once. A decision stacks the latest H features and motion increments (oldest first, current
last, masked where the episode is younger than H), the instruction embedding, the online phase and
G_t from the session's phase manager, and runs the policy. Increments are body-frame (x forward,
y left, yaw counter-clockwise) relative to the newest observation's pose.
"""

from __future__ import annotations

from collections import deque

import numpy as np
import torch

from rivervln.geometry import increments_from_poses
from rivervln.navigation.grounding import Grounding
from rivervln.navigation.policy_config import PolicyConfig
from rivervln.navigation.policy_models import PolicyInputs
from rivervln.tasks.plan import PHASES


class PolicyAgent:
    """One episode's history around a trained policy (``model`` in eval mode)."""

    def __init__(self, model: torch.nn.Module, policy: PolicyConfig, backbone, text_embedding: np.ndarray):
        self.model, self.policy, self.backbone = model, policy, backbone
        self.text = torch.as_tensor(np.asarray(text_embedding, np.float32))[None]
        self.features: deque[np.ndarray] = deque(maxlen=policy.history)
        self.motion: deque[np.ndarray] = deque(maxlen=policy.history)
        self.last_pose: np.ndarray | None = None

    def observe(self, rgb: np.ndarray, pose_world) -> None:
        pose = np.asarray(pose_world, float)
        inc = np.zeros(3) if self.last_pose is None else increments_from_poses(np.stack([self.last_pose, pose]))[0]
        self.features.append(self.backbone(rgb[None])[0].astype(np.float32))
        self.motion.append(inc.astype(np.float32))
        self.last_pose = pose

    def inputs(self, phase: str, grounding: Grounding) -> PolicyInputs:
        h, n = self.policy.history, len(self.features)
        if n == 0:
            raise RuntimeError("decide() before the first observe()")
        visual = np.zeros((h, self.policy.visual_dim), np.float32)
        motion = np.zeros((h, 3), np.float32)
        mask = np.zeros(h, bool)
        visual[h - n:] = np.stack(self.features)
        motion[h - n:] = np.stack(self.motion)
        mask[h - n:] = True
        g = grounding.for_policy().vector()
        return PolicyInputs(torch.from_numpy(visual)[None], torch.from_numpy(motion)[None],
                            torch.from_numpy(mask)[None], self.text, torch.tensor([PHASES.index(phase)]),
                            torch.from_numpy(g)[None])

    @torch.inference_mode()
    def decide(self, phase: str, grounding: Grounding) -> np.ndarray:
        """(horizon, 3) predicted body-frame increments from the newest observation's pose."""
        return self.model(self.inputs(phase, grounding))[0].double().numpy()
