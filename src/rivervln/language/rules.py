"""The rule decomposer: instruction text → phase plan, deterministic, no network.

1. Normalise (lower case, hyphens and punctuation to spaces or clause breaks) and split into clauses
   at sentence ends, commas, semicolons and connectives ("then", "after that", "and", ...).
2. Tag each clause's words with the vocabulary (longest phrase first): categories, colours, sides,
   ordinals, counts ("three-arched"), action cues, stopping relations, pronouns; fillers are dropped;
   anything else is collected as unreadable.
3. Read each clause as one stage: a stop (bare, before a target, or near/beside one), a turn (a
   direction with a turn cue, at a sign if one is named), or a pass (through an opening, a gate, under
   a bridge). "Until you see X" / "head for X" hold X for a following "stop beside it"; "before reaching
   X, stop" is one stop-before-target.
4. Build the plan by the paper's rule (search → approach → goal for each targeted stage; a bare stop is
   ``stop``) and check the order: exactly one stop phase, and last.

An instruction it cannot read fully raises :class:`UnreadableInstruction` naming the words it could
not place — never a plausible-looking wrong plan.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from rivervln.errors import RiverVLNError
from rivervln.language.vocabulary import (
    BEFORE_PHRASES,
    CATEGORY_PHRASES,
    COLORS,
    CONNECTIVES,
    FILLER,
    NEAR_AS_NEAR,
    NEAR_PHRASES,
    NUMBERS,
    ORDINALS,
    PASS_CUES,
    PRONOUNS,
    SIDE_PHRASES,
    STOP_CUES,
    TURN_CUES,
)
from rivervln.tasks.plan import PhasePlan, PlanStep, steps_for_goal

PASSABLE = ("bridge_opening", "light_gate", "bridge")
OPENING_WORDS = set(CATEGORY_PHRASES["bridge_opening"]) | {"arched", "opening", "span"}


class UnreadableInstruction(RiverVLNError, ValueError):
    """The decomposer could not read the whole instruction; ``words`` lists what it could not place."""

    def __init__(self, message: str, words: list[str] | None = None):
        super().__init__(message)
        self.words = list(words or [])


def _phrase_table() -> list[tuple[list[str], str]]:
    table: list[tuple[list[str], str]] = []

    def add(phrase: str, token: str) -> None:
        table.append((phrase.split(), token))

    for cat, phrases in CATEGORY_PHRASES.items():
        for ph in phrases:
            add(ph, f"cat:{cat}")
    for c in COLORS:
        add(c, f"color:{c}")
    for side, phrases in SIDE_PHRASES.items():
        for ph in phrases:
            add(ph, f"side:{side}")
    for word, n in ORDINALS.items():
        add(word, f"ord:{n}")
    for ph in BEFORE_PHRASES:
        add(ph, "rel:before")
    for ph in NEAR_PHRASES:
        add(ph, "rel:near" if ph in NEAR_AS_NEAR else "rel:beside")
    for ph in STOP_CUES:
        add(ph, "act:stop")
    for ph in TURN_CUES:
        add(ph, "act:turn")
    for ph in PASS_CUES:
        add(ph, "act:pass")
    for ph in PRONOUNS:
        add(ph, "ref:it")
    for ph in ("until you see", "until", "comes into view", "come into view", "towards", "toward", "for", "to"):
        add(ph, "act:seek")
    # longest phrases first; stop phrases before the single words they contain
    table.sort(key=lambda e: -len(e[0]))
    return table


PHRASES = _phrase_table()


@dataclass
class Clause:
    text: str
    tokens: list[str] = field(default_factory=list)
    unknown: list[str] = field(default_factory=list)

    def has(self, prefix: str) -> bool:
        return any(t.startswith(prefix) for t in self.tokens)

    def values(self, kind: str) -> list[str]:
        return [t.split(":", 1)[1] for t in self.tokens if t.startswith(kind + ":")]


def normalise(text: str) -> str:
    t = text.lower().replace("’", "'")
    t = re.sub(r"(\w)'s\b", r"\1", t)  # the bridge's left arch -> the bridge left arch
    t = re.sub(r"[-/]", " ", t)
    t = re.sub(r"[()\"]", " ", t)
    return re.sub(r"\s+", " ", t).strip()


def split_clauses(text: str) -> list[str]:
    t = " " + normalise(text) + " "
    t = re.sub(r"[.;:!?,]", " | ", t)
    for c in CONNECTIVES:
        t = t.replace(c, " | ")
    return [c.strip() for c in t.split("|") if c.strip()]


def tag(clause: str) -> Clause:
    words = clause.split()
    out = Clause(clause)
    i = 0
    while i < len(words):
        w = words[i]
        # counts: "three arched bridge", "two opening bridge", "bridge with three openings", "3 span"
        if w in NUMBERS and i + 1 < len(words) and words[i + 1] in OPENING_WORDS:
            out.tokens.append(f"count:{NUMBERS[w]}")
            i += 2
            continue
        for phrase, token in PHRASES:
            if words[i:i + len(phrase)] == phrase:
                out.tokens.append(token)
                i += len(phrase)
                break
        else:
            if w not in FILLER:
                out.unknown.append(w)
            i += 1
    return out


def _attrs_for(clause: Clause, category: str) -> dict:
    a: dict = {}
    colors = clause.values("color")
    if colors:
        a["color"] = colors[0]
    ords = clause.values("ord")
    if ords:
        a["ordinal"] = int(ords[0])
    counts = clause.values("count")
    if counts:
        a["count"] = int(counts[0])
    if category == "bridge_opening":
        sides = clause.values("side")
        if sides:
            a["side"] = sides[0]
    return a


def _first_category(clause: Clause, allowed: tuple[str, ...] | None = None) -> str | None:
    for c in clause.values("cat"):
        if allowed is None or c in allowed:
            return c
    return None


QUOTE_CHARS = 160  # an error message quotes at most this much of an instruction
QUOTE_WORDS = 12  # ... and lists at most this many unplaceable words


def _quoted(text: str) -> str:
    """``text`` as an error message quotes it: whole when short, else its start and its length."""
    if len(text) <= QUOTE_CHARS:
        return repr(text)
    return f"{text[:QUOTE_CHARS]!r}... ({len(text):,} characters in all)"


def _quoted_words(words: list[str]) -> str:
    shown = ", ".join(repr(w[:40]) for w in words[:QUOTE_WORDS])
    return f"[{shown}]" if len(words) <= QUOTE_WORDS else f"[{shown}, ... ({len(words):,} words in all)]"


def read_plan(text: str) -> PhasePlan:
    if not text or not text.strip():
        raise UnreadableInstruction("the instruction is empty", [])
    clauses = [tag(c) for c in split_clauses(text)]
    unknown = [w for c in clauses for w in c.unknown]
    if unknown:
        raise UnreadableInstruction(f"could not place the word(s) {_quoted_words(unknown)} in {_quoted(text)}",
                                    unknown)
    steps: list[PlanStep] = []
    held: tuple[str, dict] | None = None  # a target seen or sought, for "stop beside it"
    before: tuple[str, dict] | None = None  # "before reaching X," waiting for its stop
    for c in clauses:
        if not c.tokens:
            continue  # only fillers ("Next,", "Please,")
        stop, turn = c.has("act:stop"), c.has("act:turn")
        category = _first_category(c)
        if not stop and category is None and not c.values("side") and not c.has("ref:"):
            continue  # movement with no constraint: "follow the river", "keep going"
        if stop:
            rel = "before" if "before" in c.values("rel") else next((r for r in c.values("rel") if r != "before"),
                                                                     None)
            target = (category, _attrs_for(c, category)) if category else None
            if target is None and c.has("ref:it"):
                target = held
            if target is None and rel is None and before is not None:
                target, rel = before, "before"
            if target is None:
                steps.append(PlanStep("stop", None, {}))
            elif rel == "before":
                steps += steps_for_goal("stop-before-target", target[0], target[1])
            else:  # the phase name carries the relation (DESIGN.md §5 example)
                steps += steps_for_goal("stop-near-target", target[0], target[1])
            held = before = None
            continue
        if category in PASSABLE or (category is None and c.values("side") and not turn):
            if "before" in c.values("rel"):
                before = (category, _attrs_for(c, category))
                continue
            cat = "bridge_opening" if "bridge_opening" in c.values("cat") or category is None else category
            steps += steps_for_goal("pass", cat, _attrs_for(c, cat))
            held = None
            continue
        if turn and c.values("side") and category in (None, "direction_sign"):
            at_sign = category == "direction_sign" or (held is not None and held[0] == "direction_sign")
            steps += steps_for_goal("maneuver", "direction_sign" if at_sign else None,
                                    {"direction": c.values("side")[0]})
            held = None
            continue
        if category is not None and not (c.has("act:") or c.has("rel:")):
            held = (category, _attrs_for(c, category))  # "when you reach the sign," / "at the red house,"
            continue
        if category is not None and (c.has("act:seek") or c.has("act:pass") or c.has("act:turn")):
            if "before" in c.values("rel"):
                before = (category, _attrs_for(c, category))
            else:
                held = (category, _attrs_for(c, category))
            continue
        words = [w for w in c.text.split() if w not in FILLER]
        raise UnreadableInstruction(f"could not read the clause {_quoted(c.text)} of {_quoted(text)}",
                                    words or [c.text])
    if held is not None:  # "head for the red dock." with no explicit stop: stop near it
        steps += steps_for_goal("stop-near-target", held[0], held[1])
    if not steps or steps[-1].phase not in ("stop", "stop-before-target", "stop-near-target"):
        steps.append(PlanStep("stop", None, {}))
    terminal = [i for i, s in enumerate(steps) if s.phase in ("stop", "stop-before-target", "stop-near-target")]
    if terminal != [len(steps) - 1]:
        raise UnreadableInstruction(f"impossible order: the instruction stops before its last stage: "
                                    f"{_quoted(text)}", [])
    plan = PhasePlan(text, tuple(steps))
    plan.validate()
    return plan


def mentions(text: str) -> tuple[set[str], set[str]]:
    """The landmark categories and colours ``text`` names, as the tagger reads them (the boat itself is
    not a landmark); unplaceable words are skipped."""
    clauses = [tag(c) for c in split_clauses(text)]
    return ({v for c in clauses for v in c.values("cat")}, {v for c in clauses for v in c.values("color")})
