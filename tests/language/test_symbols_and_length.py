"""A symbol, emoji or number the rules cannot read is refused, never dropped; so is a word that is not plain
letters a-z (a lookalike of another script, a mark, a control character: issue 34F, item 1); an
instruction's length is bounded before anything tokenises it (issue 34C, item 2)."""

import time
import warnings

import pytest

from rivervln.language import IgnoredWords, UnreadableInstruction, decompose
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
    ("Go under the bridge\u200b, then\u200b stop.", [("pass", "bridge", {}), ("stop", None, {})]),  # not in a word
])
def test_what_the_rules_read_is_read(text, expected):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert goals(text) == expected


RED = [("pass", "bridge", {"color": "red"}), ("stop", None, {})]


@pytest.mark.parametrize("text, words, said", [
    ("Pass under the r\u0435d bridge, then stop.", ["r\u0435d"], "CYRILLIC SMALL LETTER IE (U+0435) among the letters"),
    ("Pass under the red bridge, then stop bef\u043ere the dock.", ["bef\u043ere"], "CYRILLIC SMALL LETTER O"),
    ("Pass the yell\u03bfw gate, then stop.", ["yell\u03bfw"], "GREEK SMALL LETTER OMICRON"),
    ("Go under the br\u0131dge, then turn left.", ["br\u0131dge"], "LATIN SMALL LETTER DOTLESS I"),
    ("Pass under the \u0280\u1d07\u1d05 bridge, then stop.", ["\u0280\u1d07\u1d05"], "LATIN LETTER SMALL CAPITAL R"),
    ("Pass under the \u043a\u0440\u0430\u0441\u043d\u044b\u0439 bridge, then stop.",
     ["\u043a\u0440\u0430\u0441\u043d\u044b\u0439"], "no letter a-z"),  # Russian for "red"
    ("Pass under the r\u0336e\u0336d\u0336 bridge, then stop.", ["r\u0336e\u0336d\u0336"],
     "COMBINING LONG STROKE OVERLAY"),
    ("Pass under the r\u0332e\u0332d\u0332 bridge, then stop.", ["r\u0332e\u0332d\u0332"], "COMBINING LOW LINE"),
    ("Pass under the red bridge, then turn l\u0338eft.", ["l\u0338eft"], "no accent of a letter"),
    ("Pass under the re\u200bd bridge, then stop.", ["re\u200bd"], "ZERO WIDTH SPACE (U+200B) between its letters"),
    ("Pass under the red bri\u00addge, then stop.", ["bri\u00addge"], "SOFT HYPHEN"),
    ("Pass under the red\u0000 bridge, then stop.", ["\x00"], "control character U+0000"),  # was exact, NUL dropped
    ("Pass under the red bridge\x1b[2J, then stop.", ["\x1b", "2j"], "control character U+001B"),
    ("Pass under the red\x7f bridge, then stop.", ["\x7f"], "U+007F"),
    ("Pass under the bridge \u202e,tfel nrut\u202c then stop.", ["\u202e", "\u202c"],  # shows as "turn left,"
     "RIGHT-TO-LEFT OVERRIDE (U+202E), which makes the text shown differ"),
])
def test_a_word_that_is_not_plain_letters_is_refused_not_ignored(text, words, said):
    """Each was ignored with a warning (or its character dropped), so "the rеd bridge" was any bridge."""
    with pytest.raises(UnreadableInstruction) as info:
        decompose(text)
    assert info.value.words == words
    assert said in str(info.value) and "retype it in plain letters" in str(info.value)


def test_an_accent_is_stripped_and_a_plain_unknown_word_still_ignored():
    """An accent on a letter a-z is read as the letter ("rèd" was ignored: any bridge); a plain word the
    vocabulary lacks is ignored with the warning, as before, and so is an accented one ("plaît")."""
    for text in ("Pass under the r\u00e8d bridge, then stop.", "Pass under the re\u0301d bridge, then stop.",
                 "Pass under the R\u00c9D bridge, then stop."):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            assert goals(text) == RED, text
    with pytest.warns(IgnoredWords) as caught:
        assert goals("Pass under the red bridge, then stop, s'il vous pla\u00eet.") == RED
    assert [w.message.words for w in caught] == [["s'il", "vous", "plait"]]
    for text in ("Pass under the \u2764\ufe0f bridge, then stop.", "Pass under the \u2764 bridge, then stop."):
        with pytest.raises(UnreadableInstruction) as info:  # a variation selector is no word of its own
            decompose(text)
        assert info.value.words == ["\u2764"]


def test_a_control_character_is_refused_where_whitespace_and_invisible_breaks_still_separate():
    """The line between the two: a control character Python does not count as whitespace is refused (it was
    dropped: "red\\x00 bridge" read as the red bridge), tab, newline, U+000B-U+000D, U+001C-U+001F and U+0085
    are spaces, and a format character beside a space or punctuation (a BOM, a zero-width space after a
    word) still separates words."""
    for ch in ("\x00", "\x08", "\x0e", "\x1b", "\x7f", "\x80", "\x9b"):
        with pytest.raises(UnreadableInstruction) as info:
            decompose(f"Pass under the red{ch} bridge, then stop.")
        assert info.value.words == [ch]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for text in ("\ufeffPass under the red\tbridge,\nthen stop.\r\n",
                     "Pass under the red\x0bbridge\x0c then\x85stop.", "Pass under the red\x1cbridge\x1f, then stop.",
                     "Pass under the red \u200bbridge\u200d, then stop\u2060."):
            assert goals(text) == RED, repr(text)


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
