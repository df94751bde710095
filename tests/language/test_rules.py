import pytest

from rivervln.language import UnreadableInstruction, decompose


def goals(text):
    return [(s.phase, s.target, s.attributes) for s in decompose(text).phases if s.phase not in ("search", "approach")]


def test_design_example_exactly(design_example):
    assert decompose(design_example["instruction"]).to_dict() == design_example


@pytest.mark.parametrize("text, expected", [
    ("Go through the centre arch of the second bridge and halt.",
     [("pass", "bridge_opening", {"ordinal": 2, "side": "middle"}), ("stop", None, {})]),
    ("Take the rightmost span of the three-arched bridge, then pull up alongside the white jetty.",
     [("pass", "bridge_opening", {"count": 3, "side": "right"}), ("stop-near-target", "dock", {"color": "white"})]),
    ("After passing the green gate, keep to port at the signpost and wait beside the blue wharf.",
     [("pass", "light_gate", {"color": "green"}), ("maneuver", "direction_sign", {"direction": "left"}),
      ("stop-near-target", "dock", {"color": "blue"})]),
    ("Once you are through the starboard gap of the red bridge, stop before reaching the yellow light gate.",
     [("pass", "bridge_opening", {"color": "red", "side": "right"}), ("stop-before-target", "light_gate",
                                                                      {"color": "yellow"})]),
    ("Before reaching the orange bridge, stop.", [("stop-before-target", "bridge", {"color": "orange"})]),
    ("HEAD UNDER THE BRIDGE!!  Then turn left at the fork with the sign.  Come to a stop near the lighthouse.",
     [("pass", "bridge", {}), ("maneuver", "direction_sign", {"direction": "left"}),
      ("stop-near-target", "lighthouse", {})]),
    ("Please go under the second bridge through the left-hand opening, then stop next to the beacon.",
     [("pass", "bridge_opening", {"ordinal": 2, "side": "left"}), ("stop-near-target", "lighthouse", {})]),
    ("Continue until you see the red house, then stop beside it.", [("stop-near-target", "house", {"color": "red"})]),
    ("Follow the river, pass the blue light gate, and then stop by the red crane.",
     [("pass", "light_gate", {"color": "blue"}), ("stop-near-target", "crane", {"color": "red"})]),
    ("Turn right at the sign, then stop.",
     [("maneuver", "direction_sign", {"direction": "right"}), ("stop", None, {})]),
    ("Take the left branch, then halt.", [("maneuver", None, {"direction": "left"}), ("stop", None, {})]),
])
def test_reads_human_phrasing(text, expected):
    assert goals(text) == expected


@pytest.mark.parametrize("text, words", [
    ("Pass under the purple bridge.", ["purple"]),
    ("Fly over the bridge and land.", ["fly", "over", "land"]),
    ("Stop beside the submarine.", ["submarine"]),
])
def test_unreadable_names_the_words(text, words):
    with pytest.raises(UnreadableInstruction) as info:
        decompose(text)
    assert info.value.words == words
    for w in words:
        assert w in str(info.value)


def test_a_huge_unreadable_instruction_is_quoted_short():
    text = " ".join(f"zorblax{k}" for k in range(10_000))
    with pytest.raises(UnreadableInstruction) as info:
        decompose(text)
    message = str(info.value)
    assert len(info.value.words) == 10_000, "the exception still carries every word"
    assert len(message) < 1_000 and "10,000 words in all" in message and f"{len(text):,} characters" in message


def test_empty_and_impossible_order():
    with pytest.raises(UnreadableInstruction, match="empty"):
        decompose("   ")
    with pytest.raises(UnreadableInstruction, match="order"):
        decompose("Stop, then pass under the red bridge.")


def test_dataset_grammar_is_read_exactly(routes_for_language):
    for plan in routes_for_language:
        assert decompose(plan.instruction).to_dict() == plan.to_dict(), plan.instruction
