"""Check a plan from elsewhere (an LLM) against its instruction's words before it is used.

A plan may only name landmarks and colours the text names, and must name every landmark and colour
the text names. The text's mentions come from the rule decomposer's own tagger, so the boat itself
("steer the boat") is not a landmark and a bridge named only to locate its opening is covered by the
plan's ``bridge_opening``. Its structure is held to what the text supports, as strictly as the rules:
- every side, direction, ordinal and count it gives a stage is one the text says;
- its phases are stages as the rules make them (a stage of a target is search, approach, then its end,
  all of that target and its attributes; one without a target is its end alone), and it has no more
  stages (passes, maneuvers, stops) than the text names landmarks, plus one stop: so at most three
  phases per landmark, plus the stop, even where the rules cannot read the text to compare (a
  1,002-phase answer of 500 searches and approaches before one pass was taken for an unreadable text);
- where the rules read the text themselves, its stages are theirs (the same targets, attributes and
  terminal, in the same order): a plan that looks valid but differs from a reading the rules can
  make is the silently wrong plan the check exists to refuse.
Words the tagger cannot place are not checked (the rules may not read the text at all; the model may).
"""

from __future__ import annotations

from rivervln.language.tagging import mentions, split_clauses, tag
from rivervln.tasks.plan import Phase, PhasePlan

# a plan's target also covers the text's mention of these (an opening is named through its bridge)
COVERS = {"bridge_opening": {"bridge"}}
ATTRIBUTE_TOKENS = {"side": "side", "direction": "side", "ordinal": "ord", "count": "count"}  # key -> tag kind
LEAD_IN = (Phase.SEARCH, Phase.APPROACH)  # the phases that lead into a stage; the rest end one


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
    clauses = [tag(c) for c in split_clauses(text)]
    said = {kind: {v for c in clauses for v in c.values(kind)} for kind in set(ATTRIBUTE_TOKENS.values())}
    unsaid = sorted({f"{k} {v!r}" for s in plan.phases for k, v in s.attributes.items()
                     if k in ATTRIBUTE_TOKENS and str(v) not in said[ATTRIBUTE_TOKENS[k]]})
    if unsaid:
        problems.append(f"gives {', '.join(unsaid)} that the text does not say")
    unstaged = _unstaged(plan)
    if unstaged:
        problems.append(unstaged)
    stages = [s for s in plan.phases if s.phase not in LEAD_IN]
    named = sum(len(c.values("cat")) for c in clauses)
    if len(stages) > named + 1:
        problems.append(f"has {len(stages)} stages where the text names {named} landmark(s)")
    if not problems:
        problems += _against_the_rules(plan, text)
    return problems


def _unstaged(plan: PhasePlan) -> str | None:
    """Where the plan's phases are not stages as the rules make them (:func:`steps_for_goal`), which."""
    steps, i = plan.phases, 0
    while i < len(steps):
        step = steps[i]
        if step.target is None and step.phase not in LEAD_IN:
            i += 1  # a bare stop, a maneuver with no landmark: its end alone
            continue
        stage = steps[i:i + 3]
        if ([s.phase for s in stage[:2]] != list(LEAD_IN) or len(stage) < 3 or stage[2].phase in LEAD_IN
                or any((s.target, s.attributes) != (step.target, step.attributes) for s in stage)):
            return (f"phase {i} ({step.phase} of {step.target}) does not begin a stage: search, approach, then its "
                    "end, all of one target and its attributes")
        i += 3
    return None


def _against_the_rules(plan: PhasePlan, text: str) -> list[str]:
    """Where the rules read ``text``, how ``plan``'s stages differ from theirs (empty: they agree)."""
    from rivervln.language.rules import UnreadableInstruction, read_plan

    try:
        rules = read_plan(text)
    except UnreadableInstruction:
        return []
    ours = [(s.phase, s.target, dict(s.attributes)) for s in plan.phases]
    theirs = [(s.phase, s.target, dict(s.attributes)) for s in rules.phases]
    if ours == theirs:
        return []
    first = next((i for i, (a, b) in enumerate(zip(ours, theirs, strict=False)) if a != b), min(len(ours), len(theirs)))
    return [f"its {len(ours)} phases differ from the rules' reading of the text ({len(theirs)} phases) from phase "
            f"{first} on"]
