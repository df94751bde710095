"""Check a plan from elsewhere (an LLM) against its instruction's words before it is used.

A plan may only name landmarks and colours the text names, and must name every landmark and colour
the text names. The text's mentions come from the rule decomposer's own tagger, so the boat itself
("steer the boat") is not a landmark and a bridge named only to locate its opening is covered by the
plan's ``bridge_opening``. Words the tagger cannot place are not checked (the rules may not read the
text at all; the model may).
"""

from __future__ import annotations

from rivervln.language.tagging import mentions
from rivervln.tasks.plan import PhasePlan

# a plan's target also covers the text's mention of these (an opening is named through its bridge)
COVERS = {"bridge_opening": {"bridge"}}


def plan_disagreements(plan: PhasePlan, text: str) -> list[str]:
    """What the plan invents or drops against ``text``; empty when they agree."""
    categories, colors = mentions(text)
    targets = {s.target for s in plan.phases if s.target is not None}
    covered = targets | {c for t in targets for c in COVERS.get(t, ())}
    plan_colors = {s.attributes["color"] for s in plan.phases if "color" in s.attributes}
    problems = []
    invented = sorted(targets - categories)
    if invented:
        problems.append(f"names landmark(s) {invented} that the text does not")
    dropped = sorted(categories - covered)
    if dropped:
        problems.append(f"drops landmark(s) {dropped} that the text names")
    if plan_colors - colors:
        problems.append(f"names colour(s) {sorted(plan_colors - colors)} that the text does not")
    if colors - plan_colors:
        problems.append(f"drops colour(s) {sorted(colors - plan_colors)} that the text names")
    return problems
