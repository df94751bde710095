"""The characters of an instruction as the rule tagger sees them: what is folded, what separates words,
and which words are not plain English words the tagger may ignore (issue 34).

- Text is NFKC-folded ("ＲＥＤ", "𝐫𝐞𝐝" are "red"), and an accent on a Latin letter is stripped (the
  letter's NFKD form is a letter a–z and combining marks: "rèd", "re\\u0301d" are "red", "café" is
  "cafe"). Variation selectors (U+FE00–U+FE0F, U+E0100–U+E01EF) are dropped: they only choose how the
  character before them is drawn ("❤️" is "❤").
- Punctuation is a separator; a symbol (an emoji, an arrow, "&", "#", "%", a character Unicode does not
  assign, a private-use one, half a surrogate pair), a control character that is no whitespace (U+0000–
  U+0008, U+000E–U+001B, U+007F–U+0084, U+0086–U+009F: "red\\x00 bridge") and a bidirectional embedding,
  override or isolate (U+202A–U+202E, U+2066–U+2069: they make the text shown differ from the text read)
  are words of their own, which the tagger reads ("&" is "and") or refuses, never drops. Tab, newline and
  the other characters Python counts as whitespace (U+000B–U+000D, U+001C–U+001F, U+0085) are spaces.
- An invisible format character (category Cf: a zero-width space or joiner, a soft hyphen, a direction
  mark) is a separator beside a space, punctuation or an end of the text ("bridge\\u200b,"), and stays in
  the word between two letters ("re\\u200bd", which shows as "red"), so that word is refused.

:func:`oddity` says why a word is no plain word: every word the tagger ignores is made of the letters a–z
and apostrophes (after the folding above); any other word outside the vocabulary is refused.
"""

from __future__ import annotations

import functools
import unicodedata

APOSTROPHES = str.maketrans({"’": "'", "‘": "'", "`": "'", "´": "'", "ʼ": "'", "′": "'"})
SYMBOL_CATEGORIES = frozenset({"Sm", "Sc", "Sk", "So", "Cn", "Co", "Cs"})
WORD_PUNCTUATION = frozenset("#%&@§¶†‡‰‱※")
BIDI_CONTROLS = frozenset("\u202a\u202b\u202c\u202d\u202e\u2066\u2067\u2068\u2069")
KEEP = frozenset(".,;:!?'\"-/()[]—–")  # the punctuation the tagger reads: clause breaks, asides, quotes


def symbol(ch: str) -> bool:
    """A character that may stand for a word: a Unicode symbol (math, currency, modifier, other: emoji,
    arrows, pictographs), one it does not assign (a newer emoji), a private-use one or half a surrogate
    pair, or punctuation that names something ("#", "%", "&", "@", "§")."""
    return unicodedata.category(ch) in SYMBOL_CATEGORIES or ch in WORD_PUNCTUATION


def _control(ch: str) -> bool:
    """A control character that is no whitespace, or a bidirectional embedding, override or isolate."""
    return (unicodedata.category(ch) == "Cc" and not ch.isspace()) or ch in BIDI_CONTROLS


@functools.lru_cache(maxsize=4096)
def _unaccented(ch: str) -> str:
    """``ch`` without its accent where it is a Latin letter a–z with one ("é" → "e"); "" for a variation
    selector; else ``ch``."""
    if ch.isascii():
        return ch
    if "\ufe00" <= ch <= "\ufe0f" or "\U000e0100" <= ch <= "\U000e01ef":
        return ""
    parts = unicodedata.normalize("NFKD", ch)
    base, marks = parts[0], parts[1:]
    if marks and base.isascii() and base.isalpha() and all(unicodedata.combining(c) for c in marks):
        return base
    return ch


def _in_word(ch: str) -> bool:
    return ch.isalnum() or unicodedata.category(ch).startswith("M")


def _formats_inside_words(t: str) -> set[int]:
    """Indexes of the format characters of ``t`` whose nearest other characters on both sides are letters,
    digits or marks: characters hidden inside a word."""
    fmt = [unicodedata.category(ch) == "Cf" for ch in t]
    if not any(fmt):
        return set()
    after_word, left = [False] * len(t), False
    for i, ch in enumerate(t):
        after_word[i] = left
        if not fmt[i]:
            left = _in_word(ch)
    inside, right = set(), False
    for i in range(len(t) - 1, -1, -1):
        if fmt[i]:
            if right and after_word[i]:
                inside.add(i)
        else:
            right = _in_word(t[i])
    return inside


def plain(text: str) -> str:
    """``text`` as the tagger reads its characters (module docstring): NFKC-folded, accents stripped, an
    ellipsis a full stop, curly quotes plain ones, "|" a clause break, other punctuation a space, a symbol
    or control character a word of its own."""
    t = unicodedata.normalize("NFKC", text.translate(APOSTROPHES))
    t = t.replace("…", ".").replace("“", '"').replace("”", '"').replace("|", ";")
    t = "".join(_unaccented(ch) for ch in t)
    inside = _formats_inside_words(t)
    return "".join(ch if ch.isalnum() or ch.isspace() or ch in KEEP else f" {ch} " if symbol(ch) or _control(ch)
                   else ch if i in inside else " " if unicodedata.category(ch).startswith(("P", "S", "C")) else ch
                   for i, ch in enumerate(t))


def glued(t: str, start: int, end: int) -> bool:
    """The letters ``t[start:end]`` are part of a longer word of other characters (a letter outside a–z, a
    mark, a format character): no typing slip to correct, the whole word is refused."""
    return any(0 <= j < len(t) and not t[j].isascii() and (_in_word(t[j]) or unicodedata.category(t[j]) == "Cf")
               for j in (start - 1, end))


def _named(ch: str) -> str:
    name = unicodedata.name(ch, "")
    return f"{name} (U+{ord(ch):04X})" if name else f"U+{ord(ch):04X}"


def oddity(word: str) -> str:
    """Why ``word`` (folded as :func:`plain` folds, lower case) is no plain word made of a–z and
    apostrophes, or "" where it is one (or holds only digits and symbols besides, which
    :func:`~rivervln.language.tagging.could_mean` names)."""
    for ch in word:
        if ch in BIDI_CONTROLS:
            return f"the direction control {_named(ch)}, which makes the text shown differ from the text read"
        if _control(ch):
            return f"the control character {_named(ch)}"
        if unicodedata.category(ch) == "Cf":
            return f"the invisible {_named(ch)} between its letters"
        if unicodedata.category(ch).startswith("M"):
            return f"the mark {_named(ch)}, no accent of a letter"
    odd = next((ch for ch in word if not ch.isascii() and not symbol(ch)), None)
    if odd is None:
        return ""
    if any("a" <= ch <= "z" for ch in word):
        return f"{_named(odd)} among the letters a-z, which it may look like"
    return f"{_named(odd)}, no letter a-z"
