"""A plan never holds what the text negates or excludes: a negation, exclusion, correction or manoeuvre the
rules cannot hold is refused, naming its words, never read into the opposite (issue 34G)."""

import warnings

import pytest

from rivervln.language import UnreadableInstruction, decompose


def goals(text):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return [(s.phase, s.target, s.attributes) for s in decompose(text).phases
                if s.phase not in ("search", "approach")]


@pytest.mark.parametrize("text, words", [
    ("Pass under the bridge that isn't red, then stop.", ["not", "red"]),  # was the red bridge
    ("Pass under the bridge that is not red, then stop.", ["not", "red"]),
    ("Pass under the bridge that's not red, then stop.", ["not", "red"]),
    ("Pass under the bridge which isn't blue, then stop.", ["not", "blue"]),
    ("Pass under the bridge, the bridge isn't red, then stop.", ["not", "red"]),
    ("Pass the buoy that isn't green, then stop.", ["not", "green"]),
    ("Pass under the first bridge that isn't red, then stop.", ["not", "red"]),
    ("Pass under the bridge, but not the red one, then stop.", ["not the red one"]),  # was any bridge
    ("Pass under any bridge but the red one, then stop.", ["but", "the", "red", "one"]),
    ("Pass under the bridge except the red one, then stop.", ["except"]),
    ("Pass under the bridge other than the red one, then stop.", ["other than"]),
    ("Pass under the non-red bridge, then stop.", ["non"]),
    ("Stop at the bridge unless it is red.", ["unless"]),
    ("Skip the first bridge, pass under the second, then stop.", ["skip"]),  # was bridge 1
])
def test_an_excluded_colour_or_landmark_is_refused(text, words):
    with pytest.raises(UnreadableInstruction) as info:
        decompose(text)
    assert info.value.words == words
    assert "holds no 'not ...'" in str(info.value)


@pytest.mark.parametrize("text, words", [
    ("Turn left, no, right at the fork, then stop.", ["no, right"]),  # was left, then right
    ("Pass under the bridge without stopping.", ["without", "stopping"]),  # was a stop at the bridge
    ("Pass under the bridge, then turn around and stop.", ["turn around"]),  # the turn-around dropped
    ("Make a U-turn after the bridge, then stop.", ["u turn"]),
    ("Turn left at the fork, then turn around, then stop.", ["turn around"]),
    ("Go back to the dock and stop.", ["go back"]),
])
def test_a_correction_or_manoeuvre_no_stage_holds_is_refused(text, words):
    with pytest.raises(UnreadableInstruction) as info:
        decompose(text)
    assert info.value.words == words


RIGHT = [("maneuver", None, {"direction": "right"}), ("stop", None, {})]


@pytest.mark.parametrize("text, expected", [  # negations the reader already holds: read as before
    ("Don't turn left, go right at the fork, then stop.", RIGHT),
    ("Turn right, not left, at the fork, then stop.", RIGHT),
    ("Go right rather than left at the fork, then stop.", RIGHT),
    ("Take the right branch instead of the left one, then stop.", RIGHT),
    ("Never take the left branch, go right, then stop.", RIGHT),
    ("Do not pass under the red bridge; go under the blue bridge, then stop.",
     [("pass", "bridge", {"color": "blue"}), ("stop", None, {})]),
    ("Avoid the red bridge, pass under the blue bridge, then stop.",
     [("pass", "bridge", {"color": "blue"}), ("stop", None, {})]),
    ("Go through the green gate. Don't stop.", [("pass", "light_gate", {"color": "green"}), ("stop", None, {})]),
    ("Stop at the blue dock, not the red one.", [("stop-near-target", "dock", {"color": "blue"})]),
    ("Stop before the rock so we don't scrape it.", [("stop-before-target", "rock", {})]),
    ("Keep left at the split then pull over and stop, no rush",
     [("maneuver", None, {"direction": "left"}), ("stop", None, {})]),
])
def test_negations_the_reader_holds_still_read(text, expected):
    assert goals(text) == expected


def test_neither_nor_still_refused():
    with pytest.raises(UnreadableInstruction):
        decompose("Pass neither the red gate nor the blue gate, stop at the dock.")
