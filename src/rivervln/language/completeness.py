"""The completeness check: a plan accounts for every word of its text that names part of a stage.

A plan that looks valid but dropped "on its left side", lost "until the lighthouse comes into view, go
past it" or read one gate as two sends the boat somewhere with confidence; a refusal does not. So each
*mention* the tagger finds (:mod:`rivervln.language.tagging`) — a landmark category, a colour, a side
or turn direction, an ordinal, an opening count — must be accounted for by exactly one stage of the
plan (a stage: a pass, a maneuver or a stop, with its search and approach), and every stage's target
and attribute by a mention assigned to it, with the mentions taken in the order the reader reads the
clauses (:func:`rivervln.language.reading.reading_order`: the order the boat does them) and the stages
in plan order. A mention is accounted for by a stage that holds it: a landmark by the stage's target
("the bridge" also by an opening stage, whose bridge it names, and an opening by a bridge stage), a
colour, ordinal or count by the same attribute, a side by an opening's ``side`` or a maneuver's
``direction``. A mention may be left unplaced only where the reader recognises it as no stage: in a
negated clause ("please don't go right") or a side of the river itself ("keep to the left bank", "the
middle of the channel").

One mention is never two stages: the words of an aside that restates the target just named ("the
bridge, the yellow one (is only one yellow)", "the black bridge -- it's the only black one --") are
held by that target's stage, and a stage right after one of the same landmark that does not tell
itself apart by a colour, ordinal or count must name its landmark with a word of its own, not "the
yellow one" or an opening "on its right-hand side" (:func:`stages`).

The rule decomposer checks its own reading before it returns (:func:`check_complete` raises
:class:`~rivervln.language.refusal.UnreadableInstruction` naming the words); the LLM path's check of a
model's plan (:func:`rivervln.language.plan_check.plan_disagreements`) is the same, as problems.
"""

from __future__ import annotations

from dataclasses import dataclass

from rivervln.language.reading import FAMILY, names_another, negated, reading_order
from rivervln.language.refusal import UnreadableInstruction, quoted, quoted_words
from rivervln.language.tagging import Clause
from rivervln.language.vocabulary import BANK_WORDS
from rivervln.tasks.plan import Phase, PhasePlan, PlanStep

KINDS = {"cat": "target", "color": "color", "ord": "ordinal", "count": "count", "side": "side"}  # tag -> key
STAGE_KEYS = ("target", "color", "side", "direction", "ordinal", "count")  # what a stage must account for
# a mention of one category also names a stage of the other: an opening's bridge, a bridge's arches
ALSO_NAMES = {"bridge": "bridge_opening", "bridge_opening": "bridge"}
# after a side (past "of the"), these make it a side of the river itself, not of a stage
RIVER_WORDS = frozenset({w.split()[0] for w in BANK_WORDS} - {"side"} | {
    "river", "channel", "stream", "waterway", "fairway", "canal", "water", "lane", "course", "current"})
LABELS = {"cat": "landmark(s)", "color": "colour(s)", "side": "side(s) or direction(s)", "ord": "ordinal(s)",
          "count": "count(s)"}
HELD = "held"  # what a mention accounts for in a stage that holds it without meeting any of its needs
IDENTITY = ("color", "ordinal", "count")  # what tells one landmark from another of its kind
SHOWN = 3  # stages without words of their own named in a problem; the rest counted
MAX_MENTIONS = 400  # a text or plan with more is refused unchecked (no instruction comes near it)
WIDE = 64  # an assignment search wider than this drops the states that cannot finish
MAX_STATES = 4_000  # ... and one wider than this is cut to its earliest states


@dataclass(frozen=True)
class Mention:
    kind: str  # a tag kind: cat, color, side, ord, count
    value: str
    words: str  # as the text says it ("left-hand")
    optional: bool  # negated, or a side of the river: no stage needs to hold it
    at: int = 0  # its place among the text's mentions
    one: bool = False  # "the yellow one": the kind last named again, not a name of a new landmark
    restates: bool = False  # a word of an aside that restates the target just named: that target's stage's


@dataclass(frozen=True)
class Stage:
    index: int  # the plan phase that ends it
    step: PlanStep
    repeats: str | None = None  # the landmark the stage before it is of, when this one may be the same

    @property
    def needs(self) -> tuple[str, ...]:
        """What the text must say for this stage: its target and each attribute (a relation is the phase's)."""
        keys = ("target",) if self.step.target is not None else ()
        return keys + tuple(k for k in STAGE_KEYS[1:] if k in self.step.attributes)

    def covers(self, m: Mention) -> str | None:
        """Which of :attr:`needs` ``m`` accounts for in this stage, or None where the stage does not hold it."""
        step, attrs = self.step, self.step.attributes
        if m.kind == "cat":
            if step.target is None or step.target not in (m.value, ALSO_NAMES.get(m.value)):
                return None
            if self.repeats is not None and (m.one or m.value != self.repeats):
                return HELD  # "the opening on its right", "the yellow one": held, but no second landmark
            return "target"
        if m.kind == "side":
            return next((k for k in ("side", "direction") if attrs.get(k) == m.value), None)
        key = KINDS[m.kind]
        return key if key in attrs and str(attrs[key]) == m.value else None

    def __str__(self) -> str:
        said = ", ".join(f"{k} {v!r}" for k, v in self.step.attributes.items())
        return f"{self.step.phase} of {self.step.target or 'no target'}" + (f" ({said})" if said else "")


def mentions(clauses: list[Clause]) -> list[Mention]:
    """The mentions of ``clauses``, in their order. The words of an aside that restates the target just
    named ("the bridge, the yellow one", "(is only one yellow)", "-- it's the only black one --": no
    landmark, side or action, and no colour, ordinal or count other than that target's) are that
    target's: they may not stand for a stage of their own."""
    out: list[Mention] = []
    last = None  # the last category named, for "the yellow one"
    said: dict[str, str] = {}  # the colour, ordinal and count said of the target just named
    said_off = False  # ... in a negated clause
    for c in clauses:
        off = negated(c)
        words = c.text.split()
        told = {KINDS[t.partition(":")[0]]: t.partition(":")[2] for t in c.tokens
                if t.partition(":")[0] in ("color", "ord", "count")}
        another = names_another(c)  # "the green one after it": a landmark of its own
        agrees = all(said.get(k, v) == v for k, v in told.items())
        restates = _is_aside(c) and not another and last is not None and agrees
        for k, token in enumerate(c.tokens):
            kind, _, value = token.partition(":")
            if token == "ref:one" and last is not None and "ref:it" not in c.tokens[:k]:  # "the gate and the
                # yellow one (after it)": a gate again, unless "it" is that one ("a gate -- it's the red one --")
                out.append(Mention("cat", last, c.words_of(k), True, len(out), one=not another, restates=restates))
            elif kind in KINDS:
                river = kind == "side" and _river_follows(words, c.spans[k][1])
                out.append(Mention(kind, value, c.words_of(k), off or river or restates and said_off, len(out),
                                   restates=restates))
                last = value if kind == "cat" else last
        if c.has("cat:") or (_is_aside(c) and not restates):
            said, said_off = told, off
        elif restates:
            said = {**said, **told}
    return out


def _is_aside(c: Clause) -> bool:
    """A clause that only describes a target ("the yellow one", "blue in colour"): no landmark, side or
    action of its own (seeking aside)."""
    acts = [t for t in c.tokens if t.startswith("act:") and t != "act:seek"]
    return not (acts or c.has("cat:") or c.has("side:")) and ("ref:one" in c.tokens or c.has("color:"))


def _river_follows(words: list[str], j: int) -> bool:
    """"left bank", "the middle of the channel", "right side of the river": a side of the river itself."""
    while j < len(words) and words[j] in ("side", "sides", "of", "the", "this", "that"):
        j += 1
    return j < len(words) and words[j] in RIVER_WORDS


def stages(plan: PhasePlan) -> list[Stage]:
    """The plan's stages; one right after a stage of the same landmark (a bridge and its opening are one)
    that says nothing to tell them apart (no colour, ordinal or count other than the first's) must name
    its landmark anew ("pass the gate, then the next gate"): a restatement ("the yellow one", "its
    right-hand opening") is the same landmark, not a second stage."""
    steps = [(i, s) for i, s in enumerate(plan.phases) if s.phase not in (Phase.SEARCH, Phase.APPROACH)]
    return [Stage(i, s, _repeats(steps[n - 1][1], s) if n else None) for n, (i, s) in enumerate(steps)]


def _repeats(before: PlanStep, step: PlanStep) -> str | None:
    """The landmark ``step`` must name anew, where it may be ``before``'s: of its kind, and not told apart."""
    kinds = [FAMILY.get(t, t) for t in (before.target, step.target)]
    if step.target is None or kinds[0] != kinds[1]:
        return None
    apart = any(before.attributes.get(k, v) != v for k, v in step.attributes.items() if k in IDENTITY)
    return None if apart else kinds[1]


@dataclass(frozen=True)
class Gaps:
    """Why a plan does not account for its text: empty when it does."""

    unplaced: tuple[Mention, ...] = ()  # mentions no stage of the plan holds
    unsaid: tuple[tuple[Stage, str], ...] = ()  # a stage's target or attribute no mention says
    out_of_order: tuple[Mention, ...] = ()  # held by a stage, but not in the text's order or not once
    twice: tuple[tuple[Stage, str, tuple[Mention, ...]], ...] = ()  # a stage that needs words another holds
    too_many: tuple[int, tuple[Mention, ...]] | None = None  # (stages, mentions): more needs than words
    too_long: tuple[int, int] | None = None  # (mentions, stages), when either is over MAX_MENTIONS

    def __bool__(self) -> bool:
        return bool(self.unplaced or self.unsaid or self.out_of_order or self.twice or self.too_many or self.too_long)

    @property
    def words(self) -> list[str]:
        """The text's words the plan could not place, in the text's order, once each."""
        ms = self.unplaced + self.out_of_order + tuple(m for _, _, ms in self.twice for m in ms)
        ms += (self.too_many or (0, ()))[1]
        return list(dict.fromkeys(m.words for m in sorted(ms, key=lambda m: m.at)))

    def problems(self) -> list[str]:
        """Each gap as a sentence about the plan ("drops landmark(s) ['building'] that the text names")."""
        out = []
        for kind, label in LABELS.items():
            ms = [m for m in self.unplaced if m.kind == kind]
            if ms:
                values = sorted({m.value for m in ms})
                out.append(f"drops {label} {values} that the text names (as {quoted_words([m.words for m in ms])})")
        invented = {key: sorted({str(s.step.target if key == "target" else s.step.attributes[key])
                                 for s, k in self.unsaid if k == key}) for key in ("target", "color")}
        for key, label in (("target", "landmark(s)"), ("color", "colour(s)")):
            if invented[key]:
                out.append(f"names {label} {invented[key]} that the text does not")
        given = sorted({f"{k} {s.step.attributes[k]!r}" for s, k in self.unsaid if k not in ("target", "color")})
        if given:
            out.append(f"gives {', '.join(given)} that the text does not say")
        if self.out_of_order:
            out.append(f"holds {quoted_words([m.words for m in self.out_of_order])} out of the text's order")
        for stage, key, ms in self.twice[:SHOWN]:
            out.append(f"phase {stage.index} ({stage}) has no word of its own for its {key}: "
                       f"{quoted_words([m.words for m in ms])} would stand for two stages")
        if self.too_long:
            out.append(f"is not checked: the text names {self.too_long[0]:,} landmarks, colours, sides, ordinals and "
                       f"counts for {self.too_long[1]:,} stages, more than the {MAX_MENTIONS} either may hold")
        if self.too_many:
            out.append(f"has {self.too_many[0]:,} stages where the text names {len(self.too_many[1]):,} word(s) "
                       "for stages")
        if len(self.twice) > SHOWN:
            out.append(f"... and {len(self.twice) - SHOWN:,} more stages without words of their own")
        return out


def gaps(plan: PhasePlan, clauses: list[Clause]) -> Gaps:
    """How ``plan`` fails to account for ``clauses`` (in reading order); falsy when it accounts for all."""
    ms, ss = mentions(clauses), stages(plan)
    if len(ms) > MAX_MENTIONS or len(ss) > MAX_MENTIONS:
        if sum(len(s.needs) for s in ss) > len(ms):  # a mention holds one need: too few words
            return Gaps(too_many=(len(ss), tuple(ms)))
        return Gaps(too_long=(len(ms), len(ss)))
    unplaced = tuple(m for m in ms if not m.optional and not any(s.covers(m) for s in ss))
    unsaid = tuple((s, k) for s in ss for k in s.needs if not any(s.covers(m) == k for m in ms))
    if unplaced or unsaid:
        return Gaps(unplaced, unsaid)
    return _assign(ms, ss)


def _assign(ms: list[Mention], ss: list[Stage]) -> Gaps:
    """Assign each mention to one stage, stages in order, mentions in order; every stage's needs met.

    A state is (the stage now taking mentions, which of its needs are met). A mention stays with that
    stage, moves on to a later one once its needs are met (past stages that need nothing: a bare stop),
    or, when optional, is left out."""
    if len(ss) > WIDE and sum(len(s.needs) for s in ss) > len(ms):  # a mention holds one need: too few words
        return Gaps(too_many=(len(ss), tuple(ms)))
    full = [(1 << len(s.needs)) - 1 for s in ss]
    later = [0] * (len(ss) + 1)  # needs of the stages after each
    for j in range(len(ss) - 1, -1, -1):
        later[j] = later[j + 1] + len(ss[j].needs)
    states = {(0, 0)} if ss else set()
    for i, m in enumerate(ms):
        left = len(ms) - i - 1
        step: set[tuple[int, int]] = {st for st in states if m.optional}
        for j, met in states:
            for k in [j] if m.restates else _reachable(j, met, full, ss):  # an aside's word stays
                key = ss[k].covers(m)
                if key is None:
                    continue
                now = (met if k == j else 0) | (1 << ss[k].needs.index(key) if key != HELD else 0)
                step.add((k, now))
        if len(step) > WIDE:  # drop the states that need more words than are left
            step = {(k, now) for k, now in step if bin(full[k] & ~now).count("1") + later[k + 1] <= left}
        if not step:
            return _stuck(ms, ss, i, *max(states), full)
        states = step if len(step) <= MAX_STATES else set(sorted(step)[:MAX_STATES])
    done = [(j, met) for j, met in states if met == full[j] and later[j + 1] == 0]
    if done or not ss:
        return Gaps()
    return _without_words(ms, ss, *max(states))  # the furthest reading: what it leaves without words


def _stuck(ms: list[Mention], ss: list[Stage], i: int, j: int, met: int, full: list[int]) -> Gaps:
    """Why mention ``i`` cannot be placed after the furthest reading (stage ``j``, ``met``) of those before
    it: the stages it would skip have no words of their own (theirs were read into another stage), or
    their words come later in the text (it is out of the text's order)."""
    m = ms[i]
    later = next((k for k in range(j + 1, len(ss)) if ss[k].covers(m)), None)
    if later is None:
        return Gaps(out_of_order=(m,))
    skipped = _without_words(ms, ss[:later], j, met) if met != full[j] else _without_words(ms, ss[:later], j + 1, 0)
    if any(s.covers(n) == k for s, k, _ in skipped.twice for n in ms[i + 1:]):
        return Gaps(out_of_order=(m,))
    return skipped


def _without_words(ms: list[Mention], ss: list[Stage], j: int, met: int) -> Gaps:
    """The needs of stage ``j`` (less ``met``) and of those after it, with the mentions that could hold them."""
    short = [(s, k) for s in ss[j:] for b, k in enumerate(s.needs) if not (s is ss[j] and met >> b & 1)]
    return Gaps(twice=tuple((s, k, tuple(m for m in ms if s.covers(m) == k)) for s, k in short))


def _reachable(j: int, met: int, full: list[int], ss: list[Stage]):
    """The stages a mention may go to from stage ``j`` with ``met`` of its needs met."""
    yield j
    if met != full[j]:
        return
    for k in range(j + 1, len(ss)):
        yield k
        if full[k]:
            return


def check_complete(plan: PhasePlan, clauses: list[Clause], text: str) -> None:
    """Raise :class:`UnreadableInstruction` naming the words ``plan`` does not account for in ``text``
    (``clauses``: its clauses in reading order)."""
    found = gaps(plan, clauses)
    if found:
        words = found.words
        raise UnreadableInstruction(f"could not place the word(s) {quoted_words(words)} in {quoted(text)}: the "
                                    f"reading {'; '.join(found.problems())}", words)


def text_gaps(plan: PhasePlan, text: str) -> Gaps:
    """:func:`gaps` of ``plan`` against ``text``, its clauses read as the rule decomposer reads them."""
    return gaps(plan, reading_order(text))
