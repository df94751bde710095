"""Nothing a command did not make is overwritten, or taken as its own: a foreign manifest, a finished checkpoint,
a route folder or a world file no build made."""
import json
import shutil

import pytest

from rivervln.data import build_dataset
from rivervln.data.integrity import DatasetIntegrityError
from rivervln.errors import ConfigError
from rivervln.perception.backbone_spec import POLICY_BACKBONE
from rivervln.policies.registry import config_of
from rivervln.policies.training import TrainConfig, train


@pytest.mark.parametrize("content", ['{"format": "someone-else", "scale": "tiny", "seed": 0}', "not json", "[1, 2]"])
def test_a_build_never_overwrites_a_dataset_json_it_did_not_write(tmp_path, content):
    out = tmp_path / "d"
    out.mkdir()
    (out / "dataset.json").write_text(content)
    with pytest.raises(ConfigError, match="not a rivervln dataset manifest"):
        build_dataset(out, "tiny", seed=0, progress=False)
    assert (out / "dataset.json").read_text() == content
    assert sorted(p.name for p in out.iterdir()) == ["dataset.json"], "nothing else written"


@pytest.mark.parametrize("present", [("model.safetensors", "config.json"), ("model.safetensors",), ("model.pt",),
                                     ("config.json",), ("metrics.csv",)])
def test_train_never_overwrites_a_checkpoint_it_did_not_write(tmp_path, present):
    out = tmp_path / "ck"
    out.mkdir()
    for name in present:
        (out / name).write_bytes(json.dumps({"mine": name}).encode())
    with pytest.raises(ConfigError, match="did not write"):
        train(tmp_path / "no-data", out, config_of("pgt-nav"), TrainConfig(), POLICY_BACKBONE, None,
              progress=False)
    for name in present:
        assert json.loads((out / name).read_text()) == {"mine": name}
    assert sorted(p.name for p in out.iterdir()) == sorted(present)


def _tree(root):
    return {p.relative_to(root).as_posix(): (p.read_bytes() if p.is_file() and not p.is_symlink() else "link")
            for p in sorted(root.rglob("*")) if p.is_file() or p.is_symlink()}


def _hand_made(tiny, route, kind):
    """What a user may leave where a build keeps route ``route`` (of ``tiny``'s plan)."""
    real = tiny / "routes" / route.name.removeprefix("r1_")  # a DAgger round's rollouts are named after their route
    if kind == "episode only":  # an episode.json of the planned spec and nothing else
        route.mkdir(parents=True)
        spec = json.loads((real / "episode.json").read_text())["spec"]
        (route / "episode.json").write_text(json.dumps({"spec": spec, "summary": {"route_id": route.name}}))
    elif kind == "copied episode.json":  # the real one, but none of its files
        route.mkdir(parents=True)
        shutil.copy(real / "episode.json", route / "episode.json")
    elif kind == "changed image":
        shutil.copytree(real, route)
        (route / "images" / "00003.jpg").write_bytes(b"my own picture")
    elif kind == "no episode.json":
        route.mkdir(parents=True)
        (route / "notes.txt").write_text("mine")
    elif kind == "file":
        route.parent.mkdir(parents=True)
        route.write_text("mine")
    elif kind == "link":
        route.parent.mkdir(parents=True)
        route.symlink_to(real, target_is_directory=True)


@pytest.mark.parametrize("kind", ["episode only", "copied episode.json", "changed image", "no episode.json", "file",
                                  "link"])
def test_a_resume_never_takes_a_route_folder_no_build_finished_as_finished(tiny, tmp_path, kind):
    out = tmp_path / "d"
    _hand_made(tiny, out / "routes" / "train_0000", kind)
    before = _tree(out)
    with pytest.raises(DatasetIntegrityError, match="routes/train_0000 is not a route this build finished.*delete"):
        build_dataset(out, "tiny", seed=0, progress=False)
    assert _tree(out) == before, "nothing written, nothing overwritten"


def test_a_resume_checks_finished_routes_against_the_manifest_too(tiny, tmp_path):
    out = tmp_path / "d"
    shutil.copytree(tiny, out, ignore=shutil.ignore_patterns("features"))
    episode = out / "routes" / "val_0000" / "episode.json"
    meta = json.loads(episode.read_text())
    meta["instructions"][0]["instruction"] = "Go wherever you like."  # its own checksums still hold
    episode.write_text(json.dumps(meta))
    with pytest.raises(DatasetIntegrityError, match="val_0000.*differs from the checksum in dataset.json"):
        build_dataset(out, "tiny", seed=0, progress=False)
    assert json.loads(episode.read_text()) == meta


def test_a_build_never_builds_on_a_world_file_it_did_not_make(tiny, tmp_path):
    seed = json.loads((tiny / "routes" / "train_0000" / "episode.json").read_text())["summary"]["world_seed"]
    out = tmp_path / "d"
    mine = out / "worlds" / f"world_{seed}.json"
    mine.parent.mkdir(parents=True)
    mine.write_text('{"my": "world"}')
    with pytest.raises(DatasetIntegrityError, match=f"world_{seed}.json is not world {seed}"):
        build_dataset(out, "tiny", seed=0, progress=False, limit=1)
    assert mine.read_text() == '{"my": "world"}'
    assert not (out / "routes").exists(), "no route built on it"


def test_a_dagger_round_never_takes_a_rollout_no_round_wrote_as_finished(tiny, tmp_path):
    from rivervln.evaluation.dagger import DaggerConfig, collect_round

    root = tmp_path / "rollouts" / "r1"
    _hand_made(tiny, root / "routes" / "r1_train_0000", "episode only")
    before = _tree(root)
    with pytest.raises(DatasetIntegrityError, match="r1_train_0000 is not a route this build finished"):
        collect_round(tiny, root, tmp_path / "no-learner", 1, DaggerConfig(rounds=1, workers=1), progress=False)
    assert _tree(root) == before


# A command may replace what it wrote into OUT itself (a re-run, a resume), never a same-named file it did not.

EVAL = ["eval", "closed-loop", "--methods", "straight,always-left", "--tasks", "left", "--trials", "1", "--seed", "1",
        "--workers", "1", "--videos", "0"]


def _files(root):
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _eval(out, *extra):
    from click.testing import CliRunner

    from rivervln.cli import main

    return CliRunner().invoke(main, [*EVAL, *extra, "--out", str(out)])


@pytest.mark.parametrize("name", ["eval_info.json", "table3.md", "task_sr.csv", "table2.md",
                                  "media/straight/s1_val_0002_i0_t000.gif"])
def test_eval_closed_loop_never_overwrites_a_same_named_file_it_did_not_write(tmp_path, name):
    out = tmp_path / "out"
    (out / name).parent.mkdir(parents=True)
    (out / name).write_text("my own notes")
    res = _eval(out, "--videos", "1")
    assert res.exit_code == 1, res.output
    assert res.output.startswith(f"Error: ForeignOutputError: {out / name} was not written by `rivervln eval "
                                 "closed-loop`") and "choose another output folder" in res.output, res.output
    assert _files(out) == {name: b"my own notes"}, "refused before any episode ran: nothing written"


def test_eval_closed_loop_replaces_its_own_outputs_but_not_one_changed_since(tmp_path):
    from rivervln.closed_loop import episode_specs

    assert episode_specs("val", ["left"], 1, seed=1)[0].episode_id == "s1_val_0002_i0_t000"  # the media name above
    out = tmp_path / "out"
    assert _eval(out).exit_code == 0
    first = _files(out)
    assert {"eval_info.json", "table3.md", "task_sr.csv", ".rivervln-outputs.json"} <= set(first)
    res = _eval(out)  # a re-run: episodes reused, its own info and tables written again
    assert res.exit_code == 0, res.output
    assert {k: v for k, v in _files(out).items() if k not in ("eval_info.json", ".rivervln-outputs.json")} == \
        {k: v for k, v in first.items() if k not in ("eval_info.json", ".rivervln-outputs.json")}
    (out / "table3.md").write_text("edited by hand")
    res = _eval(out)
    assert res.exit_code == 1 and "ForeignOutputError" in res.output and "table3.md" in res.output, res.output
    assert (out / "table3.md").read_text() == "edited by hand"
    (out / "table3.md").unlink()
    assert _eval(out).exit_code == 0 and (out / "table3.md").read_bytes() == first["table3.md"]
    (out / ".rivervln-outputs.json").unlink()  # an evaluation written before the ledger keeps resuming
    assert _eval(out).exit_code == 0 and (out / ".rivervln-outputs.json").exists()


@pytest.mark.parametrize("name", ["episode.gif", "map.png", "episode.json", "metrics.json"])
def test_demo_never_overwrites_a_same_named_file_it_did_not_write(tmp_path, name):
    from click.testing import CliRunner

    from rivervln.cli import main

    out = tmp_path / "demo"
    out.mkdir()
    (out / name).write_bytes(b"mine")
    res = CliRunner().invoke(main, ["demo", "--out", str(out)])
    assert res.exit_code == 1 and res.output.startswith(f"Error: ForeignOutputError: {out / name} was not written "
                                                        "by `rivervln demo`"), res.output
    assert _files(out) == {name: b"mine"}, "refused before the episode ran"


def test_instruction_swap_never_overwrites_a_file_it_did_not_write(tmp_path):
    from rivervln.evaluation.instruction_swap import evaluate_instruction_swap
    from rivervln.utils.owned_outputs import ForeignOutputError

    out = tmp_path / "swap"
    out.mkdir()
    (out / "instruction_swap.json").write_text('{"mine": 1}')
    with pytest.raises(ForeignOutputError, match="instruction_swap.json was not written"):
        evaluate_instruction_swap("no-checkpoint", [], out, progress=False)
    assert (out / "instruction_swap.json").read_text() == '{"mine": 1}'
    (out / "instruction_swap.json").unlink()
    for _ in range(2):  # its own file, written and replaced
        evaluate_instruction_swap("no-checkpoint", [], out, progress=False)
        assert json.loads((out / "instruction_swap.json").read_text())["rows"] == []


@pytest.mark.parametrize("name", ["dagger.json", "best/model.safetensors", "rollouts/r1/dataset.json"])
def test_dagger_never_overwrites_a_same_named_file_it_did_not_write(tiny, tmp_path, name):
    from rivervln.evaluation.dagger import DaggerConfig, run_dagger
    from rivervln.policies.training import TrainConfig
    from rivervln.utils.owned_outputs import ForeignOutputError

    out = tmp_path / "dagger"
    (out / name).parent.mkdir(parents=True)
    (out / name).write_text("mine")
    with pytest.raises(ForeignOutputError, match=f"{name} was not written by `rivervln dagger`"):
        run_dagger(tiny, out, "pgt-nav", DaggerConfig(rounds=1, workers=1), TrainConfig.named("cpu"), None,
                   progress=False)
    assert _files(out) == {name: b"mine"}, "refused before round 0 trained"


def test_the_ledger_vouches_for_a_file_through_a_kill_between_its_record_and_its_rename(tmp_path):
    import os

    from rivervln.utils.owned_outputs import LEDGER, ForeignOutputError, OwnedOutputs

    owned = OwnedOutputs(tmp_path, "demo")
    owned.write_text("metrics.json", "one")
    real_replace = os.replace

    def killed(src, dst):
        if str(dst).endswith("metrics.json"):
            raise KeyboardInterrupt  # after the ledger records "two", before the rename
        real_replace(src, dst)

    os.replace = killed
    try:
        with pytest.raises(KeyboardInterrupt):
            OwnedOutputs(tmp_path, "demo").write_text("metrics.json", "two")
    finally:
        os.replace = real_replace
    assert (tmp_path / "metrics.json").read_text() == "one" and sorted(p.name for p in tmp_path.iterdir()) == \
        [LEDGER, "metrics.json"], "no temporary file left"
    OwnedOutputs(tmp_path, "demo").write_text("metrics.json", "three")  # still its own
    (tmp_path / "notes.txt").symlink_to(tmp_path / "metrics.json")
    with pytest.raises(ForeignOutputError):
        OwnedOutputs(tmp_path, "demo").check(["notes.txt"])
    (tmp_path / LEDGER).write_text("not a ledger")
    with pytest.raises(ForeignOutputError, match="not the ledger"):
        OwnedOutputs(tmp_path, "demo")


@pytest.mark.parametrize("content", ["my own notes", '{"mine": 1}', '{"method": "straight"}'])
def test_eval_closed_loop_never_overwrites_an_inputs_file_it_did_not_write_records_or_not(tmp_path, content):
    """OUT/episodes/<method>.inputs.json is one of the evaluation's outputs, checked against the ledger like
    the others: before any episode ran (no records yet) as after."""
    out = tmp_path / "out"
    name = "episodes/always-left.inputs.json"  # the second method's: the first's is not written either
    (out / name).parent.mkdir(parents=True)
    (out / name).write_text(content)
    res = _eval(out)
    assert res.exit_code == 1 and res.output.startswith(f"Error: ForeignOutputError: {out / name} was not written "
                                                        "by `rivervln eval closed-loop`"), res.output
    assert _files(out) == {name: content.encode()}, "refused before any episode ran: nothing written"
    (out / name).unlink()
    assert _eval(out).exit_code == 0 and json.loads((out / name).read_text())["method"] == "always-left"
    ledger = json.loads((out / ".rivervln-outputs.json").read_text())
    assert {"episodes/straight.inputs.json", name} <= set(ledger["files"]), "written through the ledger"
    for key in ("episodes/straight.inputs.json", name):  # as an evaluation of before this check left them
        ledger["files"].pop(key)
    (out / ".rivervln-outputs.json").write_text(json.dumps(ledger))
    res = _eval(out)
    assert res.exit_code == 0, "its own inputs records, known by their content, resume: " + res.output


@pytest.mark.parametrize("kind", ["someone's folder", "a file", "a link"])
def test_the_model_selection_never_deletes_what_it_did_not_make(tiny, tmp_path, kind):
    """Each epoch's selection episodes go to OUT/selection/epoch_<k>, removed first (the candidate is new):
    only where that is a folder an evaluation made."""
    from rivervln.errors import CheckpointError
    from rivervln.evaluation.dagger import select_sr
    from rivervln.utils.owned_outputs import ForeignOutputError, OwnedOutputs

    where = tmp_path / "selection" / "epoch_1"
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("mine")
    where.parent.mkdir()
    if kind == "someone's folder":
        shutil.copytree(mine, where)
    elif kind == "a file":
        where.write_text("mine")
    else:
        where.symlink_to(mine, target_is_directory=True)
    candidate = tmp_path / "candidate"  # no checkpoint: an evaluation of it fails at once
    candidate.mkdir()
    before = _tree(tmp_path)
    score = select_sr(tiny, tmp_path / "selection", "pgt-nav", 1, 1)
    with pytest.raises(ForeignOutputError, match="epoch_1 was not made by"):
        score(candidate, 1)
    assert _tree(tmp_path) == before, "nothing removed, nothing written"
    if kind == "someone's folder":  # an evaluation's own folder is replaced
        shutil.rmtree(where)
        OwnedOutputs(where, "eval closed-loop").write_text("eval_info.json", "{}")
        with pytest.raises(CheckpointError, match="no checkpoint"):
            score(candidate, 1)
        assert not (where / "eval_info.json").exists()
