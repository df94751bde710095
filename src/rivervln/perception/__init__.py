"""Navigation: the online phase manager and target grounding (PGT-NAV's "P" and "G")."""

from rivervln.perception.grounding import Grounding, TargetGrounder
from rivervln.perception.phase_manager import PhaseManager, PhaseManagerConfig

__all__ = ["Grounding", "PhaseManager", "PhaseManagerConfig", "TargetGrounder"]
