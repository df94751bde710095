"""Check a plan from elsewhere (an LLM) against its instruction's words before it is used.

The check is the rules' own (:mod:`rivervln.language.completeness`): every landmark, colour, side or
turn direction, ordinal and count the text names is held by exactly one stage of the plan, in the text's
order (or is negated, or a side of the river itself), and every stage's target and attribute is one the
text says. The text's mentions come from the rule decomposer's own tagger, so the boat itself ("steer
the boat") is not a landmark and a bridge named only to locate its opening is covered by the plan's
``bridge_opening``. Its structure is held to what the text supports, as strictly as the rules:
- its phases are stages as the rules make them (a stage of a target is search, approach, then its end,
  all of that target and its attributes; one without a target is its end alone): so at most three phases
  per word of the text, plus the stop, even where the rules cannot read the text to compare (a 1,002-phase
  answer of 500 searches and approaches before one pass was taken for an unreadable text);
- where the rules read the text themselves, its stages are theirs (the same targets, attributes and
  terminal, in the same order): a plan that looks valid but differs from a reading the rules can
  make is the silently wrong plan the check exists to refuse.
Words the tagger cannot place are not checked (the rules may not read the text at all; the model may),
except those that may carry a stage's meaning (:func:`~rivervln.language.tagging.could_mean`: a symbol, an
emoji, a number it does not read, a lookalike of another script, "r̶e̶d̶"): the check cannot tell whether
a plan read them right ("the rеd bridge" with a Cyrillic "е": a plan for any bridge passed, one for the red
bridge failed), so a text holding one takes no plan from elsewhere.
"""

from __future__ import annotations

from rivervln.language.completeness import text_gaps
from rivervln.language.reading import reading_order
from rivervln.language.refusal import quoted_words
from rivervln.language.tagging import could_mean
from rivervln.tasks.plan import Phase, PhasePlan

LEAD_IN = (Phase.SEARCH, Phase.APPROACH)  # the phases that lead into a stage; the rest end one


def plan_disagreements(plan: PhasePlan, text: str) -> list[str]:
    """What the plan invents, drops or misplaces against ``text``; empty when they agree."""
    unverifiable = [w for c in reading_order(text) for w in c.unplaceable if could_mean(w)]
    if unverifiable:
        return [f"the text holds {quoted_words(unverifiable)}, which may carry a stage's meaning that no check can "
                "verify in a plan; write it in plain words"]
    unstaged = _unstaged(plan)
    problems = [unstaged] if unstaged else []
    problems += text_gaps(plan, text).problems()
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
