"""Restatements are the target just named, never a stage of their own (issue 36, after the fresh set's
first reading): an appositive ("the bridge, the yellow one"), an aside in brackets or dashes ("(there is
only one)", "-- it's the only black one --"), and a sighting whose bridge the next clause passes through
one of its openings. The completeness check refuses a plan that makes one mention two stages.

The probe sentences here were written for this issue, by class, not taken from any hand-written set."""

import pytest

from rivervln.language import UnreadableInstruction, decompose
from rivervln.language.completeness import check_complete, text_gaps
from rivervln.language.plan_check import plan_disagreements
from rivervln.language.reading import reading_order
from rivervln.tasks.plan import PhasePlan, steps_for_goal

P, B, O, G = "pass", "bridge", "bridge_opening", "light_gate"
STOP, SB, SN = ("stop", None, {}), "stop-before-target", "stop-near-target"


def goals(text):
    return [(s.phase, s.target, s.attributes) for s in decompose(text).phases if s.phase not in ("search", "approach")]


def plan(text, *stages):
    return PhasePlan(text, tuple(s for g in stages for s in steps_for_goal(*g)))


@pytest.mark.parametrize("text, expected", [  # a restatement adds to the stage of X, never a new stage
    ("Go under the bridge, the yellow one, and stop.", [(P, B, {"color": "yellow"}), STOP]),
    ("Head under the green bridge (it's the only green one) and stop.", [(P, B, {"color": "green"}), STOP]),
    ("Go under the yellow bridge (the yellow one), then stop.", [(P, B, {"color": "yellow"}), STOP]),
    ("Go under the second bridge — the second one — and stop.", [(P, B, {"ordinal": 2}), STOP]),
    ("Pass through the gate — the second one — then stop by the dock.", [(P, G, {"ordinal": 2}), (SN, "dock", {})]),
    ("Go under the bridge, that is the white one, then tie up at the jetty.",
     [(P, B, {"color": "white"}), (SN, "dock", {})]),
    ("Go under the red bridge (there is only one), then stop.", [(P, B, {"color": "red"}), STOP]),
    ("Go under the red bridge, the red one, and moor at the pier.", [(P, B, {"color": "red"}), (SN, "dock", {})]),
    ("Go past the buoy, the orange one (only one orange), then stop.", [(P, "buoy", {"color": "orange"}), STOP]),
    ("Take the left arch of the bridge — the blue one — and stop.", [(P, O, {"side": "left", "color": "blue"}), STOP]),
    ("Ignore the first bridge (the red one) and go under the second bridge, then stop.",
     [(P, B, {"ordinal": 2}), STOP]),  # the refused bridge's aside is the refused bridge's
])
def test_a_restatement_is_the_target_just_named(text, expected):
    assert goals(text) == expected


@pytest.mark.parametrize("text, expected", [  # "another", "the next one", another colour: a landmark of its own
    ("Pass the red gate, then the yellow one, then stop.",
     [(P, G, {"color": "red"}), (P, G, {"color": "yellow"}), STOP]),
    ("Go under the first bridge and then the second one, then stop.",
     [(P, B, {"ordinal": 1}), (P, B, {"ordinal": 2}), STOP]),
    ("Go through the green gate and then the green one after it, then stop.",
     [(P, G, {"color": "green"}), (P, G, {"color": "green"}), STOP]),
    ("Pass the gate and then the next one, then stop.", [(P, G, {}), (P, G, {}), STOP]),
    ("Go under the red bridge, then another red one, then stop.",
     [(P, B, {"color": "red"}), (P, B, {"color": "red"}), STOP]),
])
def test_a_one_that_points_past_the_target_is_another_stage(text, expected):
    assert goals(text) == expected


@pytest.mark.parametrize("text, expected", [  # a sighting, an aside or not, then an opening "on its SIDE": one stage
    ("When the red bridge comes into view — it's the only red one — go through the opening on its left side, "
     "then stop.", [(P, O, {"color": "red", "side": "left"}), STOP]),
    ("Until the blue bridge appears (there is only one blue), keep going, then take the arch on its right, and "
     "stop beside the tree.", [(P, O, {"color": "blue", "side": "right"}), (SN, "tree", {})]),
    ("Once the second bridge comes up, slip through the opening on its port side and stop.",
     [(P, O, {"ordinal": 2, "side": "left"}), STOP]),
    ("When the yellow bridge shows up — the yellow one — pass through the gap on its starboard side and halt.",
     [(P, O, {"color": "yellow", "side": "right"}), STOP]),
    ("As soon as the green bridge is in sight (only one green), steer through its middle arch and stop.",
     [(P, O, {"color": "green", "side": "middle"}), STOP]),
    ("Once you see the black bridge — the only black one around — go through the opening on its right-hand "
     "side, then moor at the dock.", [(P, O, {"color": "black", "side": "right"}), (SN, "dock", {})]),
])
def test_a_sighted_bridge_whose_opening_comes_next_is_one_stage(text, expected):
    assert goals(text) == expected


@pytest.mark.parametrize("text, expected", [  # readings that were refusals, each from its class
    ("Once the orange bridge comes up ahead of you, go under it and stop near the house.",  # "comes up"; "ahead of
     [(P, B, {"color": "orange"}), (SN, "house", {})]),  # you" is where the boat looks, not a stop before it
    ("When the red gate comes up, go through it, then stop.", [(P, G, {"color": "red"}), STOP]),
    ("Come up to the red dock and stop.", [(SN, "dock", {"color": "red"})]),
    ("A bridge with many arches is ahead; go under it using the left arch and stop.",  # no count, no opening
     [(P, O, {"side": "left"}), STOP]),
    ("There is a blue bridge with several spans; go under it, keeping to the middle span, then stop.",
     [(P, O, {"color": "blue", "side": "middle"}), STOP]),
    ("Pass the buoy close aboard and stop by the tree.", [(P, "buoy", {}), (SN, "tree", {})]),  # not "board"
    ("Pass the tower abeam, then stop.", [(P, "tower", {}), STOP]),
])
def test_sightings_vague_counts_and_nautical_words(text, expected):
    assert goals(text) == expected


APPOSITIVE = "Go under the bridge, the green one (only one green), then stop beside the dock."
SIGHTING = "When the white bridge comes into view — it's the only white one — take the arch on its left, then halt."
SIGHTED = (P, O, {"color": "white", "side": "left"})


@pytest.mark.parametrize("text, wrong, words", [  # one mention made into two stages: refused, naming it
    (APPOSITIVE, ((P, B, {"color": "green"}), (P, B, {"color": "green"}), (SN, "dock", {})), ["bridge", "green"]),
    (SIGHTING, ((P, B, {"color": "white"}), SIGHTED, STOP), ["white", "bridge"]),
    (SIGHTING, ((P, B, {"color": "white"}), (P, O, {"side": "left"}), STOP), ["bridge"]),
    ("Go under the red bridge, then go under the red one, then stop.",
     ((P, B, {"color": "red"}), (P, B, {"color": "red"}), STOP), ["bridge"]),
])
def test_one_mention_made_into_two_stages_is_refused(text, wrong, words):
    refused = plan(text, *wrong)
    assert any("would stand for two stages" in p for p in text_gaps(refused, text).problems())
    assert plan_disagreements(refused, text), "the LLM path's check is the same"
    with pytest.raises(UnreadableInstruction) as info:
        check_complete(refused, reading_order(text), text)
    assert info.value.words == words, str(info.value)


@pytest.mark.parametrize("text, right", [  # the right readings, and two stages the text names twice, pass
    (APPOSITIVE, ((P, B, {"color": "green"}), (SN, "dock", {}))),
    (SIGHTING, (SIGHTED, STOP)),
    ("Pass the gate, then pass the next gate, then stop.", ((P, G, {}), (P, G, {}), STOP)),
    ("Go through the green gate and then the green one after it, then stop.",
     ((P, G, {"color": "green"}), (P, G, {"color": "green"}), STOP)),
    ("Go under the red bridge, then through the left arch of the red bridge after it, then stop.",
     ((P, B, {"color": "red"}), (P, O, {"color": "red", "side": "left"}), STOP)),
])
def test_stages_the_text_names_apart_pass_the_check(text, right):
    assert not text_gaps(plan(text, *right), text)
