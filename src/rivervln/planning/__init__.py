"""Planning: the safety planner that turns the policy's predicted waypoints into a free path, and the
receding-horizon executor around it."""

from rivervln.planning.executor import Execution, Executor
from rivervln.planning.safety_planner import PlannedPath, PlannerConfig, SafetyPlanner

__all__ = ["Execution", "Executor", "PlannedPath", "PlannerConfig", "SafetyPlanner"]
