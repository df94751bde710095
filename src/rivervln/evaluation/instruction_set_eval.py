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
"""

from __future__ import annotations

import json
import warnings
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from rivervln.errors import RiverVLNError
from rivervln.language import UnreadableInstruction, decompose
from rivervln.tasks.plan import Phase, PhasePlan, PlanFormatError, steps_for_goal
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


def _case_id(path, row: dict, n: int, ids: dict[str, int]) -> str:
    """A line's id: its ``id`` (a non-empty string or an integer), else its line number; one that an earlier
    line has (``ids``: id -> line) is an :class:`InstructionSetError`: the case would be counted twice."""
    value = row.get("id", n)
    if type(value) is not int and not (isinstance(value, str) and 0 < len(value) <= MAX_ID):
        raise InstructionSetError(f"{path}, line {n}: id must be a string or an integer (at most {MAX_ID} "
                                  f"characters); got {str(value)[:40]!r}")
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
    return {bool: "a boolean", int: "a number", float: "a number", list: "a list", dict: "an object",
            type(None): "null"}.get(type(value), type(value).__name__)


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


def load_instruction_set(path: str | Path) -> list[Case]:
    """The cases of an instruction-set file; a malformed line, and an id an earlier line has, are an
    :class:`InstructionSetError` naming the line."""
    cases: list[Case] = []
    ids: dict[str, int] = {}
    for n, line in enumerate(_lines(path), 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
            text = row["instruction"]
            goals = row["goals"]
            if type(text) is not str:
                raise InstructionSetError(f"{path}, line {n}: instruction must be a JSON string; got "
                                          f"{_json_kind(text)}")
            _refuse_lone_surrogates(path, n, row)
            expected = None
            if goals is not None:
                steps = [s for phase, target, attrs in goals for s in steps_for_goal(phase, target, attrs)]
                expected = PhasePlan.from_dict({"instruction": text, "phases": [s.to_dict() for s in steps]})
            family, style = str(row.get("family", "")), str(row.get("style", ""))
        except InstructionSetError:
            raise
        except RecursionError:
            raise InstructionSetError(f"{path}, line {n}: nested too deeply to read (no instruction set is)") from None
        except (ValueError, KeyError, TypeError, PlanFormatError) as exc:
            raise InstructionSetError(f"{path}, line {n}: {type(exc).__name__}: {exc}") from None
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


def instruction_set_markdown(result: dict) -> str:
    lines = [f"{result['path']}: exact-match {result['exact']:.3f} ({result['n'] - len(result['misses'])} of "
             f"{result['n']})", "", "| group | exact | of |", "| --- | ---: | ---: |"]
    lines += [f"| {k} | {e} | {t} |" for k, (e, t) in result["by"].items()]
    return "\n".join(lines)
