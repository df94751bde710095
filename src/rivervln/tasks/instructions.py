"""Natural-language instructions for a route, each with its ground-truth phase plan.

Each stage of a route becomes a clause; a targeted stage gives search → approach → (pass | maneuver |
stop-before-target | stop-near-target) in the plan, a bare stop gives ``stop``. The attributes in the
plan are exactly the ones the clause says (colour, side, ordinal, count, direction; the stop phase's
name already says before / near, so no ``relation``, as in the contract's example (docs/architecture.md)), and
every reference is unique in the world (colours are unique per category, ordinals and counts are
counted along the route), so an instruction determines its route. All instructions of a route share
one plan structure (phases and targets), so they share the frames' phase labels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rivervln.tasks.features import features_on
from rivervln.tasks.lexicon import LEXICONS, Lexicon
from rivervln.tasks.plan import Phase, PhasePlan, PlanStep, steps_for_goal
from rivervln.tasks.route import Route
from rivervln.tasks.splits import TRAIN
from rivervln.world import World


@dataclass(frozen=True)
class Stage:
    """One stage's clause(s) and plan steps, and the noun phrase that names its target."""

    clause: str
    steps: list[PlanStep]
    what: str | None = None  # the target's noun phrase (for "after passing ...")


def _pick(rng: np.random.Generator, options):
    return options[int(rng.integers(len(options)))]


def _bridge_ref(world: World, route: Route, goal, lex: Lexicon, rng) -> tuple[str, dict]:
    """A unique reference to a route's bridge: by colour, by order along the route, or by opening count."""
    a = goal.attributes
    bridges = [f for f in features_on(world, route.leaf) if f.kind == "bridge" and f.s > route.start_s]
    order = [f.obj.id for f in bridges]
    counts = [f.obj.attributes["count"] for f in bridges]
    options = ["color"]
    if a["bridge_id"] in order and order.index(a["bridge_id"]) < len(lex.ordinals):
        options.append("ordinal")
    if a["count"] >= 2 and counts.count(a["count"]) == 1:
        options.append("count")
    kind = _pick(rng, options)
    noun = _pick(rng, lex.category["bridge"])
    if kind == "color":
        return f"the {a['color']} {noun}", {"color": a["color"]}
    if kind == "ordinal":
        n = order.index(a["bridge_id"]) + 1
        return f"the {lex.ordinals[n - 1]} {noun}", {"ordinal": n}
    n = a["count"]
    style = _pick(rng, (f"{lex.counts[n]}-arched {noun}", f"{noun} with {lex.counts[n]} openings",
                        f"{lex.counts[n]}-opening {noun}"))
    return f"the {style}", {"count": n}


def _target_ref(world: World, object_id: int, lex: Lexicon, rng) -> tuple[str, str, dict]:
    obj = world.object(object_id)
    noun = _pick(rng, lex.category.get(obj.category, (obj.category.replace("_", " "),)))
    color = obj.attributes.get("color")
    if color and obj.category != "lighthouse":
        return f"the {color} {noun}", obj.category, {"color": color}
    return f"the {noun}", obj.category, {}


def stage_clauses(world: World, route: Route, lex: Lexicon, rng: np.random.Generator) -> list[Stage]:
    stages = []
    for g in route.subgoals:
        if g.kind == "pass_opening":
            bridge, battrs = _bridge_ref(world, route, g, lex, rng)
            side = g.attributes["side"]
            words = dict(side=_pick(rng, lex.side[side]), opening=_pick(rng, lex.opening), bridge=bridge)
            attrs = {"side": side} | battrs
            stages.append(Stage(_pick(rng, lex.pass_opening).format(**words),
                                steps_for_goal(Phase.PASS, "bridge_opening", attrs),
                                f"the {words['side']} {words['opening']} of {bridge}"))
        elif g.kind == "pass_bridge":
            bridge, battrs = _bridge_ref(world, route, g, lex, rng)
            stages.append(Stage(_pick(rng, lex.pass_bridge).format(bridge=bridge),
                                steps_for_goal(Phase.PASS, "bridge", battrs), bridge))
        elif g.kind == "pass_gate":
            color = g.attributes["color"]
            gate = f"the {color} {_pick(rng, lex.gate)}"
            stages.append(Stage(_pick(rng, lex.pass_gate).format(gate=gate),
                                steps_for_goal(Phase.PASS, "light_gate", {"color": color}), gate))
        elif g.kind == "turn":
            d = g.attributes["direction"]
            branch = _pick(rng, lex.direction[d][1:])
            text = _pick(rng, lex.turn).format(sign=_pick(rng, lex.sign), dir=d, dir_branch=branch)
            target = "direction_sign" if g.target_id is not None else None
            stages.append(Stage(text, steps_for_goal(Phase.MANEUVER, target, {"direction": d})))
    t = route.terminal
    if t.kind == Phase.STOP:
        stages.append(Stage(_pick(rng, lex.stop), [PlanStep(Phase.STOP, None, {})]))
    elif t.kind == Phase.STOP_BEFORE:
        ref, category, attrs = _target_ref(world, t.target_id, lex, rng)
        stages.append(Stage(_pick(rng, lex.stop_before).format(target=ref),
                            steps_for_goal(Phase.STOP_BEFORE, category, attrs)))
    else:
        ref, category, attrs = _target_ref(world, t.target_id, lex, rng)
        template = _pick(rng, lex.stop_near + lex.until_near)
        stages.append(Stage(template.format(target=ref), steps_for_goal(Phase.STOP_NEAR, category, attrs)))
    return stages


def compose(stages: list[Stage], lex: Lexicon, rng: np.random.Generator) -> str:
    """Join stage clauses into one or more sentences, sometimes as 'After passing X, ...'."""
    parts: list[str] = []
    i = 0
    while i < len(stages):
        st = stages[i]
        if st.what and i + 1 < len(stages) and rng.random() < 0.3:
            clause = f"{_pick(rng, lex.after_pass).format(what=st.what)}, {stages[i + 1].clause}"
            i += 2
        else:
            clause = st.clause
            i += 1
        parts.append(clause)
    text = parts[0]
    for p in parts[1:]:
        text += _pick(rng, lex.connectives) + p
    return _sentence_case(text)


def _sentence_case(text: str) -> str:
    sentences = [part.strip() for part in text.split(". ")]
    text = ". ".join(p[:1].upper() + p[1:] for p in sentences if p)
    return text if text.endswith(".") else text + "."


def make_instructions(world: World, route: Route, n: int, rng: np.random.Generator,
                      lexicon: str = TRAIN) -> list[PhasePlan]:
    """``n`` distinct instructions (where the grammar allows) with their phase plans."""
    lex = LEXICONS[lexicon]
    plans: list[PhasePlan] = []
    seen: set[str] = set()
    for _ in range(n * 12):
        stages = stage_clauses(world, route, lex, rng)
        text = compose(stages, lex, rng)
        if text in seen:
            continue
        seen.add(text)
        plans.append(PhasePlan(text, tuple(step for st in stages for step in st.steps)))
        if len(plans) == n:
            break
    for plan in plans:
        plan.validate()
    return plans
