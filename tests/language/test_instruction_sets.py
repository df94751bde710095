"""The hand-written instruction sets (tests/language/data): two development sets the vocabulary was
tuned on, and the held-out set written apart from them and never used to tune (its misses were never
read); issue 36's fresh set, read once before the classes of its misses were fixed."""

import json
import re
from pathlib import Path

import pytest
from click.testing import CliRunner

from rivervln.cli import main
from rivervln.evaluation.instruction_set_eval import (
    InstructionSetError,
    evaluate_instruction_set,
    load_instruction_set,
)

DATA = Path(__file__).parent / "data"


def test_sets_are_large_cover_every_family_and_hold_valid_plans():
    for name, size in (("handwritten_dev.jsonl", 100), ("handwritten_dev2.jsonl", 150),
                       ("handwritten_heldout.jsonl", 150)):
        cases = load_instruction_set(DATA / name)
        assert len(cases) >= size
        families = {c.family for c in cases}
        assert {"long", "bridge", "left", "right", "l-turn", "r-turn", "refuse"} <= families
        assert all((c.expected is None) == (c.family == "refuse") for c in cases)


@pytest.mark.parametrize("name, bar", [("handwritten_dev.jsonl", 0.95), ("handwritten_dev2.jsonl", 0.95),
                                       ("handwritten_heldout.jsonl", 0.90), ("handwritten_fresh36.jsonl", 0.95)])
def test_exact_match_on_hand_written_instructions(name, bar):
    result = evaluate_instruction_set(DATA / name)
    assert result["exact"] >= bar, [m["id"] for m in result["misses"]]


@pytest.mark.parametrize("name", ["handwritten_dev.jsonl", "handwritten_dev2.jsonl", "handwritten_fresh36.jsonl"])
def test_no_miss_is_a_plan_that_looks_valid(name):
    """Where the reader misses a line of these sets, it refuses (naming the words); it never returns a plan."""
    result = evaluate_instruction_set(DATA / name)
    assert [m["id"] for m in result["misses"] if m["got"] is not None] == []


def test_a_malformed_set_is_a_named_error(tmp_path):
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"instruction": "Halt.", "goals": [["stop", null, {}]]}\n'
                   '{"instruction": "Halt.", "goals": [["teleport", null, {}]]}\n')
    with pytest.raises(InstructionSetError, match="line 2"):
        load_instruction_set(bad)


def test_cli_reports_exact_match_and_misses(tmp_path):
    f = tmp_path / "set.jsonl"
    f.write_text('{"id": "a", "family": "bridge", "instruction": "Go under the red bridge and halt.", '
                 '"goals": [["pass", "bridge", {"color": "red"}], ["stop", null, {}]]}\n'
                 '{"id": "b", "family": "bridge", "instruction": "Go under the red bridge and halt.", '
                 '"goals": [["pass", "bridge", {"color": "blue"}], ["stop", null, {}]]}\n')
    res = CliRunner().invoke(main, ["eval", "instructions", str(f), "--misses"])
    assert res.exit_code == 0, res.output
    assert "exact-match 0.500 (1 of 2)" in res.output and "\nb: Go under" in res.output


def _line(id_=None, text="Go under the red bridge and halt."):
    row = {"instruction": text, "goals": [["pass", "bridge", {"color": "red"}], ["stop", None, {}]]}
    return json.dumps(row | ({} if id_ is None else {"id": id_}))


@pytest.mark.parametrize("lines, said", [
    ([_line("a"), _line("b", "Halt."), _line("a", "Stop here.")], "line 3: id 'a' is also line 1's"),
    ([_line(1), _line("1", "Halt.")], "line 2: id '1' is also line 1's"),
    ([_line("2"), _line(None, "Halt.")], "line 2: id '2' (its line number: it names none) is also line 1's"),
    ([_line("a"), _line(None, "Halt."), _line(2, "Stop.")], "line 3: id '2' is also line 2's"),
    ([_line(["a"])], "line 1: id must be a string or an integer"),
    ([_line(True)], "line 1: id must be a string or an integer"),
    ([_line("")], "line 1: id must be a string or an integer"),
])
def test_a_set_that_holds_one_case_twice_is_refused_not_counted_twice(tmp_path, lines, said):
    f = tmp_path / "set.jsonl"
    f.write_text("\n".join(lines) + "\n")
    with pytest.raises(InstructionSetError, match=re.escape(said)):
        load_instruction_set(f)
    res = CliRunner().invoke(main, ["eval", "instructions", str(f)])
    assert res.exit_code == 1 and res.output.startswith("Error: InstructionSetError: ") and \
        len(res.output.strip().splitlines()) == 1, res.output


def test_a_line_separator_inside_a_json_string_does_not_split_the_line(tmp_path):
    """JSON Lines' lines end at "\\n" only: U+2028, U+2029, U+0085, U+000B, U+000C, U+001C-U+001E inside a
    string were line ends of str.splitlines() (a JSONDecodeError on a valid file)."""
    rows = [{"id": f"s{k}", "instruction": f"Go under the red bridge{sep}and halt.",
             "goals": [["pass", "bridge", {"color": "red"}], ["stop", None, {}]]}
            for k, sep in enumerate("\u2028\u2029\x85\x1c\x1d\x1e")]
    f = tmp_path / "set.jsonl"
    f.write_text("\r\n".join(json.dumps(r, ensure_ascii=False) for r in rows) + "\r\n", encoding="utf-8")
    cases = load_instruction_set(f)
    assert [c.id for c in cases] == [r["id"] for r in rows]
    assert [c.instruction for c in cases] == [r["instruction"] for r in rows]
    res = CliRunner().invoke(main, ["eval", "instructions", str(f)])
    assert res.exit_code == 0 and "(6 of 6)" in res.output, res.output


@pytest.mark.parametrize("instruction, kind", [(5, "a number"), (2.5, "a number"), (["Halt."], "a list"),
                                               (None, "null"), ({"text": "Halt."}, "an object"), (True, "a boolean")])
@pytest.mark.parametrize("goals", [None, [["stop", None, {}]]])
def test_an_instruction_that_is_no_string_is_a_named_error(tmp_path, instruction, kind, goals):
    f = tmp_path / "set.jsonl"
    bad = json.dumps({"id": "b", "instruction": instruction, "goals": goals})
    f.write_text(_line("a", "Halt.") + "\n" + bad + "\n")
    said = f"{f}, line 2: instruction must be a JSON string; got {kind}"
    with pytest.raises(InstructionSetError, match=re.escape(said)):
        load_instruction_set(f)  # a null instruction that must be refused was counted as an exact refusal
    res = CliRunner().invoke(main, ["eval", "instructions", str(f), "--misses"])
    assert res.exit_code == 1 and res.output == f"Error: InstructionSetError: {said}\n", res.output


@pytest.mark.parametrize("field, row", [
    ("instruction", {"id": "a", "instruction": "Go under the \ud83c bridge.", "goals": None}),
    ("instruction", {"id": "a", "instruction": "Go under the bridge \udc00.", "goals": [["stop", None, {}]]}),
    ("id", {"id": "a\ud83c", "instruction": "Halt.", "goals": [["stop", None, {}]]}),
    ("family", {"id": "a", "family": "\udfff", "instruction": "Halt.", "goals": [["stop", None, {}]]}),
    ("notes[0]", {"id": "a", "notes": ["\ud800"], "instruction": "Halt.", "goals": [["stop", None, {}]]}),
])
def test_a_lone_surrogate_is_refused_when_the_set_is_read(tmp_path, field, row):
    """--misses stopped mid-write with a UnicodeEncodeError on one; now the line is refused, naming it."""
    f = tmp_path / "set.jsonl"
    f.write_text(json.dumps(row) + "\n")  # JSON's escape: the file itself is plain ASCII
    with pytest.raises(InstructionSetError, match=re.escape(f"line 1: {field} holds a lone surrogate")):
        load_instruction_set(f)
    res = CliRunner().invoke(main, ["eval", "instructions", str(f), "--misses"])
    assert res.exit_code == 1 and res.output.startswith("Error: InstructionSetError: ") and \
        len(res.output.strip().splitlines()) == 1, res.output


def test_a_surrogate_pair_is_text(tmp_path):
    f = tmp_path / "set.jsonl"
    f.write_text('{"id": "a", "instruction": "Pass under the \\ud83c\\udf09, then stop.", "goals": null}\n')
    assert load_instruction_set(f)[0].instruction == "Pass under the 🌉, then stop."
    res = CliRunner().invoke(main, ["eval", "instructions", str(f), "--misses"])
    assert res.exit_code == 0 and "(1 of 1)" in res.output, res.output  # refused, as the line says it must be


def _refused(tmp_path, text: str, said: str) -> None:
    """``text`` as a set's second line is an InstructionSetError saying ``said``, one line on the CLI."""
    f = tmp_path / "set.jsonl"
    f.write_text(_line("a", "Halt.") + "\n" + text + "\n", encoding="utf-8")
    with pytest.raises(InstructionSetError, match=re.escape(f"{f}, line 2: {said}")):
        load_instruction_set(f)
    res = CliRunner().invoke(main, ["eval", "instructions", str(f), "--misses"])
    assert res.exit_code == 1 and res.output.startswith(f"Error: InstructionSetError: {f}, line 2: ") and \
        len(res.output.strip().splitlines()) == 1, res.output


@pytest.mark.parametrize("field, value, kind", [("family", 7, "a number"), ("style", {"a": 1}, "an object"),
                                                ("family", ["bridge"], "a list"), ("style", True, "a boolean"),
                                                ("family", None, "null"), ("style", "x" * 101, repr("x" * 40)),
                                                ("family", "a\nb", "'a\\nb'"), ("family", "a|b", "'a|b'")])
def test_a_family_or_style_that_is_no_short_string_is_refused(tmp_path, field, value, kind):
    """They were put in the table's group names as they came (7 as "family:7", an object as its repr)."""
    row = {"id": "b", field: value, "instruction": "Halt.", "goals": [["stop", None, {}]]}
    _refused(tmp_path, json.dumps(row), f"{field} must be a string of at most 100 characters on one line, "
                                        f"without '|' (it names a group of the table), or absent; got {kind}")


@pytest.mark.parametrize("text, key", [
    ('{"id": "a2", "id": "b", "instruction": "Halt.", "goals": [["stop", null, {}]]}', "id"),
    ('{"id": "b", "instruction": "Go under the red bridge.", "instruction": "Halt.", "goals": null}', "instruction"),
    ('{"id": "b", "instruction": "Halt.", "goals": [["stop", null, {}]], "goals": null}', "goals"),
    ('{"id": "b", "instruction": "Halt.", "goals": [["stop-near-target", "dock", {"color": "red", "color": "blue"}]]}',
     "color"),
])
def test_a_key_given_twice_in_a_line_is_refused_not_last_wins(tmp_path, text, key):
    _refused(tmp_path, text, f"the key {key!r} is given twice in one object (the last would count silently)")


TRIPLES = ("goals must be a list of [phase, target, attributes] triples, e.g. [[\"pass\", \"bridge\", "
           "{\"color\": \"red\"}], [\"stop\", null, {}]], or null where the instruction must be refused; got ")
TRIPLE = "must be a [phase, target, attributes] triple (e.g. [\"pass\", \"bridge\", {}] or [\"stop\", null, {}]); got "
HUGE = "1" + "0" * 4999


@pytest.mark.parametrize("goals, said", [
    ('"abc"', TRIPLES + "a string"),  # was three goals of one letter each, refused with a raw PlanFormatError
    ("5", TRIPLES + "a number"),  # TypeError: 'int' object is not iterable
    ('{"stop": null}', TRIPLES + "an object"),
    ("[]", TRIPLES + "an empty list"),
    ("NaN", TRIPLES + "NaN, which is no JSON number"),
    ("Infinity", TRIPLES + "Infinity, which is no JSON number"),
    (HUGE, TRIPLES + "a number of 5,000 digits"),  # ValueError: Exceeds the limit (4300 digits)
    ('["abc", "xyz"]', "goals[0] " + TRIPLE + "a string"),
    ('[["stop", null]]', "goals[0] " + TRIPLE + "a list of 2"),
    ('[["pass", "bridge", {}], 5]', "goals[1] " + TRIPLE + "a number"),
    ('[[5, null, {}]]', "goals[0]: its phase must be a string, one of ['search', "),
    ('[["stop", ["dock"], {}]]', "goals[0]: its target must be a category name (a string) or null; got a list"),
    ('[["stop", null, "red"]]',
     "goals[0]: its attributes must be an object ({} for none, {\"color\": \"red\"}); got a string"),
    ('[["stop", null, []]]', "goals[0]: its attributes must be an object"),  # was read as no attributes
    ('[["pass", "castle", {}], ["stop", null, {}]]', "goals[0]: target 'castle' is not one of the 16 categories"),
    (f'[["pass", "bridge", {{}}], ["pass", "bridge", {{"ordinal": {HUGE}}}], ["stop", null, {{}}]]',
     "goals[1]: ordinal must be a whole number in [1, 100], got <a number of 5,000 digits>"),
    ('[["pass", "bridge", {"ordinal": NaN}], ["stop", null, {}]]',
     "goals[0]: ordinal must be a whole number in [1, 100], got <NaN"),
    ('[["stop", null, {}], ["pass", "bridge", {}]]',
     "goals[0] (stop) stops before the last goal: the last goal, and only it, is a stop"),
    ('[["pass", "bridge", {}]]', "the last goal (pass) is no stop"),
])
def test_malformed_goals_are_named_with_the_shape_expected(tmp_path, goals, said):
    _refused(tmp_path, '{"id": "b", "instruction": "Halt.", "goals": ' + goals + "}", said)


@pytest.mark.parametrize("text, said", [
    ('{"id": "b", "instruction": "Halt."}', "it has no goals; " + TRIPLES[:-6]),  # KeyError: 'goals'
    ('{"id": "b", "goals": null}', "it has no instruction; instruction is the text to read, a JSON string"),
    ("[1, 2, 3]", "a line must be a JSON object with instruction and goals; got a list"),
    ('"hello"', "a line must be a JSON object with instruction and goals; got a string"),
    ("null", "a line must be a JSON object with instruction and goals; got null"),
    (f'{{"id": {HUGE}, "instruction": "Halt.", "goals": null}}', "id must be a string or an integer (at most 100 "
                                                                  "characters); got a number of 5,000 digits"),
    ('{"id": "b", "instruction": "Halt.", "goals": [[',
     "not JSON (Expecting value at column 48); each line is one JSON"),
])
def test_a_line_that_is_no_case_is_named_with_the_shape_expected(tmp_path, text, said):
    _refused(tmp_path, text, said)


def test_misses_quote_a_long_instruction_short(tmp_path):
    """--misses echoed a 15-million-character instruction whole (and an id's escape sequence raw)."""
    long = "Go under the red bridge and halt. " * 450_000  # 15.3 million characters
    f = tmp_path / "set.jsonl"
    rows = [{"id": "a\x1b[2J", "instruction": long, "goals": [["stop", None, {}]]},
            {"id": "b", "instruction": "Halt.\nNow.", "goals": [["pass", "bridge", {}], ["stop", None, {}]]}]
    f.write_text("\n".join(json.dumps(r) for r in rows))
    res = CliRunner().invoke(main, ["eval", "instructions", str(f), "--misses"])
    assert res.exit_code == 0 and "exact-match 0.000 (0 of 2)" in res.output, res.output[:2000]
    assert len(res.output) < 2_000, len(res.output)
    assert f"a\\x1b[2J: {long[:160]}... (15,300,000 characters in all)\n" in res.output and "\x1b" not in res.output
    assert "b: Halt.\\nNow.\n  expected [['pass', 'bridge', {}], ['stop', None, {}]]\n  got      [['stop', None, {}]]" \
        in res.output
