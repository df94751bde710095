"""The rule decomposer: instruction text → phase plan, deterministic, no network.

1. Tag the clauses (:mod:`rivervln.language.tagging`): categories, colours, sides, ordinals, counts,
   action cues, relations, pronouns, forks, the boat itself. A clause that opens with "before" and
   holds a stage of its own ("Before you turn left, pass under the bridge") is read after the next
   clause; "X after Y" inside a clause is read Y, X.
2. Read each clause as at most one stage, with what earlier clauses left open (:class:`_Context`): a
   target sought or named ("until you see X", "at the red house,"), a bridge whose opening comes next
   ("The bridge ahead has three spans. Take the right one."), a sign's direction ("a sign pointing
   right. Go that way."), a fork named before its turn. An aside that restates the target just named
   ("the bridge, the yellow one", "(there is only one)", "-- it's the only black one --") adds to it
   and is no stage; one that points past it ("the green one after it", "the next one") is another.
   - a stop: bare, before a target, or near one; a later bare stop repeats it;
   - a turn: a side with a turn cue or at a named fork, at the sign if one is named;
   - a pass: an opening, a gate or a bridge; "go past X" passes any landmark X.
3. Build the plan by the paper's rule (search → approach → goal for each targeted stage) and check the
   order (one stop phase, last) and its completeness (:mod:`rivervln.language.completeness`): every
   landmark, colour, side, ordinal and count the text names is in exactly one stage, in the text's
   order, unless negated or scenery.

Plain words the vocabulary does not hold (letters a–z and apostrophes, accents stripped) are ignored and
listed in an :class:`IgnoredWords` warning. It refuses (:class:`UnreadableInstruction`, naming the words)
only what cannot be placed: a landmark that is none of the 16 categories after a landmark preposition, a
colour outside the seven, an action no boat does, a symbol, emoji or number it does not read ("🌉", "→",
"5th", "bridge 7", "iii": dropped, each would lose a stage or an ordinal), any other word that is not plain
("rеd" with a Cyrillic "е", "r̶e̶d̶", a control character: ignored, "the rеd bridge" was any bridge;
:mod:`rivervln.language.characters`), a stop before the last stage, an instruction with no stage at all, a
reading that leaves a word of the text unplaced (rather than guess a plan without it), or an instruction
longer than ``refusal.MAX_INSTRUCTION_CHARS`` (refused before it is tokenised).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

from rivervln.language.characters import oddity
from rivervln.language.completeness import check_complete
from rivervln.language.negation import check_negations
from rivervln.language.reading import clauses_of, names_another, negated, ordered
from rivervln.language.refusal import IgnoredWords, UnreadableInstruction, check_instruction, quoted, quoted_words
from rivervln.language.tagging import Clause, names_a_number
from rivervln.language.vocabulary import SIDE_AFTER_BRIDGE
from rivervln.tasks.plan import TERMINAL_PHASES, Phase, PhasePlan, PlanStep, steps_for_goal

PASSABLE = ("bridge_opening", "light_gate", "bridge")
BRIDGE_KEYS = ("color", "ordinal", "count")
SYMBOL_HINT = ("; the rules read no symbol, emoji or number but 1 to 4 (\"bridge 2\", \"2nd\", \"2 arches\"): "
               "write what it stands for in words")


def _odd_hint(words: list[str]) -> str:
    """Why the first few words that are not plain (:func:`~rivervln.language.characters.oddity`) cannot be
    read, or "" where all are."""
    odd = [(w, oddity(w)) for w in dict.fromkeys(words) if oddity(w)]
    if not odd:
        return ""
    said = "; ".join(f"{w[:20]!r} holds {why}" for w, why in odd[:2]) + ("; ..." if len(odd) > 2 else "")
    return f"; {said}: the rules read only words of the letters a-z (accents aside): retype it in plain letters"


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


@dataclass
class _Context:
    held: tuple[str, dict] | None = None  # a target sought or named, for "stop beside it" / "go under it"
    pending: tuple[str, dict] | None = None  # a bridge or gate sought but not yet passed ("until you see X")
    before: tuple[str, dict] | None = None  # "before reaching X," waiting for its stop
    sign: str | None = None  # a sign named before its turn: its direction, or "" when it gave none
    fork: bool = False  # a fork named before its turn
    last: str | None = None  # the last category named, for "the yellow one"
    denied: tuple[str, dict] | None = None  # the target of a negated clause, for "it" only
    held_at: int = -1  # the clause that named ``held``
    denied_at: int = -1  # the clause that named ``denied``


class _Reader:
    def __init__(self, text: str):
        self.text = text
        self.steps: list[PlanStep] = []
        self.ctx = _Context()
        self.stopped = False
        self.read_count = 0  # clauses read so far

    # -- emitting stages -------------------------------------------------------------------------
    def _emit(self, phase: str, target: str | None, attrs: dict) -> None:
        if self.stopped:
            raise UnreadableInstruction(f"impossible order: the instruction stops before its last stage: "
                                        f"{quoted(self.text)}", [])
        self._flush_pending()
        self.steps += steps_for_goal(phase, target, attrs)
        self.ctx.denied = None

    @property
    def _bridge(self) -> dict | None:
        """The attributes of a bridge sought and not yet passed, for "the one on the left"."""
        p = self.ctx.pending
        return p[1] if p is not None and p[0] == "bridge" else None

    def _flush_pending(self) -> None:
        pending, self.ctx.pending = self.ctx.pending, None
        if pending is not None:  # a bridge or gate sought and reached is passed
            self.steps += steps_for_goal(Phase.PASS, pending[0], pending[1])
            self.ctx.held = None

    def _stop(self, phase: str, target: str | None, attrs: dict) -> None:
        if self.stopped:
            if target is None:
                return  # "stop the boat and wait": one stop
            if self.steps[-1].target is None:
                self.steps.pop()  # "halt, then tie up beside the red dock": the second says where
                self.stopped = False
        if self.ctx.pending is not None and (target, attrs) == self.ctx.pending:
            self.ctx.pending = None  # "until you see the red gate, stop before it"
        self._emit(phase, target, attrs)
        self.stopped = True
        self.ctx.held = self.ctx.before = None

    def _pass(self, category: str, attrs: dict) -> None:
        last = self.steps[-1] if self.steps else None
        if category == "bridge_opening" and not any(k in attrs for k in BRIDGE_KEYS):
            if self._bridge is not None:
                attrs = {**self._bridge, **attrs}
                self.ctx.pending = None
            elif last is not None and last.phase == Phase.PASS and last.target == "bridge":
                attrs = {**last.attributes, **attrs}  # "Head for the blue bridge. Use its leftmost arch."
                del self.steps[-3:]
        self._emit(Phase.PASS, category, attrs)
        self.ctx.held = None

    def _turn(self, direction: str, at_sign: bool) -> None:
        last = self.steps[-1] if self.steps else None
        if last is not None and last.phase == Phase.MANEUVER and last.attributes["direction"] == direction \
                and not self.ctx.fork:  # "keep to the right and go into the right-hand branch": one turn
            if at_sign and last.target is None:
                self.steps[-1:] = steps_for_goal(Phase.MANEUVER, "direction_sign", {"direction": direction})
            self.ctx.sign, self.ctx.held = None, None
            return
        self._emit(Phase.MANEUVER, "direction_sign" if at_sign else None, {"direction": direction})
        self.ctx.sign, self.ctx.fork, self.ctx.held = None, False, None

    # -- reading one clause ----------------------------------------------------------------------
    def read(self, c: Clause) -> None:
        ctx = self.ctx
        if negated(c):  # "don't go right", "ignore the first bridge": no stage, but "it" may follow
            cats = c.values("cat")
            if cats:
                ctx.denied, ctx.last, ctx.denied_at = (cats[0], _attrs_for(c, cats[0])), cats[0], self.read_count
            return None
        if "fork" in c.tokens:
            ctx.fork = True
        if c.values("color") and not c.values("cat") and "ref:one" not in c.tokens and not c.has("act:"):
            return self._colour_after(c.values("color")[0])  # "..., blue in colour." / "its color is black"
        stop, turn = c.has("act:stop"), c.has("act:turn")
        cats = c.values("cat")
        category = cats[0] if cats else None
        sides = c.values("side")
        lr = [s for s in sides if s in ("left", "right")]
        if category is None and "ref:one" in c.tokens and ctx.last is not None:
            acts = [t for t in c.tokens if t.startswith("act:") and t != "act:seek"]
            if not (sides or c.values("color") or c.values("ord") or c.values("count") or acts or names_another(c)):
                return None  # "the one my husband used to paint": the same object again
            aside = {k: v for k, v in _attrs_for(c, ctx.last).items() if k in BRIDGE_KEYS}
            if not (sides or acts or names_another(c)) and self._restates(ctx.last, aside):
                return None  # "under the bridge (the red one)", "the yellow bridge (is only one yellow)"
            category = "bridge_opening" if ctx.last == "bridge" and sides else ctx.last
        if c.opens_with == "after" and len(cats) > 1 and self.steps and cats[0] == self.steps[-1].target:
            cats = cats[1:]  # "After the gate comes the four-arched bridge": the gate is behind
            category = cats[0]
        if category is not None:
            ctx.last = category
        if stop:
            return self._read_stop(c, category)
        if category == "direction_sign" and lr and ctx.fork and not turn:
            return self._turn(lr[0], True)  # "at the fork where the arrow board shows right"
        if category == "direction_sign" and (not turn or not lr):
            return self._read_sign(lr)
        scenery = "bank" in c.tokens and not (turn or ctx.fork or "ref:one" in c.tokens)  # "by the right shore"
        turn_context = turn or ctx.fork or ctx.sign is not None or category == "direction_sign"
        if category is None and sides and self._side_of_last_bridge(c):
            return self._pass("bridge_opening", _attrs_for(c, "bridge_opening"))  # "..., on its left side."
        if category in (None, "direction_sign") and lr and not scenery and (turn_context
                                                                            or not self._opening_context(c)):
            return self._turn(lr[0], category == "direction_sign" or ctx.sign is not None or self._sign_held())
        if category is None and sides and not scenery and self._opening_context(c):
            return self._pass("bridge_opening", _attrs_for(c, "bridge_opening"))
        if category is None and (turn or c.has("act:pass")) and ctx.sign:
            return self._turn(ctx.sign, True)  # "a sign pointing right. Go that way."
        if category in PASSABLE:
            return self._read_passable(c, category)
        if category is not None:
            if c.has("act:passby"):
                return self._pass(category, _attrs_for(c, category))
            attrs = _attrs_for(c, category)
            if "before" in c.values("rel"):
                ctx.before = (category, attrs)
            else:
                ctx.held, ctx.held_at = (category, attrs), self.read_count if c.has("act:seek") else -1
            return None
        if c.has("ref:it") and c.has("act:pass") and ctx.pending is not None:
            return self._flush_pending()  # "You come to the red bridge. Go under it."
        if c.has("ref:it") and c.has("act:pass") and ctx.denied is not None:
            return self._pass(*ctx.denied)  # "Do not stop before the bridge; go under it"
        if c.has("ref:it") and c.has("act:passby") and ctx.held is not None:
            return self._pass(*ctx.held)  # "Continue until the lighthouse comes into view, go past it"
        return None  # movement with no constraint: "follow the river", "keep going"

    def _colour_after(self, color: str) -> None:
        """A colour said in a clause of its own belongs to the target just named, if it has none."""
        self._aside_after({"color": color})

    def _aside_after(self, attrs: dict) -> None:
        """A colour said on its own ("..., blue in colour") belongs to the target just named (sought, held
        or passed), if that has none."""
        ctx = self.ctx
        for ref in ("pending", "held"):
            t = getattr(ctx, ref)
            if t is not None and not attrs.keys() & t[1].keys():
                setattr(ctx, ref, (t[0], {**t[1], **attrs}))
                return
        if self.steps and self.steps[-1].target is not None and not attrs.keys() & self.steps[-1].attributes.keys():
            last = self.steps[-1]
            self.steps[-3:] = steps_for_goal(last.phase, last.target, {**last.attributes, **attrs})

    def _restates(self, category: str, attrs: dict) -> bool:
        """``attrs`` restate the target just named (refused, sought, held or passed: of ``category``, with no
        other value for any of them): it takes those it lacks ("the bridge, the yellow one") and no stage
        is read ("the black bridge -- the only black one --"). False where they name another ("the red
        gate, then the yellow one")."""
        ctx, last = self.ctx, (self.steps[-1] if self.steps else None)
        named = [(r, getattr(ctx, r)) for r in ("pending", "held") if getattr(ctx, r) is not None]
        named = [("denied", ctx.denied)] if ctx.denied is not None and ctx.denied_at == self.read_count - 1 else named
        named += [("step", (last.target, last.attributes))] if last is not None else []
        if not named:
            return False
        ref, (target, held) = named[0]
        if target != category or any(held.get(k, v) != v for k, v in attrs.items()):
            return False
        more = {k: v for k, v in attrs.items() if k not in held}
        if ref != "step":
            setattr(ctx, ref, (target, {**held, **more}))
        elif more:
            self.steps[-3:] = steps_for_goal(last.phase, target, {**held, **more})
        return True

    def _sign_held(self) -> bool:
        return self.ctx.held is not None and self.ctx.held[0] == "direction_sign"

    def _side_of_last_bridge(self, c: Clause) -> bool:
        """A clause of its own that gives the side of the bridge just passed: "its" side ("..., on its left
        side") or one taken through ("..., using the middle one")."""
        last = self.steps[-1] if self.steps else None
        if last is None or last.phase != Phase.PASS or last.target != "bridge" or self._bridge is not None:
            return False
        words = c.text.split()
        if len(c.tokens) == 1 and c.has("side:") and c.side_after(0, ("on", "by", "via", "using", "along")):
            return True  # "Go under the bridge, on the left, and stop."
        return any(t.startswith("side:") and (c.side_after(k, SIDE_AFTER_BRIDGE) and words[c.spans[k][0] - 1] == "its"
                                              or c.side_after(k, ("using", "via", "through"))
                                              or _names_a_side(words, c.spans[k]) and not c.has("act:turn")
                                              and not self.ctx.fork)
                   for k, t in enumerate(c.tokens))

    def _opening_context(self, c: Clause) -> bool:
        last = self.steps[-1] if self.steps else None
        return ("ref:one" in c.tokens or self._bridge is not None
                or (last is not None and last.phase == Phase.PASS and last.target == "bridge"
                    and c.has("act:pass") and not c.has("act:turn")))

    def _read_sign(self, lr: list[str]) -> None:
        last = self.steps[-1] if self.steps else None
        if last is not None and last.phase == Phase.MANEUVER and last.target is None and \
                (not lr or lr[0] == last.attributes["direction"]):
            self.steps[-1:] = steps_for_goal(Phase.MANEUVER, "direction_sign", dict(last.attributes))  # "(arrow: left)"
            return
        self.ctx.sign = lr[0] if lr else ""
        self.ctx.held = ("direction_sign", {})

    def _read_stop(self, c: Clause, category: str | None) -> None:
        ctx = self.ctx
        rels = c.values("rel")
        rel = "before" if "before" in rels else next(iter(rels), None)
        target = (category, _attrs_for(c, category)) if category else None
        if target is None and (c.has("ref:it") or rel is not None or c.text.startswith("where ")):
            target = next((t for t in (ctx.held, ctx.pending, ctx.denied) if t is not None), None)
        if target is None and ctx.held is not None and ctx.held_at == self.read_count - 1 \
                and ctx.held[0] != "direction_sign":
            target = ctx.held  # "keep going until you reach the red dock, then tie up": at it
        if target is None and ctx.before is not None:  # "before reaching X, stop" / "..., stop beside it"
            target, rel = ctx.before, rel or "before"
        if target is None:
            self._stop(Phase.STOP, None, {})
        else:
            self._stop(Phase.STOP_BEFORE if rel == "before" else Phase.STOP_NEAR, target[0], target[1])

    def _read_passable(self, c: Clause, category: str) -> None:
        ctx = self.ctx
        cat = "bridge_opening" if "bridge_opening" in c.values("cat") or _side_after_bridge(c) else category
        if "before" in c.values("rel"):
            ctx.before = (cat, _attrs_for(c, cat))
            return
        attrs = _attrs_for(c, cat)
        acted = c.has("act:pass") or c.has("act:passby") or c.has("act:turn")
        if cat == "bridge_opening" and not c.values("side") and not acted:
            if self._bridge is not None and "count" in attrs:  # "It has three arches."
                ctx.pending = ("bridge", {**self._bridge, "count": attrs["count"]})
            return
        last = self.steps[-1] if self.steps else None
        if cat == "bridge" and not acted and last is not None and last.target == "bridge_opening" \
                and not any(k in last.attributes for k in BRIDGE_KEYS):
            merged = {**last.attributes, **attrs}  # "Leftmost arch, red bridge."
            self.steps[-3:] = steps_for_goal(Phase.PASS, "bridge_opening", merged)
            return
        if cat in ("bridge", "light_gate") and c.has("act:seek") and not c.has("act:passby") and not _crosses(c):
            self._flush_pending()
            ctx.pending = (cat, attrs)  # "until you come to the bridge with two arches"
            ctx.held = None
            return
        self._pass(cat, attrs)


def _side_after_bridge(c: Clause) -> bool:
    """A side said after the bridge it belongs to ("under the bridge on its left side", "... using the
    middle one"): the bridge's opening."""
    first = next((k for k, t in enumerate(c.tokens) if t == "cat:bridge"), None)
    return first is not None and any(t.startswith("side:") and c.side_after(k, SIDE_AFTER_BRIDGE)
                                     for k, t in enumerate(c.tokens) if k > first)


def _names_a_side(words: list[str], span: tuple[int, int]) -> bool:
    """"left side", "right-hand side", "the starboard side": a side as a place, not a way to turn."""
    return words[span[1] - 1] == "side" or words[span[1]:span[1] + 1] == ["side"]


def _crosses(c: Clause) -> bool:
    return any(w in c.text.split() for w in ("under", "through", "beneath", "below", "underneath", "between"))


def read_plan(text: str) -> PhasePlan:
    if not check_instruction(text).strip():
        raise UnreadableInstruction("the instruction is empty", [])
    clauses = clauses_of(text)
    unplaceable = [w for c in clauses for w in c.unplaceable]
    if unplaceable:
        hint = SYMBOL_HINT if any(names_a_number(w) for w in unplaceable) else ""
        hint += _odd_hint(unplaceable)
        raise UnreadableInstruction(f"could not place the word(s) {quoted_words(unplaceable)} in {quoted(text)}"
                                    f"{hint}", unplaceable)
    check_negations(text)  # what the text negates or excludes is never read as asked for
    ignored = [w for c in clauses for w in c.unknown]
    reader = _Reader(text)
    in_order = ordered(clauses)
    for c in in_order:
        reader.read(c)
        reader.read_count += 1
    steps, ctx = reader.steps, reader.ctx
    if not reader.stopped:
        reader._flush_pending()
        if ctx.held is not None and ctx.held[0] not in PASSABLE + ("direction_sign",):
            steps += steps_for_goal(Phase.STOP_NEAR, ctx.held[0], ctx.held[1])  # "head for the red dock."
        elif ctx.before is not None:
            steps += steps_for_goal(Phase.STOP_BEFORE, ctx.before[0], ctx.before[1])
        elif not steps:
            words = ignored or [text]
            raise UnreadableInstruction(f"found no stage to do in {quoted(text)}; could not place "
                                        f"{quoted_words(words)}", words)
        else:
            steps.append(PlanStep(Phase.STOP, None, {}))
    terminal = [i for i, s in enumerate(steps) if s.phase in TERMINAL_PHASES]
    if terminal != [len(steps) - 1]:
        raise UnreadableInstruction(f"impossible order: the instruction stops before its last stage: "
                                    f"{quoted(text)}", [])
    plan = PhasePlan(text, tuple(steps))
    plan.validate()
    check_complete(plan, in_order, text)  # every landmark, colour, side, ordinal and count is in one stage
    if ignored:
        warnings.warn(IgnoredWords(f"ignored {len(ignored)} word(s) with no navigation meaning: "
                                   f"{quoted_words(ignored)}", ignored), stacklevel=3)
    return plan


__all__ = ["IgnoredWords", "UnreadableInstruction", "read_plan"]
