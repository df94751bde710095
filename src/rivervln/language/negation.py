"""What the rule decomposer refuses rather than read into the opposite: a negation, exclusion, correction
or manoeuvre that a phase plan cannot hold (issue 34G).

A phase plan holds no "not red", "any but the second" or "turn around". The reader drops a clause whose
negation comes before its stage words ("don't turn left", "avoid the red bridge", "not left": no stage,
:func:`~rivervln.language.reading.negated`) and a "not the red one" after a target that says its colour
("the blue dock, not the red one"); anything else would read what the text excludes as what it asks for,
or drop the exclusion. So :func:`check_negations` refuses (:class:`UnreadableInstruction`, naming the words):

- a negation after a stage word of its clause whose words name a landmark, colour, side, ordinal, count or
  action ("the bridge that isn't red", "under the bridge without stopping");
- "not the X one" where what comes before it in its sentence does not say X's colour, side or ordinal
  ("under the bridge, but not the red one": any bridge, the red one too);
- "but the X one" ("any bridge but the red one");
- an exclusion word, whatever follows it ("except", "unless", "other than", "non-", "skip");
- a manoeuvre no stage holds ("turn around", "U-turn", "make a loop", "go back") and a correction
  ("turn left, no, right").
"""

from __future__ import annotations

import re

from rivervln.language.characters import plain
from rivervln.language.reading import NEGATIONS
from rivervln.language.refusal import UnreadableInstruction, quoted, quoted_words
from rivervln.language.tagging import split_clauses, tag
from rivervln.language.vocabulary import COLORS, ORDINALS, SIDE_PHRASES

# a negated word of these kinds would be read as the thing asked for
CONTENT = ("cat:", "color:", "side:", "ord:", "count:", "act:stop", "act:turn", "act:pass", "ego")
STAGE = ("act:stop", "act:pass", "act:turn", "cat:", "side:")  # the stage words of reading.negated
ATTRIBUTES = ("color", "side", "ord")  # what "not the X one" may exclude
EXCLUSION = re.compile(r"\b(?:except(?:ing)?|unless|other than|apart from|non|skip(?:s|ping|ped)?)\b")
MOTION = r"(?:go|goes|going|went|head|heading|come|coming|sail|sailing|motor|steer|double|turn|turning|drive|move" \
         r"|travel|cruise|get|loop|swing)"
MANOEUVRE = re.compile(rf"\b(?:turn(?:s|ed|ing)? (?:a)?round|u turns?|{MOTION} back|loops?|looping|circle"
                       r"|circling|return(?:s|ing)?|retrace|about turn|180)\b")
_SIDES = "|".join(sorted({w for ps in SIDE_PHRASES.values() for p in ps for w in p.split()} - {"hand", "side",
                                                                                                   "most", "very"}))
_VALUES = "|".join((*COLORS, *(w for w in ORDINALS if w.isalpha()), _SIDES))
CORRECTION = re.compile(rf"\b(?:no|sorry|i mean|scratch that|make that|or rather|correction)\b[\s,;:!.]*"
                        rf"(?:i mean )?(?:(?:go|turn|take|keep|bear) )?(?:the |to the )?(?:{_VALUES})\b")
NOT_THE_ONE = re.compile(r"\bnot the \w+ one\b|\bnot the \w+ \w+\b(?= ?[,.;])")  # the phrases normalise drops


def _lowered(text: str) -> str:
    """``text`` as the patterns read it: plain letters, lower case, "n't" a "not", hyphens and dashes spaces."""
    t = re.sub(r"n't\b", " not", plain(text).lower())
    t = re.sub(r"[()\[\]]", " , ", t)
    return re.sub(r"\s+", " ", re.sub(r"[-/—–\"]", " ", t))


def _refuse(what: str, words: list[str], text: str, why: str) -> None:
    raise UnreadableInstruction(f"could not place the {what} {quoted_words(words)} in {quoted(text)}: {why}; a phase "
                                "plan holds no 'not ...', correction or turn about: say only what to do", words)


def check_negations(text: str) -> None:
    """Raise :class:`UnreadableInstruction` where ``text``'s meaning hangs on a negation, exclusion,
    correction or manoeuvre the rules cannot hold (the module's list); else nothing."""
    t = _lowered(text)
    for pattern, what, why in ((MANOEUVRE, "manoeuvre", "no stage turns the boat about or goes back"),
                               (CORRECTION, "correction", "the rules do not read a word taken back"),
                               (EXCLUSION, "exclusion", "the plan would hold what the text excludes")):
        m = pattern.search(t)
        if m:
            _refuse(what, [m.group().strip(" ,;:!.")], text, why)
    for m in NOT_THE_ONE.finditer(t):
        excluded = tag(m.group())
        start = max(t.rfind(p, 0, m.start()) for p in ".;!?") + 1
        before = tag(re.sub(r"[,:]", " ", t[start:m.start()]))
        if any(excluded.values(k) and not before.values(k) for k in ATTRIBUTES):
            _refuse("exclusion", [m.group()], text, "no stage says which one to take instead")
    for clause in split_clauses(text):
        _check_clause(clause, text)


def _check_clause(clause: str, text: str) -> None:
    words = clause.split()
    for at, w in enumerate(words):
        if w == "but" and words[at + 1:at + 2] == ["the"]:
            scope = tag(" ".join(words[at + 1:]))
            if not scope.has("act:") and any(scope.values(k) for k in ATTRIBUTES):
                _refuse("exclusion", words[at:], text, "the plan would hold what the text excludes")
        if w not in NEGATIONS:
            continue
        head, scope = tag(" ".join(words[:at])), tag(" ".join(words[at + 1:]))
        if any(t.startswith(STAGE) for t in head.tokens) and any(t.startswith(CONTENT) for t in scope.tokens):
            _refuse("negated word(s)", words[at:], text, "the plan would hold what the text negates")
        return  # a negation before the stage words: the reader drops the clause
