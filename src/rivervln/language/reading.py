"""The order in which the rule decomposer reads an instruction's clauses, and which clauses it reads
as negated. Shared by the reader (:mod:`rivervln.language.rules`) and the completeness check
(:mod:`rivervln.language.completeness`), which must see the clauses as the reader does.

- "Stop beside X. But first (before that), Y": Y is done first, when what came before held a stop;
- "Left fork after the blue gate": "after the blue gate", then "left fork"; "go through the gate before
  stopping at the dock": the gate, then the stop;
- "Before you turn left, pass under the bridge": a "before" clause that holds a stage of its own is
  read after the next clause;
- "after passing the green gate pass under the bridge ...": a clause that holds two stages, each with
  its action and its landmark, is two clauses.
"""

from __future__ import annotations

from rivervln.language.tagging import Clause, split_clauses, tag
from rivervln.language.vocabulary import ANOTHER_WORDS

STAGE_ACTS = ("act:pass", "act:passby", "act:stop", "act:turn")
SUBORDINATE = ("after", "once", "having", "when", "as")  # "after the gate pass under ...": a stage ahead
FAMILY = {"bridge_opening": "bridge"}  # an opening and its bridge are one stage's
NEGATIONS = frozenset({"not", "never", "avoid", "ignore", "dont", "without"})
FIRST_MARKERS = ("but first", "first of all", "but before that", "before that", "first")


def clauses_of(text: str) -> list[Clause]:
    """The tagged clauses of ``text``, said-first-done-first markers and "X after Y" undone."""
    return [tag(c) for t in split_after(done_first(split_clauses(text))) for c in split_stages(t)]


def reading_order(text: str) -> list[Clause]:
    """The clauses of ``text`` in the order the reader reads them (the order the boat does them)."""
    return ordered(clauses_of(text))


def negated(c: Clause) -> bool:
    """The clause's stage is negated: a negation comes before any of its stage words ("please don't go
    right"), not after ("stop before the rock so we don't scrape it")."""
    words = c.text.split()
    at = next((i for i, w in enumerate(words) if w in NEGATIONS), None)
    if at is None or "until" in words[at:]:  # "don't stop until you reach the dock" is a stop at it
        return False
    head = tag(" ".join(words[:at]))
    return not any(t.startswith(("act:stop", "act:pass", "act:turn", "cat:", "side:")) for t in head.tokens)


def names_another(c: Clause) -> bool:
    """The clause points past the target just named ("the green one after it", "the next one", "another
    one"): its "one" is a landmark of its own, not a restatement."""
    return any(w in ANOTHER_WORDS for w in c.text.split())


def done_first(texts: list[str]) -> list[str]:
    """"Stop beside X. But first (before that), go through ...": what is said after the marker is done
    before what was said ahead of it, when that held a stop."""
    for i, t in enumerate(texts):
        marker = next((m for m in FIRST_MARKERS if t == m or t.startswith(m + " ")), None)
        if i and marker and any(tag(x).has("act:stop") for x in texts[:i]):
            rest = t[len(marker):].strip()
            return ([rest] if rest else []) + texts[i + 1:] + texts[:i]
    return texts


def ordered(clauses: list[Clause]) -> list[Clause]:
    """Subordinate stages in the order the boat does them ("Before you turn left, pass under ...")."""
    out: list[Clause] = []
    i = 0
    while i < len(clauses):
        c = clauses[i]
        if c.opens_with == "before" and i + 1 < len(clauses) and \
                any(c.has(k) for k in ("act:stop", "act:turn", "act:pass", "act:passby")):
            out += [clauses[i + 1], c]
            i += 2
            continue
        out.append(c)
        i += 1
    return out


def split_after(texts: list[str]) -> list[str]:
    """"Left fork after the blue gate" is read "after the blue gate", then "left fork"."""
    out = []
    for t in texts:
        head, sep, tail = t.partition(" after ")
        if sep and tag(tail).values("cat") and not tail.startswith(("that", "this", "it ")):
            out += ["after " + tail, head]
            continue
        head, sep, tail = t.partition(" before ")  # "go through the gate before stopping at the dock"
        if sep and tag(head).has("act:") and any(tag(tail).has(k) for k in ("act:stop", "act:turn", "act:pass")):
            out += [head, "then " + tail]
            continue
        out.append(t)
    return out


def split_stages(text: str) -> list[str]:
    """``text``, or its stages where it holds more than one: an action and a landmark, then another action
    (or "until") and a landmark of another kind ("after passing the green gate pass under the bridge",
    "go through the gate stop by the dock", "continue past the tower until the bridge comes into view"),
    split before the second action."""
    out = []
    while True:
        at = _second_stage(text)
        if at is None:
            return out + [text]
        words = text.split()
        out.append(" ".join(words[:at]))
        text = " ".join(words[at:])


def _second_stage(text: str) -> int | None:
    """The word at which ``text``'s second stage begins, if it holds two."""
    c = tag(text)
    acted = text.split()[:1] in ([w] for w in SUBORDINATE)  # the clause's first stage has its action
    first = None  # the first stage's landmark, once it has its action
    for k, t in enumerate(c.tokens):
        if t.startswith("cat:") and first is None and acted:
            first = FAMILY.get(t[4:], t[4:])
        elif t in STAGE_ACTS and first is None:
            acted = True
        elif first is not None and (t in STAGE_ACTS or c.words_of(k).startswith("until")) and c.spans[k][0] and \
                any(u.startswith("cat:") and FAMILY.get(u[4:], u[4:]) != first for u in c.tokens[k + 1:]):
            return c.spans[k][0]
    return None
