"""A user-style agent for the closed-loop tests."""

import numpy as np

from rivervln.closed_loop import AgentReport, ExpertAgent, Observation
from rivervln.perception.phase_manager import PhaseManager, PhaseManagerConfig


class PerceivingExpert(ExpertAgent):
    """The expert's intent plus an online phase manager on the detections, as a user's agent would
    combine them: drives like the expert, reports the manager's phase and grounding."""

    def reset(self, instruction, plan):
        super().reset(instruction, plan)
        self.manager, self.last, self.seen = PhaseManager(plan, PhaseManagerConfig.per_metre()), None, 0

    def observe(self, obs: Observation):
        assert obs.rgb.shape == (288, 512, 3) and obs.rgb.dtype == np.uint8
        super().observe(obs)
        step = 0.0 if self.last is None else float(np.hypot(*(obs.pose[:2] - self.last[:2])))
        self.manager.update(obs.detections, step, float(obs.pose[2]))
        self.last, self.seen = np.asarray(obs.pose), self.seen + 1

    def report(self):
        g = self.manager.grounding
        return AgentReport(self.manager.phase, self.manager.index, g.detection if g.visible else None)
