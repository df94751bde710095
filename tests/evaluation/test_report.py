"""``rivervln report``: one self-contained HTML page of a real (tiny) ``eval closed-loop`` run, read back with
``html.parser`` (and, where Debian's chromium is installed, rendered by it); its inputs checked first."""

import base64
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from report_helpers import copy_run, make_run, parse_page, table_dicts

from rivervln.cli import main
from rivervln.evaluation.failure_reasons import FAILURE_REASONS, RULES
from rivervln.evaluation.intervals import wilson_interval
from rivervln.evaluation.report_inputs import ReportError
from rivervln.tasks.plan import PHASES

METHODS = ["expert", "always-left", "straight"]  # checkpoint-free: no training, no backbone
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """One Val Right trial of the ceiling and both floors, a map each (the real command's library call)."""
    return make_run(tmp_path_factory.mktemp("run"), METHODS)


@pytest.fixture(scope="module")
def page(run, tmp_path_factory):
    path = tmp_path_factory.mktemp("page") / "report.html"
    result = CliRunner().invoke(main, ["report", str(run), "--out", str(path)])
    assert result.exit_code == 0, result.output
    assert result.output.count("\n") == 1 and f"-> {path}" in result.output and "3 episodes" in result.output
    return path


def _check_page(parsed, run):
    """Every table, map and timeline the run calls for, in the parsed page (the file's or a browser's DOM)."""
    info = json.loads((run / "eval_info.json").read_text())
    rows = info["per_episode"]
    assert set(parsed.tables) == {"sr-table", "failure-table", "episode-table"}
    sr = {(r["task"], r["method"]): r for r in table_dicts(parsed.tables["sr-table"])}
    assert set(sr) == {(t, m) for t in ("right", "all tasks") for m in METHODS}
    for row in rows:
        k = int(row["success"])
        lo, hi = wilson_interval(k, 1)
        cell = sr[("right", row["method"])]
        assert (cell["trials"], cell["successes"], cell["SR"]) == ("1", str(k), f"{k:.2f}")
        assert cell["95 % interval (Wilson)"] == f"{lo:.2f}–{hi:.2f}"
    assert sr[("right", "expert")]["SR"] == "1.00" and sr[("right", "expert")]["95 % interval (Wilson)"] == "0.21–1.00"
    failures = {r["method"]: r for r in table_dicts(parsed.tables["failure-table"])}
    assert set(failures) == set(METHODS) and list(failures["expert"])[3:] == list(FAILURE_REASONS)
    for m, r in failures.items():
        assert int(r["failures"]) == sum(int(r[reason]) for reason in FAILURE_REASONS) == \
            sum(not x["success"] for x in rows if x["method"] == m)
    assert failures["expert"]["failures"] == "0"
    assert failures["always-left"]["wrong passage"] == "1", "the blind floor takes the left opening of a Right route"
    assert failures["straight"]["stopped short"] == "1", "straight ahead stops before the bridge"
    episodes = table_dicts(parsed.tables["episode-table"])
    assert [(e["method"], e["episode"]) for e in episodes] == [(r["method"], r["episode_id"]) for r in rows]
    ended = next(e for e in episodes if e["method"] == "straight")["where it ended"]
    assert ended.endswith("m before the expert's stop point"), ended
    maps = [i for i in parsed.images if "map" in (i.get("class") or "")]
    assert len(maps) == len(rows) == 3
    for row, img in zip(rows, maps, strict=True):
        assert img["src"].startswith("data:image/png;base64,") and row["episode_id"] in img["alt"]
        png = base64.b64decode(img["src"].split(",", 1)[1])
        assert png == (run / "media" / row["method"] / f"{row['episode_id']}.png").read_bytes()
    assert len(parsed.timelines) == len(rows)
    for svg in parsed.timelines:
        lanes = {r["data-lane"] for r in svg["rects"]}
        assert lanes == {"agent", "truth"}
        assert {r["data-phase"] for r in svg["rects"] if r["data-lane"] == "agent"} == {"not reported"}, \
            "the checkpoint-free agents report no phase"
        assert {r["data-phase"] for r in svg["rects"] if r["data-lane"] == "truth"} <= set(PHASES)
    assert set(parsed.links) <= set(parsed.sections) and len(set(parsed.sections)) == len(rows)
    assert not parsed.remote, f"the page fetches or runs nothing: {parsed.remote}"


def test_the_report_of_a_real_run_holds_every_table_map_and_timeline(run, page):
    text = page.read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>") and "<style>" in text and "<script" not in text
    _check_page(parse_page(text), run)
    for reason, rule in RULES.items():
        assert f"<b>{reason}</b>: " in text and rule.split(":")[0].replace("'", "&#x27;") in text, reason
    assert "stop-near-target" in text and "no phase reported" in text, "the timelines' legend names every phase"


def test_the_terminal_breakdown_script_uses_the_one_wilson_interval(run):
    result = subprocess.run([sys.executable, str(ROOT / "scripts" / "terminal_breakdown.py"), str(run)],
                            capture_output=True, text=True, check=True, timeout=120)
    assert "| expert | stop | 1 | 1/1 = 1.00 | 0.21–1.00 | 0 |" in result.stdout, result.stdout


@pytest.mark.skipif(shutil.which("chromium") is None,
                    reason="Debian's chromium is not installed (CI's .ci/run installs it); the page was not rendered "
                           "in a browser, only parsed")
def test_chromium_renders_the_page_with_its_tables_and_images(run, page, tmp_path):
    chromium = shutil.which("chromium")
    common = [chromium, "--headless", "--disable-gpu", "--no-sandbox", "--disable-dev-shm-usage",
              f"--user-data-dir={tmp_path / 'profile'}", "--window-size=1200,2000", "--hide-scrollbars"]
    shot = tmp_path / "page.png"
    drawn = subprocess.run([*common, f"--screenshot={shot}", page.as_uri()], capture_output=True, text=True,
                           timeout=180)
    assert shot.exists(), f"chromium wrote no screenshot (exit {drawn.returncode}): {drawn.stderr[-2000:]}"
    dumped = subprocess.run([*common, "--dump-dom", page.as_uri()], capture_output=True, text=True, timeout=180)
    assert "<table" in dumped.stdout, f"chromium dumped no DOM (exit {dumped.returncode}): {dumped.stderr[-2000:]}"
    _check_page(parse_page(dumped.stdout), run)
    from PIL import Image

    pixels = np.asarray(Image.open(shot).convert("L"), float)
    assert pixels.shape[0] > 1000 and pixels.shape[1] > 800, pixels.shape  # about the window, 1200 x 2000
    assert pixels.std() > 5, "the screenshot shows the page, not a blank one"


def test_wilson_interval():
    assert wilson_interval(0, 20)[0] == 0.0 and math.isclose(wilson_interval(0, 20)[1], 0.1611, abs_tol=1e-4)
    assert np.allclose(wilson_interval(10, 20), (0.2993, 0.7007), atol=1e-4)
    assert np.allclose(wilson_interval(1, 1), (0.2065, 1.0), atol=1e-4)
    lo, hi = wilson_interval(7, 10, z=2.576)
    assert lo < wilson_interval(7, 10)[0] < 0.7 < wilson_interval(7, 10)[1] < hi, "99 % is wider than 95 %"
    assert all(math.isnan(v) for v in wilson_interval(0, 0))
    for args in ((3, 2), (-1, 2), (1.5, 2), (True, 2), (1, 2, 0.0), (1, 2, math.nan)):
        with pytest.raises(ValueError, match="Wilson"):
            wilson_interval(*args)


def _refused(run, out, *words):
    """The report refuses ``run`` with a one-line ReportError holding ``words``, and writes nothing."""
    result = CliRunner().invoke(main, ["report", str(run), "--out", str(out)])
    assert result.exit_code == 1 and result.output.startswith("Error: ReportError: "), result.output
    assert len(result.output.strip().splitlines()) == 1 and all(w in result.output for w in words), result.output
    assert out.read_text() == "an older page", "the page there is kept whole"
    assert [p.name for p in out.parent.iterdir()] == [out.name], "no temporary file left"


def _first(run):
    row = json.loads((run / "eval_info.json").read_text())["per_episode"][0]
    return row, run / "episodes" / row["method"] / f"{row['episode_id']}.json"


@pytest.mark.parametrize("damage, words", [
    ("no info", ["has no eval_info.json"]), ("garbled info", ["eval_info.json cannot be read as JSON"]),
    ("info without rows", ["no 'per_episode' list"]), ("row without success", ["has no success of type bool"]),
    ("method out of the folder", ["is not a file name"]), ("no record", ["is missing", "eval closed-loop"]),
    ("garbled record", ["cannot be read as JSON", "delete it"]), ("record of another episode", ["is not the episode"]),
    ("edited record", ["lacks"]), ("map not a png", ["is not a PNG"]), ("other success", ["its row.success is"])])
def test_a_missing_or_garbled_input_is_a_named_error_and_nothing_is_written(run, tmp_path, damage, words):
    broken = copy_run(run, tmp_path)
    info_path = broken / "eval_info.json"
    info = json.loads(info_path.read_text())
    row, record = _first(broken)
    if damage == "no info":
        info_path.unlink()
    elif damage == "garbled info":
        info_path.write_text(info_path.read_text()[:100])
    elif damage == "info without rows":
        info_path.write_text(json.dumps({"aggregated": info["aggregated"]}))
    elif damage in ("row without success", "method out of the folder", "other success"):
        change = {"row without success": {"success": None}, "method out of the folder": {"method": "../episodes"},
                  "other success": {"success": not row["success"]}}[damage]
        info_path.write_text(json.dumps(info | {"per_episode": [row | change, *info["per_episode"][1:]]}))
    elif damage == "no record":
        record.unlink()
    elif damage == "garbled record":
        record.write_bytes(record.read_bytes()[:500])
    elif damage == "record of another episode":
        shutil.copy(broken / "episodes" / "straight" / record.name, record)
    elif damage == "edited record":
        data = json.loads(record.read_text())
        del data["trajectory"]
        record.write_text(json.dumps(data))
    elif damage == "map not a png":
        (broken / "media" / row["method"] / f"{row['episode_id']}.png").write_text("not an image")
    out = tmp_path / "pages" / "report.html"
    out.parent.mkdir()
    out.write_text("an older page")
    _refused(broken, out, *words)


def test_the_page_is_written_outside_its_run_only(run):
    result = CliRunner().invoke(main, ["report", str(run), "--out", str(run / "report.html")])
    assert result.exit_code == 1 and "ConfigError" in result.output and "inside" in result.output, result.output
    assert not (run / "report.html").exists()
    with pytest.raises(ReportError, match="no eval_info.json"):
        from rivervln.evaluation.report import write_report

        write_report(run / "media", run / "x.html")


def _write_info(broken, rows, **changes):
    """``eval_info.json`` with ``rows`` and aggregates that add them up (as a careful hand-editor leaves it)."""
    from rivervln.evaluation.closed_loop_metrics import run_aggregates

    info = json.loads((broken / "eval_info.json").read_text())
    methods = list(dict.fromkeys(r["method"] for r in rows))
    (broken / "eval_info.json").write_text(json.dumps(info | {"per_episode": rows,
                                                              **run_aggregates(rows, methods, ["right"])} | changes))


def _claim(broken, method, changes):
    """``changes`` written into ``method``'s record (its metrics and row) and its row of ``eval_info.json``,
    whose aggregates are made to add up."""
    path = next((broken / "episodes" / method).glob("*.json"))
    data = json.loads(path.read_text())
    data["metrics"].update(changes)
    data["row"].update(changes)
    path.write_text(json.dumps(data))
    info = json.loads((broken / "eval_info.json").read_text())
    _write_info(broken, [r | changes if r["method"] == method else r for r in info["per_episode"]])


def _aggregate_edit(broken, key, value):
    info = json.loads((broken / "eval_info.json").read_text())
    info["aggregated"]["straight"]["right"][key] = info["aggregated"]["straight"]["average"][key] = value
    (broken / "eval_info.json").write_text(json.dumps(info))


def _unlisted(broken):
    """The failed straight episode's row dropped from eval_info.json (its aggregates made to add up), its
    record left in the folder."""
    rows = json.loads((broken / "eval_info.json").read_text())["per_episode"]
    _write_info(broken, [r for r in rows if r["method"] != "straight"])


def _instruction_edit(broken):
    path = next((broken / "episodes" / "straight").glob("*.json"))
    data = json.loads(path.read_text())
    path.write_text(json.dumps(data | {"instruction": data["instruction"] + " Then wait."}))


def _relabel(broken):
    """The straight episode of the Right task counted as a Left one, in its record, its row and eval_info.json."""
    path = next((broken / "episodes" / "straight").glob("*.json"))
    data = json.loads(path.read_text())
    data["row"]["group"] = data["group"] = "left"
    path.write_text(json.dumps(data))
    rows = json.loads((broken / "eval_info.json").read_text())["per_episode"]
    _write_info(broken, [r | {"group": "left"} if r["method"] == "straight" else r for r in rows])


TRUTH_EDITS = {  # a hand-edit that claims another result; what the refusal says
    "success claimed everywhere": (lambda b: _claim(b, "straight", {"success": True, "scr": 1.0, "spl": 1.0}),
                                   ["straight", "disagrees with its own run", "its row.success is True, the run's "
                                    "False", "edited by hand"]),
    "scr raised": (lambda b: _claim(b, "straight", {"scr": 1.0}), ["its row.scr is 1.0, the run's 0.0"]),
    "collision claimed": (lambda b: _claim(b, "always-left", {"collision": True}), ["its row.collision is True"]),
    "plr edited": (lambda b: _claim(b, "expert", {"plr": 1.5}), ["its row.plr is 1.5"]),
    "aggregate sr only": (lambda b: _aggregate_edit(b, "sr", 1.0),
                          ["eval_info.json does not add up", "its aggregated.straight.", ".sr is 1.0, its records' "
                                                                                         "0.0"]),
    "aggregate successes only": (lambda b: _aggregate_edit(b, "successes", 1), [".successes is 1, its records' 0"]),
    "pc_success only": (lambda b: _write_info(b, json.loads((b / "eval_info.json").read_text())["per_episode"],
                                              pc_success={"expert": 100.0, "always-left": 0.0, "straight": 100.0}),
                        ["its pc_success.straight is 100.0, its records' 0.0"]),
    "record gone, row kept": (lambda b: next((b / "episodes" / "straight").glob("*.json")).unlink(),
                              ["straight", "is missing, though eval_info.json lists"]),
    "row dropped, record kept": (_unlisted, ["straight", "is an episode record eval_info.json does not list"]),
    "record added": (lambda b: shutil.copy(next((b / "episodes" / "expert").glob("*.json")),
                                           b / "episodes" / "expert" / "val_0099_i0_t000.json"),
                     ["val_0099_i0_t000.json is an episode record eval_info.json does not list"]),
    "instruction edited": (_instruction_edit, ["is no episode of its own spec", "its instruction is"]),
    "group relabelled": (_relabel, ["its group 'left' is neither its task 'right' nor its split"]),
}


@pytest.mark.parametrize("edit", list(TRUTH_EDITS))
def test_a_record_or_aggregate_edited_by_hand_is_refused_not_reported(run, tmp_path, edit):
    """Each record's metrics and row are recomputed from it (as `eval closed-loop` does before it reuses one),
    its inputs made again from its spec, and eval_info.json's rows and aggregates must be what they add up
    to: a failed run edited to claim SR 1.00 in the record and eval_info.json alike was reported as such."""
    broken = copy_run(run, tmp_path)
    change, words = TRUTH_EDITS[edit]
    change(broken)
    out = tmp_path / "pages" / "report.html"
    out.parent.mkdir()
    out.write_text("an older page")
    _refused(broken, out, *words)


def test_the_editors_own_rewrite_of_eval_info_passes(run, tmp_path):
    """What the edits above build on: eval_info.json rewritten with its rows unchanged and the aggregates
    made again is reported as the run it is (so each refusal above is its edit's)."""
    broken = copy_run(run, tmp_path)
    _claim(broken, "straight", {})
    result = CliRunner().invoke(main, ["report", str(broken), "--out", str(tmp_path / "page.html")])
    assert result.exit_code == 0, result.output
    table = parse_page((tmp_path / "page.html").read_text()).tables["sr-table"]
    assert {r["method"]: r["SR"] for r in table_dicts(table)} == {"expert": "1.00", "always-left": "0.00",
                                                                  "straight": "0.00"}


def _record(run, method):
    from rivervln.closed_loop.record import EpisodeRecord

    return EpisodeRecord.from_dict(json.loads(next((run / "episodes" / method).glob("*.json")).read_text()))


def test_failure_reasons_follow_their_rules_in_order(run):
    import dataclasses

    from rivervln.closed_loop.record import Outcome
    from rivervln.evaluation.failure_reasons import failure_reason, signed_offset, stop_offset

    straight, expert = _record(run, "straight"), _record(run, "expert")
    assert failure_reason(expert, success=True) is None
    assert failure_reason(straight, success=False) == "stopped short" and stop_offset(straight) < -10
    assert failure_reason(_record(run, "always-left"), success=False) == "wrong passage"
    for reason, want in ((Outcome.UNREADABLE, "unreadable"), (Outcome.COLLISION, "collision"),
                         (Outcome.LEFT_WATER, "collision")):
        changed = dataclasses.replace(straight, outcome=dataclasses.replace(straight.outcome, reason=reason.value))
        assert failure_reason(changed, success=False) == want
    ref = expert.reference_path
    heading = (ref[-1] - ref[-2]) / np.linalg.norm(ref[-1] - ref[-2])
    past = expert.trajectory.copy()
    past[-1, :2] = ref[-1] + 5.0 * heading
    overshot = dataclasses.replace(expert, trajectory=past)
    assert failure_reason(overshot, success=False) == "overshot" and math.isclose(stop_offset(overshot), 5.0,
                                                                                   abs_tol=1e-6)
    path = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]])
    assert math.isclose(signed_offset(path, np.array([4.0, 1.0])), -16.0)  # 16 m of the path left
    assert math.isclose(signed_offset(path, np.array([9.0, 13.0])), 3.0)  # 3 m past its end
    assert math.isclose(signed_offset(path, np.array([10.0, 10.0])), 0.0)  # at the end: not past it
    assert signed_offset(np.zeros((3, 2)), np.array([1.0, 1.0])) == 0.0


def test_a_timeline_shows_the_agents_phases_against_the_true_ones(run):
    import dataclasses

    from rivervln.evaluation.phase_colors import PHASE_COLORS
    from rivervln.evaluation.phase_timeline import phase_runs, timeline_svg

    record = _record(run, "expert")
    late = [dataclasses.replace(o, phase=record.observations[max(i - 3, 0)].true_phase, phase_index=0)
            for i, o in enumerate(record.observations)]  # an agent three observations behind the oracle
    reporting = dataclasses.replace(record, observations=late)
    truth, agent = (phase_runs(late, record.duration_s, agent=a) for a in (False, True))
    assert [p for *_, p in truth] == [p for *_, p in agent] and truth[0][0] == 0.0
    assert truth[-1][1] == agent[-1][1] == record.duration_s
    assert all(a[1] > t[1] for a, t in zip(agent[:-1], truth[:-1], strict=True)), "the agent's changes come later"
    svg = parse_page(timeline_svg(reporting)).timelines[0]
    for lane, runs in (("agent", agent), ("truth", truth)):
        rects = [r for r in svg["rects"] if r["data-lane"] == lane]
        assert [(r["data-phase"], r["fill"]) for r in rects] == [(p, PHASE_COLORS[p]) for *_, p in runs]
        widths = sum(float(r["width"]) for r in rects)
        assert math.isclose(widths, sum(float(r["width"]) for r in svg["rects"] if r["data-lane"] == "truth"),
                            abs_tol=0.5), "both lanes span the episode"


def test_the_sr_table_counts_each_task_and_pools_each_method():
    from rivervln.evaluation.report import Episode, sr_table

    def ep(method, group, success):
        return Episode(method, group, f"{group}_{method}", "", None, success, None, 0.0, "", None)

    episodes = [ep("a", "left", True), ep("a", "left", False), ep("a", "right", True), ep("b", "right", False)]
    rows = {(r["task"], r["method"]): r for r in table_dicts(parse_page(sr_table(episodes)).tables["sr-table"])}
    assert set(rows) == {("left", "a"), ("right", "a"), ("right", "b"), ("all tasks", "a"), ("all tasks", "b")}
    assert (rows[("left", "a")]["trials"], rows[("left", "a")]["SR"]) == ("2", "0.50")
    lo, hi = wilson_interval(2, 3)
    assert rows[("all tasks", "a")]["95 % interval (Wilson)"] == f"{lo:.2f}–{hi:.2f}"
