"""``rivervln report`` on a run whose records cannot be told to be of one checkpoint and configuration
(no ``episodes/<method>.inputs.json``: refused, as ``eval closed-loop`` refuses them), and on one whose
maps are missing (reported, the page naming the episodes without one)."""

import json

import pytest
from click.testing import CliRunner
from report_helpers import copy_run, make_run, parse_page

from rivervln.cli import main

METHODS = ["expert", "straight"]  # checkpoint-free


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """One Val Right trial of each method, a map each."""
    return make_run(tmp_path_factory.mktemp("run"), METHODS)


def _report(run, out):
    return CliRunner().invoke(main, ["report", str(run), "--out", str(out)])


@pytest.mark.parametrize("damage", ["missing", "not a record"])
def test_records_without_their_inputs_record_are_refused_naming_it(run, tmp_path, damage):
    broken = copy_run(run, tmp_path)
    inputs = broken / "episodes" / "straight.inputs.json"
    if damage == "missing":
        inputs.unlink()
    else:
        inputs.write_text(json.dumps({"method": "straight"}))
    out = tmp_path / "report.html"
    result = _report(broken, out)
    assert result.exit_code == 1 and result.output.startswith("Error: ReportError: "), result.output
    assert str(inputs) in result.output and len(result.output.strip().splitlines()) == 1, result.output
    assert not out.exists()


def test_a_missing_map_is_named_in_the_page(run, tmp_path):
    broken = copy_run(run, tmp_path)
    row = json.loads((broken / "eval_info.json").read_text())["per_episode"][0]
    (broken / "media" / row["method"] / f"{row['episode_id']}.png").unlink()
    out = tmp_path / "report.html"
    result = _report(broken, out)
    assert result.exit_code == 0, result.output
    assert "1 maps (1 episodes without one, named in the page)" in result.output, result.output
    text = out.read_text()
    assert 'id="missing-maps"' in text and "No map for 1 of 2 episodes" in text
    note = text.split('id="missing-maps"', 1)[1].split("</p>", 1)[0]
    assert f"{row['method']} · {row['episode_id']}" in note
    assert len([i for i in parse_page(text).images if "map" in (i.get("class") or "")]) == 1


def test_a_run_with_every_map_has_no_note(run, tmp_path):
    out = tmp_path / "report.html"
    result = _report(run, out)
    assert result.exit_code == 0 and "without one" not in result.output, result.output
    assert "missing-maps" not in out.read_text()
