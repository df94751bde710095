"""Planning: the safety planner that turns the policy's predicted waypoints into a free path, and the
receding-horizon executor around it, and the shield that simulates each decision's motion before it runs."""

from rivervln.planning.executor import Execution, Executor
from rivervln.planning.safety_planner import PlannedPath, PlannerConfig, SafetyPlanner
from rivervln.planning.shield import Guarded, Shield, ShieldConfig

__all__ = ["Execution", "Executor", "Guarded", "PlannedPath", "PlannerConfig", "SafetyPlanner", "Shield",
           "ShieldConfig"]
