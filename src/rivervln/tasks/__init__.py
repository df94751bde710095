"""Tasks: the six task families, routes and terminal conditions, phase plans, the expert, the phase oracle."""

from rivervln.tasks.expert import ExpertRun, RouteRejected, drive_expert, expert_path
from rivervln.tasks.plan import PHASES, PhasePlan, PlanFormatError, PlanStep
from rivervln.tasks.route import TASK_FAMILIES, Route, RouteGeometry, SubGoal, Terminal, route_path
from rivervln.tasks.sampling import sample_route

__all__ = ["PHASES", "TASK_FAMILIES", "ExpertRun", "PhasePlan", "PlanFormatError", "PlanStep", "Route",
           "RouteGeometry", "RouteRejected", "SubGoal", "Terminal", "drive_expert", "expert_path", "route_path",
           "sample_route"]
