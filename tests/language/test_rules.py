import pytest

from rivervln.language import IgnoredWords, UnreadableInstruction, decompose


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
    ("Fly over the bridge and land.", ["fly", "land"]),
    ("Stop beside the submarine.", ["submarine"]),
])
def test_unreadable_names_the_words(text, words):
    with pytest.raises(UnreadableInstruction) as info:
        decompose(text)
    assert info.value.words == words
    for w in words:
        assert w in str(info.value)


def test_a_huge_unreadable_instruction_is_quoted_short():
    text = " ".join(f"zorblax{k}" for k in range(900))  # within the length limit (refusal.MAX_INSTRUCTION_CHARS)
    with pytest.raises(UnreadableInstruction) as info:
        decompose(text)
    message = str(info.value)
    assert len(info.value.words) == 900, "the exception still carries every word"
    assert len(message) < 1_000 and "900 words in all" in message and f"{len(text):,} characters" in message


def test_empty_and_impossible_order():
    with pytest.raises(UnreadableInstruction, match="empty"):
        decompose("   ")
    with pytest.raises(UnreadableInstruction, match="order"):
        decompose("Stop, then pass under the red bridge.")


def test_dataset_grammar_is_read_exactly(routes_for_language):
    for plan in routes_for_language:
        assert decompose(plan.instruction).to_dict() == plan.to_dict(), plan.instruction


@pytest.mark.parametrize("text, expected", [
    # the boat itself is no landmark; a coloured or moored boat is
    ("Steer the boat through the port arch of the blue bridge and bring the vessel to a halt beside the red boat.",
     [("pass", "bridge_opening", {"color": "blue", "side": "left"}), ("stop-near-target", "moored_boat",
                                                                      {"color": "red"})]),
    # "go past X" is a pass stage of X, whatever X is
    ("Continue past the white lighthouse, go past the green gate and halt.",
     [("pass", "lighthouse", {"color": "white"}), ("pass", "light_gate", {"color": "green"}), ("stop", None, {})]),
    # a sign described by a participle, the turn said in the next sentence
    ("A fork is coming up. There's a sign at it pointing right. Go that way. Stop.",
     [("maneuver", "direction_sign", {"direction": "right"}), ("stop", None, {})]),
    # the sign named after the turn it shows
    ("Take the left fork (there's an arrow sign showing left) and tie up next to the yellow quay.",
     [("maneuver", "direction_sign", {"direction": "left"}), ("stop-near-target", "dock", {"color": "yellow"})]),
    # the order the boat does it, not the order it is said
    ("Before you turn left at the fork, go under the orange bridge.",
     [("pass", "bridge", {"color": "orange"}), ("maneuver", None, {"direction": "left"}), ("stop", None, {})]),
    ("Left fork after the blue gate. Heave to short of the white bridge.",
     [("pass", "light_gate", {"color": "blue"}), ("maneuver", None, {"direction": "left"}),
      ("stop-before-target", "bridge", {"color": "white"})]),
    # a bridge named first, its opening in a later sentence; "right" as intensifier and river-edge words
    ("The bridge ahead has three spans. Take the right one. Then stop right beside the lamp post on the bank.",
     [("pass", "bridge_opening", {"count": 3, "side": "right"}), ("stop-near-target", "lamp_post", {})]),
    ("Fork: right. Stop.", [("maneuver", None, {"direction": "right"}), ("stop", None, {})]),
])
def test_reads_varied_english(text, expected):
    assert goals(text) == expected


def test_words_with_no_navigation_meaning_are_ignored_and_listed():
    with pytest.warns(IgnoredWords) as record:
        plan = decompose("Pilot our craft beneath the yellow bridge, cheers, then halt.")
    assert [(s.phase, s.target) for s in plan.phases][-2:] == [("pass", "bridge"), ("stop", None)]
    assert record[0].message.words == ["pilot", "cheers"]


@pytest.mark.parametrize("text, words", [
    ("Turn left at the fork and moor next to the windmill.", ["windmill"]),  # no such landmark
    ("Go under the pink bridge, then stop.", ["pink"]),  # no such colour
    ("Climb onto the red jetty.", ["climb"]),  # no boat does that
])
def test_refuses_only_what_cannot_be_placed(text, words):
    with pytest.raises(UnreadableInstruction) as info:
        decompose(text)
    assert info.value.words == words


@pytest.mark.parametrize("text, expected", [
    ("go under the brige w 2 arches and stop b4 the lighthouse",  # typing slips and texting shorthand
     [("pass", "bridge", {"count": 2}), ("stop-before-target", "lighthouse", {})]),
    ("Go left at the fork. Please don't go right. Then just stop.",  # a negated stage is none
     [("maneuver", None, {"direction": "left"}), ("stop", None, {})]),
    ("Stop before the rock so we don't scrape it.", [("stop-before-target", "rock", {})]),
    ("Stop beside the red dock. But first, go through the blue light gate.",  # said last, done first
     [("pass", "light_gate", {"color": "blue"}), ("stop-near-target", "dock", {"color": "red"})]),
    ("There's a light gate first, blue in colour. Go through it. After the gate comes the four-arched bridge; "
     "use its central arch. Then halt.",
     [("pass", "light_gate", {"color": "blue"}), ("pass", "bridge_opening", {"count": 4, "side": "middle"}),
      ("stop", None, {})]),
])
def test_reads_slips_negations_and_narrative_order(text, expected):
    assert goals(text) == expected


def test_pathological_text_gets_an_answer_and_long_words_are_not_spell_checked():
    from rivervln.language.tagging import corrected

    assert corrected("x" * 50_000) == "x" * 50_000, "only words of 4-20 letters are candidates for a slip"
    assert corrected("brdige") == "bridge"
    for text in ("a" * 200_000, "Stop beside the " + "x" * 50_000 + ".", "🚤 " * 5_000, "\x00\x01 halt"):
        try:
            decompose(text)
        except UnreadableInstruction as exc:
            assert len(str(exc)) < 1_000


@pytest.mark.parametrize("text, expected", [  # found by an independent probe of the decomposer
    ("Go through the gate before stopping at the dock.",
     [("pass", "light_gate", {}), ("stop-near-target", "dock", {})]),
    ("Before stopping at the dock, go through the gate.",
     [("pass", "light_gate", {}), ("stop-near-target", "dock", {})]),
    ("Stop beside the tree, but before that go under the bridge.",
     [("pass", "bridge", {}), ("stop-near-target", "tree", {})]),
    ("Do not stop before the bridge; go under it and stop at the dock.",
     [("pass", "bridge", {}), ("stop-near-target", "dock", {})]),
    ("Don't stop until you reach the dock.", [("stop-near-target", "dock", {})]),
    ("Pass the red buoy, then stop beside the crane.",
     [("pass", "buoy", {"color": "red"}), ("stop-near-target", "crane", {})]),
    ("Go under the bridge — the red one — then stop.", [("pass", "bridge", {"color": "red"}), ("stop", None, {})]),
    ("Go under the “red” bridge… then stop…", [("pass", "bridge", {"color": "red"}), ("stop", None, {})]),
    ("Stop before the tree that hangs over the water.", [("stop-before-target", "tree", {})]),
    ("Take the left arch of bridge number 2 and stop.",
     [("pass", "bridge_opening", {"ordinal": 2, "side": "left"}), ("stop", None, {})]),
    ("Go under bridge #3, then halt.", [("pass", "bridge", {"ordinal": 3}), ("stop", None, {})]),
])
def test_reads_what_a_probe_found(text, expected):
    assert goals(text) == expected
