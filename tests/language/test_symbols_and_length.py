"""A symbol, emoji or number the rules cannot read is refused, never dropped; an instruction's length is
bounded before anything tokenises it (issue 34C, item 2)."""

import time
import warnings

import pytest

from rivervln.language import UnreadableInstruction, decompose
from rivervln.language.llm import LLMConfig, LLMDecomposer
from rivervln.language.refusal import MAX_INSTRUCTION_CHARS, QUOTE_CHARS


def goals(text):
    return [(s.phase, s.target, s.attributes) for s in decompose(text).phases if s.phase not in ("search", "approach")]


@pytest.mark.parametrize("text, words", [
    ("Pass under the 🌉, then stop.", ["🌉"]),  # was [stop]: the bridge's stage dropped
    ("Pass the ⛵ then stop.", ["⛵"]),
    ("Go under the bridge 👍 then stop.", ["👍"]),
    ("Pass the red buoy ★ then stop.", ["★"]),
    ("Go under the ❤️ bridge, then stop.", ["❤"]),
    ("Turn → at the fork, then stop.", ["→"]),  # an arrow: a side or "then"?
    ("Pass the bridge -> turn left -> stop.", [">", ">"]),
    ("Go under the bridge \U0001FAE8 then stop.", ["\U0001FAE8"]),  # an emoji newer than this Python's Unicode
    ("Go under the \ue000 bridge, then stop.", ["\ue000"]),  # private use
    ("Go under the bridge \ud83c then stop.", ["\ud83c"]),  # half a surrogate pair
    ("Stop at the dock 🇬🇧.", ["🇬", "🇧"]),
    ("Stop before the € sign.", ["€"]),
    ("Stop beside the dock ~ the red one.", ["~"]),
    ("Pass the bridge ½ then stop.", ["⁄", "2"]),  # was the first bridge: NFKC's "1⁄2"
])
def test_symbols_and_emoji_are_refused_not_dropped(text, words):
    with pytest.raises(UnreadableInstruction) as info:
        decompose(text)
    assert info.value.words == words
    assert "symbol, emoji or number" in str(info.value)


@pytest.mark.parametrize("text, words", [
    ("Pass the 5th bridge, then stop.", ["5th"]),  # was the bridge with no ordinal
    ("Go under bridge 5, then stop.", ["5"]),
    ("Go under bridge #5, then stop.", ["#", "5"]),
    ("Go through the gate #2, then stop.", ["#", "2"]),
    ("Stop 20 metres before the dock.", ["20"]),  # a distance the plan cannot hold
    ("Pass 2 bridges, then stop.", ["2"]),
    ("Pass the bridge, then stop at dock 3.", ["3"]),
    ("Go under the bridge 3x then stop.", ["3x"]),
    ("Go under bridge iii, then stop.", ["iii"]),
    ("Go under the 2nd, then stop.", ["2nd"]),  # an ordinal of no landmark
    ("Go under the bridge at 50% speed, then stop.", ["50", "%"]),
])
def test_digits_where_a_word_is_expected_are_refused(text, words):
    with pytest.raises(UnreadableInstruction) as info:
        decompose(text)
    assert info.value.words == words


@pytest.mark.parametrize("text, expected", [  # what the rules read stays read
    ("Go under bridge #3, then halt.", [("pass", "bridge", {"ordinal": 3}), ("stop", None, {})]),
    ("Take the left arch of bridge number 2 and stop.",
     [("pass", "bridge_opening", {"ordinal": 2, "side": "left"}), ("stop", None, {})]),
    ("Go under the bridge with 2 arches and stop.", [("pass", "bridge", {"count": 2}), ("stop", None, {})]),
    ("Pass under the 1st bridge, then stop.", [("pass", "bridge", {"ordinal": 1}), ("stop", None, {})]),
    ("Go under the bridge & stop.", [("pass", "bridge", {}), ("stop", None, {})]),  # was a stop at the bridge
    ("Go under the bridge + stop.", [("pass", "bridge", {}), ("stop", None, {})]),
    ("Stop @ the red dock.", [("stop-near-target", "dock", {"color": "red"})]),
    ("Pass the bridge | stop.", [("pass", "bridge", {}), ("stop", None, {})]),  # a clause break
    ("Don`t go right. Go left, then stop.", [("maneuver", None, {"direction": "left"}), ("stop", None, {})]),
    ("Don´t go right. Go left, then stop.", [("maneuver", None, {"direction": "left"}), ("stop", None, {})]),
    ("Go under the “red” bridge… then stop…", [("pass", "bridge", {"color": "red"}), ("stop", None, {})]),
    ("Stop at the dock :)", [("stop-near-target", "dock", {})]),
    ("Go under the bridge\u200b, then\x00 stop.", [("pass", "bridge", {}), ("stop", None, {})]),
])
def test_what_the_rules_read_is_read(text, expected):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert goals(text) == expected


def test_an_instruction_past_the_limit_is_refused_before_it_is_tokenised():
    assert MAX_INSTRUCTION_CHARS >= 5_000, "well above any real instruction (the longest hand-written: 315)"
    start = time.monotonic()
    for text in ("Pass under the bridge, then stop. " * (2 << 20), "x" * (64 << 20)):  # 64 MiB took 4 min, 5 GB
        with pytest.raises(UnreadableInstruction, match="longer than the 10,000 characters") as info:
            decompose(text)
        assert len(str(info.value)) < 2 * QUOTE_CHARS + 200 and info.value.words == []
    assert time.monotonic() - start < 5.0
    at_limit = ("Pass under the red bridge, then " * 400)[:MAX_INSTRUCTION_CHARS - 12] + ", then stop."
    assert len(at_limit) == MAX_INSTRUCTION_CHARS
    with pytest.raises(UnreadableInstruction) as info:
        decompose(at_limit)
    assert "longer than" not in str(info.value), "at the limit it is read (and refused for its own reasons)"


@pytest.mark.parametrize("bad", [5, None, ["stop"], b"stop"])
def test_an_instruction_that_is_no_text_is_refused(bad):
    with pytest.raises(UnreadableInstruction, match="must be text"):
        decompose(bad)


def test_the_llm_path_and_the_encoder_take_no_instruction_past_the_limit():
    d = LLMDecomposer(LLMConfig(base_url="http://127.0.0.1:9/v1", timeout_s=0.5, retries=0))
    with pytest.raises(UnreadableInstruction, match="longer than"):
        d.decompose("stop " * MAX_INSTRUCTION_CHARS)
    assert d.calls == 0, "nothing sent"
    from rivervln.language.text_encoder import WordPiece, model_dir

    vocab = model_dir() / "vocab.txt"
    if not vocab.is_file():
        pytest.skip("MiniLM weights not installed")
    with pytest.raises(UnreadableInstruction, match="longer than"):
        WordPiece(vocab).encode("stop " * MAX_INSTRUCTION_CHARS)
