"""Planning: the safety planner that turns the policy's predicted waypoints into a free path."""

from rivervln.planning.safety_planner import PlannedPath, PlannerConfig, SafetyPlanner

__all__ = ["PlannedPath", "PlannerConfig", "SafetyPlanner"]
