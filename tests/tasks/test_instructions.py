import re

import numpy as np
import pytest

from rivervln.tasks import TASK_FAMILIES
from rivervln.tasks.instructions import make_instructions
from rivervln.tasks.lexicon import TEST_UNSEEN, TRAIN
from rivervln.tasks.plan import PhasePlan


@pytest.mark.parametrize("task", TASK_FAMILIES)
def test_four_instructions_share_one_plan_structure(routes, task):
    world, route, _ = routes[task]
    plans = make_instructions(world, route, 4, np.random.default_rng(0))
    assert len(plans) == 4 and len({p.instruction for p in plans}) == 4
    shapes = {tuple((s.phase, s.target) for s in p.phases) for p in plans}
    assert len(shapes) == 1, "the instructions of a route share its phase labels"
    for p in plans:
        assert PhasePlan.from_dict(p.to_dict()) == p
        assert p.instruction[0].isupper() and p.instruction.endswith(".")
    n_goal = sum(s.phase in ("pass", "maneuver") for s in plans[0].phases)
    assert n_goal == len(route.subgoals)


def test_references_are_unique_in_the_world(routes):
    for world, route, _ in routes.values():
        for plan in make_instructions(world, route, 4, np.random.default_rng(1)):
            for step in plan.phases:
                color = step.attributes.get("color")
                if color and step.target in ("bridge", "light_gate", "building", "house", "tower", "crane", "dock",
                                             "moored_boat", "buoy"):
                    assert len(world.objects_of(step.target, color=color)) == 1
                if color and step.target == "bridge_opening":
                    assert len(world.objects_of("bridge", color=color)) == 1


def test_plan_attributes_say_what_the_text_says(routes):
    world, route, _ = routes["left"]
    for plan in make_instructions(world, route, 4, np.random.default_rng(2)):
        goal = [s for s in plan.phases if s.phase == "pass"][0]
        assert goal.target == "bridge_opening" and goal.attributes["side"] == "left"
        text = plan.instruction.lower()
        assert any(w in text for w in TRAIN.side["left"])
        if "color" in goal.attributes:
            assert goal.attributes["color"] in text


def test_held_out_phrasing_is_disjoint(routes):
    world, route, _ = routes["right"]
    unseen = make_instructions(world, route, 3, np.random.default_rng(3), lexicon="test-unseen")
    train_templates = {re.sub(r"\\{[a-z_]+\\}", "", t) for t in TRAIN.pass_opening + TRAIN.pass_bridge}
    for plan in unseen:
        assert not any(t.strip(" ,") and t in plan.instruction.lower() for t in train_templates)
    assert set(TEST_UNSEEN.opening).isdisjoint(TRAIN.opening)
    assert set(TEST_UNSEEN.gate).isdisjoint(TRAIN.gate)
