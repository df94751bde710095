"""scripts/collect_tables.py: docs/results.md's tables and issue 32's verdicts from a make_tables.sh folder."""

import copy
import importlib.util
import json
from pathlib import Path

import pytest
from report_helpers import make_run

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def collect_tables():
    spec = importlib.util.spec_from_file_location("collect_tables", ROOT / "scripts" / "collect_tables.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def real_rows(tmp_path_factory) -> list[dict]:
    run = make_run(tmp_path_factory.mktemp("run") / "run", ["straight", "always-left"])
    return json.loads((run / "eval_info.json").read_text())["per_episode"]


def _info(rows: list[dict], successes: dict[str, list[bool]]) -> dict:
    """An eval_info of left/right rows: each method's trials the given successes (copies of a real row)."""
    per_episode = []
    for method, outcomes in successes.items():
        for i, ok in enumerate(outcomes):
            row = copy.deepcopy(rows[0]) | {"method": method, "success": ok, "group": ("left", "right")[i % 2],
                                            "episode_id": f"{method}-{i}"}
            per_episode.append(row)
    return {"per_episode": per_episode, "aggregated": {m: {} for m in successes}}


def test_real_runs_give_the_bench_and_table_iii_and_name_what_is_missing(collect_tables, tmp_path):
    make_run(tmp_path / "seed0" / "val", ["straight", "always-left"])
    make_run(tmp_path / "seed0" / "table3", ["always-left", "expert"])  # always-left: the Val run's rows count
    text = collect_tables.collect(tmp_path)
    assert "SR per task and method, seed 0" in text and "| Always-left (floor) |" in text
    table3 = text.split("## Table III (left/right)")[1].split("##")[0]
    rows = [line for line in table3.splitlines()[4:] if line.startswith("| ")]  # after the title and header
    assert [r.split(" | ")[0] for r in rows] == ["| Straight (floor)", "| Always-left (floor)", "| Expert (ceiling)"]
    assert "SR, seed 0 (95 %, trials)" in table3 and all(", 1) |" in r for r in rows)  # one trial each, not two
    assert "(no run of it under seed*/val)" in text  # no PGT-NAV in this run
    assert "- seed 0: no PGT-NAV row; the Table III targets are not measured" in text
    assert "- Table I: no table1.json; not measured" in text


def test_table_iii_lead_and_ablations(collect_tables, real_rows):
    info = _info(real_rows, {"pgt-nav": [True] * 4, "gnm-style": [False] * 4, "vint-style": [True, False, False, False],
                             "no-phase": [True, True, False, False], "no-temporal": [False] * 4,
                             "no-grounding": [True] * 4})
    (line,) = collect_tables.table3_targets({1: info})
    assert "PGT-NAV 1.000" in line and "GNM-style +1.000" in line and "ViNT-style +0.750" in line
    assert "at or above it: w/o Grounding" in line and line.endswith("missed")
    info = _info(real_rows, {"pgt-nav": [True] * 4, "gnm-style": [True, True, False, False],
                             "vint-style": [False] * 4, "no-phase": [False] * 4, "no-temporal": [False] * 4,
                             "no-grounding": [False] * 4})
    (line,) = collect_tables.table3_targets({1: info})
    assert "GNM-style +0.500" in line and line.endswith("met")
    cell = collect_tables.sr_cell(collect_tables.left_right(info, "gnm-style"))
    assert cell == "0.500 (0.15–0.85, 4)"  # Wilson 95 % of 2 of 4


def test_table_i_and_shuffle_verdicts(collect_tables):
    rows = {m: {"rec_ade": r} for m, r in (("gnm-style", 9.0), ("vint-style", 8.0), ("no-phase", 7.0),
                                            ("no-temporal", 6.0), ("no-grounding", 5.0), ("pgt-nav", 4.0))}
    assert collect_tables.table1_targets(rows)[0].endswith("met")
    rows["no-phase"]["rec_ade"] = 3.0
    (line,) = collect_tables.table1_targets(rows)
    assert "lowest Rec. ADE is w/o Phase (3.00 m)" in line and line.endswith("missed")
    del rows["gnm-style"]
    assert collect_tables.table1_targets(rows)[0].endswith("incomplete")
    sens = {"pgt-nav": {"true inputs": {"lateral_w6": 0.1}, "visual shuffled": {"lateral_w6": 0.25}}}
    assert "(2.50×; target ≥ 2.0×) — met" in collect_tables.shuffle_targets("val", sens)[0]
    sens["pgt-nav"]["visual shuffled"]["lateral_w6"] = 0.15
    assert collect_tables.shuffle_targets("val", sens)[0].endswith("missed")
