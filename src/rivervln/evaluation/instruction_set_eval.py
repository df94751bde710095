"""``rivervln eval instructions FILE``: exact-match of the rule decomposer on a file of hand-written
instructions with their expected plans.

The file is JSON Lines, one instruction per line::

    {"id": "h001", "style": "terse", "family": "long", "instruction": "...",
     "goals": [["pass", "light_gate", {"color": "green"}], ["stop", null, {}]]}

``id`` (a string or an integer; the line number where there is none) names one case: two lines of one
id are refused, not counted twice. ``goals`` lists the stages in the order the boat does them,
``[phase, target, attributes]``; the plan they stand for is the paper's expansion (search → approach →
goal for each targeted stage, ``tasks.plan.steps_for_goal``). ``goals: null`` means the instruction must be refused
(:class:`~rivervln.language.UnreadableInstruction`). A line counts as exact when the decomposer's plan
equals the expected one (phases, targets, attributes), or when it refuses a line that must be refused.
``family`` and ``style`` (strings, at most 100 characters on one line, no "|"; absent: "") group the table.

Every line is checked before anything is counted: a line that is no JSON object, lacks ``instruction`` or
``goals``, gives a key twice in one object (JSON's last would win silently), holds NaN or Infinity, a whole
number of more than 100 digits or half a surrogate pair, or a field of another shape (``goals`` no list of
triples, a triple's phase no string, its attributes no object, ...) is an :class:`InstructionSetError`
naming the file, the line and the field, with the shape expected. ``--misses`` quotes each miss short
(:func:`instruction_set_misses`).
"""

from __future__ import annotations

import json
import re
import warnings
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from rivervln.errors import RiverVLNError
from rivervln.language import UnreadableInstruction, decompose
from rivervln.language.refusal import QUOTE_CHARS, clipped
from rivervln.tasks.plan import PHASES, TERMINAL_PHASES, Phase, PhasePlan, PlanFormatError, steps_for_goal
from rivervln.utils.bounded_read import read_bounded


class InstructionSetError(RiverVLNError, ValueError):
    """An instruction-set file is malformed (names the line and what is wrong)."""


@dataclass(frozen=True)
class Case:
    id: str
    family: str
    style: str
    instruction: str
    expected: PhasePlan | None  # None: must be refused


MAX_ID = 100  # characters of a case's id
PLAN_CHARS = 10 * QUOTE_CHARS  # of an expected or decomposed plan that --misses quotes


def _case_id(path, row: dict, n: int, ids: dict[str, int]) -> str:
    """A line's id: its ``id`` (a non-empty string or an integer), else its line number; one that an earlier
    line has (``ids``: id -> line) is an :class:`InstructionSetError`: the case would be counted twice."""
    value = row.get("id", n)
    if type(value) is not int and not (isinstance(value, str) and 0 < len(value) <= MAX_ID):
        got = f"{value[:40]!r}" if isinstance(value, str) else _json_kind(value)
        raise InstructionSetError(f"{path}, line {n}: id must be a string or an integer (at most {MAX_ID} "
                                  f"characters); got {got}")
    case_id = str(value)
    if case_id in ids:
        how = "" if "id" in row else " (its line number: it names none)"
        raise InstructionSetError(f"{path}, line {n}: id {case_id!r}{how} is also line {ids[case_id]}'s; give each "
                                  "case its own id (a case given twice would be counted twice)")
    ids[case_id] = n
    return case_id


def _lines(path: str | Path) -> list[str]:
    """The file's lines: UTF-8 text of a regular file within the JSON size cap; else InstructionSetError."""
    try:
        raw = read_bounded(path, InstructionSetError, "instruction set")
    except FileNotFoundError:
        raise InstructionSetError(f"{path}: no such instruction-set file") from None
    except OSError as exc:  # a folder, no permission
        raise InstructionSetError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise InstructionSetError(f"{path}, line {line}: not UTF-8 text (byte {exc.start}); an instruction set is "
                                  "JSON lines") from None
    return text.split("\n")  # JSON Lines' lines: not str.splitlines(), which also splits at U+2028, U+0085, ...


def _json_kind(value: object) -> str:
    if isinstance(value, _NotAValue):
        return value.kind
    return {bool: "a boolean", int: "a number", float: "a number", list: "a list", dict: "an object",
            type(None): "null", str: "a string"}.get(type(value), type(value).__name__)


def _refuse_lone_surrogates(path, n: int, row: object) -> None:
    """An :class:`InstructionSetError` naming the first string of the line's ``row`` (a key or a value, at
    any depth) that holds half a surrogate pair (JSON's ``"\\ud83c"`` alone): it is no text, and no report
    could print it (``--misses`` stopped at it with a UnicodeEncodeError)."""
    todo: list[tuple[str, object]] = [("", row)]
    while todo:
        where, value = todo.pop()
        if isinstance(value, dict):
            todo += [(f"{where}.{k}" if where else str(k), v) for k, v in reversed(value.items())]
            todo += [(f"{where} key", k) for k in value]
        elif isinstance(value, list):
            todo += [(f"{where}[{i}]", v) for i, v in reversed(list(enumerate(value)))]
        elif isinstance(value, str):
            at = next((i for i, ch in enumerate(value) if "\ud800" <= ch <= "\udfff"), None)
            if at is not None:
                name = where.encode("utf-8", "backslashreplace").decode()
                raise InstructionSetError(f"{path}, line {n}: {name or 'the line'} holds a lone surrogate "
                                          f"({value[at].encode('unicode_escape').decode()} at character {at}), "
                                          "half of a character's UTF-16 pair: write the character itself")


class _DuplicateKey(ValueError):
    def __init__(self, key: str):
        super().__init__(key)
        self.key = key


class _NotAValue:
    """What stands in a parsed line for a JSON value no field can hold (a whole number of more than
    :data:`MAX_DIGITS` digits, Python's NaN and infinities), so that the field it is in is named."""

    def __init__(self, kind: str):
        self.kind = kind

    def __repr__(self) -> str:
        return f"<{self.kind}>"


MAX_DIGITS = 100  # of a whole number in a line (Python refuses 4,300 digits with a raw ValueError)
GOALS_SHAPE = ("goals must be a list of [phase, target, attributes] triples, e.g. [[\"pass\", \"bridge\", "
               "{\"color\": \"red\"}], [\"stop\", null, {}]], or null where the instruction must be refused")


def _object(pairs: list[tuple[str, object]]) -> dict:
    keys = [k for k, _ in pairs]
    if len(set(keys)) < len(keys):
        raise _DuplicateKey(next(k for i, k in enumerate(keys) if k in keys[:i]))
    return dict(pairs)


def _whole(digits: str) -> int | _NotAValue:
    if len(digits.lstrip("-")) > MAX_DIGITS:
        return _NotAValue(f"a number of {len(digits.lstrip('-')):,} digits")
    return int(digits)


def _parse(path, n: int, line: str) -> dict:
    """The line's JSON object; a key given twice in one object (JSON's last would win silently), NaN or
    Infinity (no JSON), or a line that is no object: an :class:`InstructionSetError`."""
    try:
        row = json.loads(line, object_pairs_hook=_object, parse_int=_whole,
                         parse_constant=lambda name: _NotAValue(f"{name}, which is no JSON number"))
    except _DuplicateKey as exc:
        raise InstructionSetError(f"{path}, line {n}: the key {exc.key[:40]!r} is given twice in one object (the "
                                  "last would count silently); give each key once") from None
    except json.JSONDecodeError as exc:
        raise InstructionSetError(f"{path}, line {n}: not JSON ({exc.msg} at column {exc.colno}); each line is "
                                  "one JSON object") from None
    if type(row) is not dict:
        raise InstructionSetError(f"{path}, line {n}: a line must be a JSON object with instruction and goals; "
                                  f"got {_json_kind(row)}")
    return row


def _group(path, n: int, row: dict, key: str) -> str:
    """The line's ``family`` or ``style``: a string of at most :data:`MAX_ID` characters on one line, with
    no "|" (it names a row of the table), or "" where it has none."""
    value = row.get(key, "")
    if type(value) is not str or len(value) > MAX_ID or len(value.splitlines()) > 1 or "|" in value:
        got = _json_kind(value) if type(value) is not str else f"{value[:40]!r}"
        raise InstructionSetError(f"{path}, line {n}: {key} must be a string of at most {MAX_ID} characters on one "
                                  f"line, without '|' (it names a group of the table), or absent; got {got}")
    return value


def _expected(path, n: int, text: str, goals: object) -> PhasePlan | None:
    """The plan ``goals`` stand for (None: the instruction must be refused); a goals that is no list of
    [phase, target, attributes] triples, or whose phases, targets or attributes a plan cannot hold, is an
    :class:`InstructionSetError` naming the line and the goal."""
    if goals is None:
        return None
    if type(goals) is not list or not goals:
        got = "an empty list" if goals == [] else _json_kind(goals)
        raise InstructionSetError(f"{path}, line {n}: {GOALS_SHAPE}; got {got}")
    steps: list = []
    for i, goal in enumerate(goals):
        where = f"{path}, line {n}: goals[{i}]"
        if type(goal) is not list or len(goal) != 3:
            got = f"a list of {len(goal)}" if type(goal) is list else _json_kind(goal)
            raise InstructionSetError(f"{where} must be a [phase, target, attributes] triple (e.g. [\"pass\", "
                                      f"\"bridge\", {{}}] or [\"stop\", null, {{}}]); got {got}")
        phase, target, attrs = goal
        for what, value, ok, shape in (
                ("phase", phase, type(phase) is str, f"a string, one of {list(PHASES)}"),
                ("target", target, target is None or type(target) is str, "a category name (a string) or null"),
                ("attributes", attrs, type(attrs) is dict, 'an object ({} for none, {"color": "red"})')):
            if not ok:
                raise InstructionSetError(f"{where}: its {what} must be {shape}; got {_json_kind(value)}")
        own = steps_for_goal(phase, target, attrs)
        try:  # this goal's phases alone (with a stop after them where they end in none), so the goal is named
            tail = [] if own[-1].phase in TERMINAL_PHASES else steps_for_goal(Phase.STOP.value, None, {})
            PhasePlan.from_dict({"instruction": text, "phases": [s.to_dict() for s in own + tail]})
        except PlanFormatError as exc:
            raise InstructionSetError(f"{where}: {re.sub(r'^phase [0-9]+: ', '', str(exc))}") from None
        steps += own
    stops = [i for i, goal in enumerate(goals) if goal[0] in TERMINAL_PHASES]
    if stops[:1] != [len(goals) - 1]:
        said = (f"goals[{stops[0]}] ({goals[stops[0]][0]}) stops before the last goal" if stops else
                f"the last goal ({goals[-1][0]}) is no stop")
        raise InstructionSetError(f"{path}, line {n}: {said}: the last goal, and only it, is a stop (one of "
                                  f"{sorted(TERMINAL_PHASES)})")
    try:
        return PhasePlan.from_dict({"instruction": text, "phases": [s.to_dict() for s in steps]})
    except PlanFormatError as exc:  # each goal and the order were checked above: not expected
        raise InstructionSetError(f"{path}, line {n}: goals: {exc}") from None


def load_instruction_set(path: str | Path) -> list[Case]:
    """The cases of an instruction-set file; a malformed line, and an id an earlier line has, are an
    :class:`InstructionSetError` naming the line and the field."""
    cases: list[Case] = []
    ids: dict[str, int] = {}
    for n, line in enumerate(_lines(path), 1):
        if not line.strip():
            continue
        try:
            row = _parse(path, n, line)
            for key in ("instruction", "goals"):
                if key not in row:
                    shape = GOALS_SHAPE if key == "goals" else "instruction is the text to read, a JSON string"
                    raise InstructionSetError(f"{path}, line {n}: it has no {key}; {shape}")
            text = row["instruction"]
            if type(text) is not str:
                raise InstructionSetError(f"{path}, line {n}: instruction must be a JSON string; got "
                                          f"{_json_kind(text)}")
            _refuse_lone_surrogates(path, n, row)
            family, style = _group(path, n, row, "family"), _group(path, n, row, "style")
            expected = _expected(path, n, text, row["goals"])
        except RecursionError:
            raise InstructionSetError(f"{path}, line {n}: nested too deeply to read (no instruction set is)") from None
        cases.append(Case(_case_id(path, row, n, ids), family, style, text, expected))
    if not cases:
        raise InstructionSetError(f"{path} holds no instructions")
    return cases


def _goal_view(plan: PhasePlan | None) -> list | None:
    if plan is None:
        return None
    return [[s.phase, s.target, s.attributes] for s in plan.phases if s.phase not in (Phase.SEARCH, Phase.APPROACH)]


def evaluate_instruction_set(path: str | Path) -> dict:
    """Exact-match overall, per family and per style, and every miss with what came out."""
    total, exact = Counter(), Counter()
    misses, ignored = [], Counter()
    cases = load_instruction_set(path)
    for case in cases:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                got = decompose(case.instruction)
                error = None
            except UnreadableInstruction as exc:
                got, error = None, str(exc)
        for w in caught:
            for word in getattr(w.message, "words", ()):
                ignored[word] += 1
        ok = (got is None) if case.expected is None else (got is not None and got.to_dict() == case.expected.to_dict())
        for key in ("all", f"family:{case.family}", f"style:{case.style}"):
            total[key] += 1
            exact[key] += ok
        if not ok:
            misses.append({"id": case.id, "instruction": case.instruction, "expected": _goal_view(case.expected),
                           "got": _goal_view(got), "error": error})
    return {"path": str(path), "n": len(cases), "exact": exact["all"] / len(cases),
            "by": {k: (exact[k], total[k]) for k in sorted(total) if k != "all"}, "misses": misses,
            "ignored_words": dict(ignored.most_common())}


def instruction_set_misses(result: dict) -> list[str]:
    """Each miss as ``--misses`` prints it: its id, its instruction and what was expected and got, each quoted
    at most :data:`~rivervln.language.refusal.QUOTE_CHARS` characters (a plan ten times that), so a
    15-million-character instruction is not echoed whole."""
    return [f"\n{clipped(str(m['id']))}: {clipped(m['instruction'])}\n  expected "
            f"{clipped(str(m['expected']), PLAN_CHARS)}\n  got      "
            f"{clipped(str(m['got'] if m['error'] is None else m['error']), PLAN_CHARS)}" for m in result["misses"]]


def instruction_set_markdown(result: dict) -> str:
    lines = [f"{result['path']}: exact-match {result['exact']:.3f} ({result['n'] - len(result['misses'])} of "
             f"{result['n']})", "", "| group | exact | of |", "| --- | ---: | ---: |"]
    lines += [f"| {k} | {e} | {t} |" for k, (e, t) in result["by"].items()]
    return "\n".join(lines)
