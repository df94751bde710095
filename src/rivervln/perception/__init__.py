"""Perception, what the boat believes: the onboard perception (the online phase manager, PGT-NAV's "P",
target grounding, its "G", and the target's fix), the frozen backbone and its feature cache."""

from rivervln.perception.grounding import Grounding, TargetGrounder
from rivervln.perception.phase_manager import PhaseManager, PhaseManagerConfig

__all__ = ["Grounding", "PhaseManager", "PhaseManagerConfig", "TargetGrounder"]
