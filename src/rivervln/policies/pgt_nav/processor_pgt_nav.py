"""PGT-NAV's processor: the online phase manager's phase (with the metres since it began, the phase
age) and G_t in the policy's form (the target's last sighting kept with ``grounding_memory``, its
triangulated fix appended with ``target_fix``)."""

from __future__ import annotations

import numpy as np

from rivervln.perception.target_fix import policy_grounding
from rivervln.policies.processor import PolicyProcessor
from rivervln.policies.registry import register_processor


@register_processor("pgt-nav")
class PGTNavProcessor(PolicyProcessor):
    def phase(self, perception) -> tuple[str, float]:
        return perception.manager.phase, perception.manager.distance

    def grounding(self, perception) -> np.ndarray:
        m = perception.manager
        fix = m.fix if self.cfg.target_fix else None
        return policy_grounding(m.grounding, fix, self.cfg.grounding_memory, self.cfg.target_fix)
