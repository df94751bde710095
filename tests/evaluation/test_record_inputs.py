"""A reused episode record must prove that its inputs are this run's: a record whose instruction, world
seed or any other field its spec makes was edited by hand (its metrics and row made to match) was
reused and reported; now it is an EvaluationInputsError naming it (issue 34C, item 1)."""

import json
import re
import shutil

import pytest

from rivervln.closed_loop import ClosedLoopConfig, episode_specs
from rivervln.closed_loop.metrics import episode_metrics
from rivervln.closed_loop.record import EpisodeRecord
from rivervln.evaluation.closed_loop_eval import evaluate_closed_loop
from rivervln.evaluation.closed_loop_outputs import episode_row
from rivervln.evaluation.episode_inputs import EvaluationInputsError

SHORT = ClosedLoopConfig(time_limit_factor=0.15)  # a few decisions per episode keep the test fast
GROUPS = {"left": episode_specs("val", ["left"], 1)}
EPISODE = GROUPS["left"][0].episode_id


def _run(out):
    return evaluate_closed_loop({"straight": None}, GROUPS, out, workers=1, config=SHORT, progress=False)


@pytest.fixture(scope="module")
def first(tmp_path_factory):
    out = tmp_path_factory.mktemp("first") / "out"
    return out, _run(out)


def _made_to_match(record: dict) -> dict:
    """What a careful hand-editor does after an edit: the metrics and the row recomputed from the record,
    so that the record agrees with its own run (reused_row's older checks)."""
    rec = EpisodeRecord.from_dict(json.loads(json.dumps(record)))
    metrics = episode_metrics(rec)
    record["metrics"] = json.loads(json.dumps(metrics))
    record["row"] = json.loads(json.dumps(episode_row(EPISODE, "straight", "left", rec, metrics, None, None)))
    return record


def _set_side(plan: dict, side: str) -> None:
    for phase in plan["phases"]:
        if "side" in phase["attributes"]:
            phase["attributes"]["side"] = side


EDITS = {
    "instruction": (lambda r: r.update(instruction=r["instruction"] + " Then wait."), "its instruction is"),
    "world seed": (lambda r: r.update(world_seed=r["world_seed"] + 1), "its world_seed is"),
    "family": (lambda r: r.update(family="industrial" if r["family"] != "industrial" else "rural"), "its family is"),
    "task": (lambda r: r.update(task="right"), "its task is 'right'"),
    "episode id": (lambda r: r.update(episode_id="val_0099_i0_t000"), "its episode_id is 'val_0099_i0_t000'"),
    "plan source": (lambda r: r.update(plan_source="llm"), "its plan_source is 'llm'"),
    "plan": (lambda r: _set_side(r["plan"], "right"), "its plan is not the one"),
    "true plan": (lambda r: _set_side(r["true_plan"], "right"), "its true_plan is not the one"),
    "reference length": (lambda r: r.update(reference_length=r["reference_length"] * 0.5), "its reference_length is"),
    "reference path": (lambda r: r["reference_path"][0].__setitem__(0, r["reference_path"][0][0] + 5.0),
                       "its reference_path is not"),
    "start": (lambda r: r["observations"][0]["pose"].__setitem__(0, r["observations"][0]["pose"][0] + 0.5),
              "its first observation is"),
}


@pytest.mark.parametrize("name", list(EDITS))
def test_a_record_whose_inputs_were_edited_is_refused_not_reused(first, tmp_path, name):
    edit, says = EDITS[name]
    out = tmp_path / "out"
    shutil.copytree(first[0], out)
    path = out / "episodes" / "straight" / f"{EPISODE}.json"
    record = json.loads(path.read_text())
    edit(record)
    path.write_text(json.dumps(_made_to_match(record)))
    before = path.read_bytes()
    with pytest.raises(EvaluationInputsError, match=re.escape(str(path)) + ".*" + re.escape(says)):
        _run(out)
    assert path.read_bytes() == before, "the record is left as it was, for its owner to look at"


def test_an_untouched_record_is_reused_and_a_record_made_to_match_itself_still_is(first, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(first[0], out)
    path = out / "episodes" / "straight" / f"{EPISODE}.json"
    assert _run(out)["per_episode"] == first[1]["per_episode"], "an untouched record is reused"
    path.write_text(json.dumps(_made_to_match(json.loads(path.read_text()))))  # no input edited
    assert _run(out)["per_episode"] == first[1]["per_episode"]

