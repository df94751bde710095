"""The completeness check (language/completeness.py) and the reader fixes of issue 36: every word that
names part of a stage is in the plan, or the instruction is refused naming the words.

The probe sentences here were written for this issue, by class (a side said after its noun, a stage
opened by a clause the grammar does not know, an opening said after another stage), not taken from
any hand-written set."""

import time

import pytest

from rivervln.errors import RiverVLNError
from rivervln.language import UnreadableInstruction, decompose
from rivervln.language.completeness import check_complete, text_gaps
from rivervln.language.plan_check import plan_disagreements
from rivervln.language.reading import reading_order
from rivervln.tasks.plan import PhasePlan, steps_for_goal

P, B, O, G, M = "pass", "bridge", "bridge_opening", "light_gate", "maneuver"
STOP, SB, SN = ("stop", None, {}), "stop-before-target", "stop-near-target"


def goals(text):
    return [(s.phase, s.target, s.attributes) for s in decompose(text).phases if s.phase not in ("search", "approach")]


def plan(text, *stages):
    return PhasePlan(text, tuple(s for g in stages for s in steps_for_goal(*g)))


@pytest.mark.parametrize("text, expected", [  # a side said after its bridge is the opening's
    ("Go under the bridge on its left side, then halt.", [(P, O, {"side": "left"}), STOP]),
    ("Go under the bridge on the right-hand side and stop.", [(P, O, {"side": "right"}), STOP]),
    ("Go beneath the yellow bridge on its starboard side, then heave to.",
     [(P, O, {"color": "yellow", "side": "right"}), STOP]),
    ("Pass the second bridge on the left-hand side and moor at the jetty.",
     [(P, O, {"ordinal": 2, "side": "left"}), (SN, "dock", {})]),
    ("Pass under the bridge using the middle one and halt.", [(P, O, {"side": "middle"}), STOP]),
    ("Head under the green bridge, keeping to its right-hand arch, and stop short of the buoy.",
     [(P, O, {"color": "green", "side": "right"}), (SB, "buoy", {})]),
    ("Take the span on the port side of the red bridge and stop.", [(P, O, {"color": "red", "side": "left"}), STOP]),
    ("Go under the red bridge, on its left side. Then stop.", [(P, O, {"color": "red", "side": "left"}), STOP]),
    ("Cruise under the orange bridge — right-hand side — and wait by the crane.",
     [(P, O, {"color": "orange", "side": "right"}), (SN, "crane", {})]),
    ("Go under the first bridge, on the starboard side, then stop.", [(P, O, {"ordinal": 1, "side": "right"}), STOP]),
    ("Go under the bridge, on the left, and stop.", [(P, O, {"side": "left"}), STOP]),
    ("There's a bridge coming up; go under it on the port side and keep going till you reach the red dock, "
     "then tie up.", [(P, O, {"side": "left"}), (SN, "dock", {"color": "red"})]),
])
def test_a_side_said_after_its_bridge_is_the_openings(text, expected):
    assert goals(text) == expected


@pytest.mark.parametrize("text, expected", [  # "until / once / when X comes into view / appears / ...", then a stage
    ("Continue until the lighthouse comes into view, go past it, and then stop beside the red dock.",
     [(P, "lighthouse", {}), (SN, "dock", {"color": "red"})]),
    ("When the white lighthouse shows up, go past it and stop.", [(P, "lighthouse", {"color": "white"}), STOP]),
    ("Once the tower is in sight, go past it and stop near the buoy.", [(P, "tower", {}), (SN, "buoy", {})]),
    ("Carry on until the red buoy comes into view, go past it, then stop beside the dock.",
     [(P, "buoy", {"color": "red"}), (SN, "dock", {})]),
    ("When the red gate shows up, stop before it.", [(SB, G, {"color": "red"})]),
    ("Keep straight on until a gate comes into view — it's the red one — go through it and then stop.",
     [(P, G, {"color": "red"}), STOP]),
    ("Continue past the tower until the bridge comes into view, go under it, and stop.",
     [(P, "tower", {}), (P, B, {}), STOP]),
    ("Steam on till the lighthouse is in sight, then carry on past it and pull in at the pier.",
     [(P, "lighthouse", {}), (SN, "dock", {})]),
])
def test_a_stage_opened_by_a_sighting_clause_is_kept(text, expected):
    assert goals(text) == expected


@pytest.mark.parametrize("text, expected", [  # one opening stage after another stage: no split, no merge
    ("Go through the red gate, then pass under the bridge using the middle opening, and stop by the house.",
     [(P, G, {"color": "red"}), (P, O, {"side": "middle"}), (SN, "house", {})]),
    ("After passing the green gate pass under the bridge using the middle opening, and stop.",
     [(P, G, {"color": "green"}), (P, O, {"side": "middle"}), STOP]),
    ("Pass the tree, then go under the bridge via its starboard arch, then stop.",
     [(P, "tree", {}), (P, O, {"side": "right"}), STOP]),
    ("Having cleared the gate, pass under the bridge using its middle arch, then stop.",
     [(P, G, {}), (P, O, {"side": "middle"}), STOP]),
    ("Pass under the bridge using its middle opening after going through the orange gate, then halt.",
     [(P, G, {"color": "orange"}), (P, O, {"side": "middle"}), STOP]),
    ("go through the gate stop by the dock", [(P, G, {}), (SN, "dock", {})]),
    ("Go under the bridge, it's the second one, and then stop.", [(P, B, {"ordinal": 2}), STOP]),
    ("Ignore the first bridge and go under the second one, then stop.", [(P, B, {"ordinal": 2}), STOP]),
    ("Go under the bridge but not through its left arch; use the right one. Stop.", [(P, O, {"side": "right"}), STOP]),
])
def test_one_stage_after_another_is_neither_split_nor_merged(text, expected):
    assert goals(text) == expected


@pytest.mark.parametrize("text, words", [  # what the reader cannot place is refused, never dropped
    ("Turn left at the red house.", ["left"]),  # a turn at a house: no plan holds it
    ("Stop beside the tree near the red house.", ["house"]),  # a landmark that only locates another
    ("Keep going until the red buoy appears, then turn left.", ["red", "buoy"]),
    ("Go under the red bridge by the tower and stop.", ["tower"]),
    ("Continue past the red house and the white tree, then stop.", ["white", "tree"]),
    ("Pass the buoy on its left side and stop.", ["left side"]),  # a side no stage of a buoy holds
])
def test_the_rules_refuse_what_they_would_drop_naming_the_words(text, words):
    with pytest.raises(UnreadableInstruction) as info:
        decompose(text)
    assert info.value.words == words
    assert isinstance(info.value, ValueError) and isinstance(info.value, RiverVLNError)
    assert all(repr(w) in str(info.value) for w in words)


@pytest.mark.parametrize("text, expected", [  # what the reader recognises as no stage may stay unplaced
    ("Go left at the fork. Please don't go right. Then just stop.", [(M, None, {"direction": "left"}), STOP]),
    ("Hug the left bank, then stop beside the red buoy.", [(SN, "buoy", {"color": "red"})]),
    ("Pass under the blue bridge, staying in the middle of the channel, and stop beside the barrel.",
     [(P, B, {"color": "blue"}), (SN, "barrel", {})]),
    ("Pass under the red bridge's port opening, then stop beside the tree on the left bank.",
     [(P, O, {"color": "red", "side": "left"}), (SN, "tree", {})]),
    ("so basically, zip through the green gate and the yellow one after it, then park next to the blue buoy",
     [(P, G, {"color": "green"}), (P, G, {"color": "yellow"}), (SN, "buoy", {"color": "blue"})]),
])
def test_negations_and_sides_of_the_river_need_no_stage(text, expected):
    assert goals(text) == expected


TEXT = "Go through the green gate, then pass under the bridge on its left side, then stop beside the red dock."
GATE, OPENING, DOCK = (P, G, {"color": "green"}), (P, O, {"side": "left"}), (SN, "dock", {"color": "red"})


@pytest.mark.parametrize("stages, says, words", [
    ((GATE, (P, B, {}), DOCK), "drops side(s) or direction(s) ['left']", ["left side"]),  # the side after its noun
    ((OPENING, DOCK), "drops landmark(s) ['light_gate']", ["green", "gate"]),  # a stage that vanished
    ((GATE, GATE, OPENING, DOCK), "would stand for two stages", ["green", "gate"]),  # a stage split in two
    ((GATE, (P, O, {"side": "left", "color": "green"}), DOCK), "would stand for two stages", ["green"]),  # merged
    ((OPENING, GATE, DOCK), "out of the text's order", None),  # the text's order
    ((GATE, OPENING, (SN, "dock", {"color": "blue"})), "names colour(s) ['blue'] that the text does not", None),
    ((GATE, OPENING, (SN, "crane", {"color": "red"})), "names landmark(s) ['crane'] that the text does not", None),
    ((GATE, (P, O, {"side": "left", "ordinal": 2}), DOCK), "gives ordinal 2 that the text does not say", None),
])
def test_a_plan_that_misplaces_a_word_is_refused(stages, says, words):
    wrong = plan(TEXT, *stages)
    problems = text_gaps(wrong, TEXT).problems()
    assert any(says in p for p in problems), problems
    assert plan_disagreements(wrong, TEXT), "the LLM path's check is the same"
    with pytest.raises(UnreadableInstruction) as info:
        check_complete(wrong, reading_order(TEXT), TEXT)
    if words is not None:
        assert info.value.words == words, str(info.value)
    assert not text_gaps(plan(TEXT, GATE, OPENING, DOCK), TEXT), "the right plan accounts for every word"
    assert goals(TEXT) == [GATE, OPENING, DOCK]


@pytest.mark.parametrize("text", [
    "Take the left branch, then halt.",  # no landmark at all: the old check counted landmarks only
    "At the sign, turn left, then stop.",
    "Go under the bridge on its left side, then halt.",
    "Continue until the lighthouse comes into view, go past it, and then stop beside the red dock.",
])
def test_the_rules_own_plans_pass_the_llm_check(text):
    assert plan_disagreements(decompose(text), text) == []


def test_a_model_plan_that_drops_a_side_said_after_its_noun_is_refused():
    text = "Go under the bridge on its left side, then halt."
    problems = plan_disagreements(plan(text, (P, B, {}), STOP), text)
    assert any("drops side(s) or direction(s) ['left'] that the text names (as ['left side'])" in p
               for p in problems), problems


def test_a_huge_instruction_is_checked_within_bounds():
    text = ", then ".join(["pass under the red bridge"] * 250) + ", then stop."  # 500 mentions
    start = time.monotonic()
    with pytest.raises(UnreadableInstruction, match="not checked"):
        decompose(text)
    readable = ", then ".join(["pass under the red bridge"] * 150) + ", then stop."
    assert len(decompose(readable).phases) == 451
    wrong = plan(readable, *[(P, B, {"color": "red"})] * 75, STOP)
    assert plan_disagreements(wrong, readable)
    assert time.monotonic() - start < 5.0
