"""A resumed `train` continues only its own run: every input the run was started with (data, method, policy
and training configuration, seed, backbone, --init, selection) must be this run's, its resume state must
be at an epoch the run can have reached, and no dataset is counted twice."""
import shutil

import pytest
import torch

from dataset_variants import other_dataset
from rivervln.errors import CheckpointError, ConfigError
from rivervln.policies.registry import config_of
from rivervln.policies.training import TrainConfig, train
from stand_in_backbones import MeanColourColumns as MeanColour

SMALL = dict(visual_dim=5, visual_tokens=2, dim=32, heads=4, layers=1, dropout=0.1)
POLICY = config_of("pgt-nav", **SMALL)


def _cfg(**changes):
    return TrainConfig.named("cpu", **({"epochs": 1, "batch": 16} | changes))




@pytest.fixture(scope="module")
def started(cached, text, tmp_path_factory):
    """A run of one epoch: resumable (with --epochs 2 or more it goes on)."""
    out = tmp_path_factory.mktemp("started") / "run"
    train(cached, out, POLICY, _cfg(), MeanColour.name, text, progress=False)
    return out


def _files(root):
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture()
def run(started, tmp_path):
    out = tmp_path / "run"
    shutil.copytree(started, out)
    return out


CHANGES = {  # a changed input -> what the refusal names
    "seed": (lambda c, t: {"cfg": _cfg(seed=1)}, r"seed \(0 then, 1 now\)"),
    "lr": (lambda c, t: {"cfg": _cfg(lr=1e-2)}, r"lr \(0\.0003 then, 0\.01 now\)"),
    "batch": (lambda c, t: {"cfg": _cfg(batch=8)}, "batch"),
    "one instruction per frame": (lambda c, t: {"cfg": _cfg(one_instruction_per_frame=False)},
                                  "one_instruction_per_frame"),
    "grounding noise": (lambda c, t: {"cfg": _cfg(grounding_noise=0.5)}, "grounding_noise"),
    "method": (lambda c, t: {"policy": config_of("no-phase", **SMALL)}, "method"),
    "policy": (lambda c, t: {"policy": config_of("pgt-nav", **SMALL, target_fix=True,
                                                               grounding_dim=17)},
               "policy configuration.*grounding_dim, target_fix"),
    "backbone": (lambda c, t: {"backbone": "mean-colour-other"}, "backbone"),
    "data": (lambda c, t: {"root": other_dataset(c, t)}, r"data \(--data, --extra-data\)"),
    "extra data": (lambda c, t: {"root": [c, other_dataset(c, t)]}, r"data \(--data, --extra-data\)"),
    "init": (lambda c, t: {"init": "STARTED"}, "--init"),
    "selection": (lambda c, t: {"selector": lambda candidate, epoch: 0.0}, "selection"),
}


@pytest.mark.parametrize("change", list(CHANGES))
def test_a_resume_with_another_input_is_refused_naming_it(cached, text, run, started, tmp_path, change):
    make, names = CHANGES[change]
    args = {"root": cached, "policy": POLICY, "cfg": _cfg(), "backbone": MeanColour.name, "init": None,
            "selector": None} | make(cached, tmp_path)
    if args["init"] == "STARTED":
        args["init"] = started
    before = _files(run)
    with pytest.raises(ConfigError, match=names) as caught:
        train(args["root"], run, args["policy"], args["cfg"], args["backbone"], text, progress=False,
              init=args["init"], selector=args["selector"])
    assert "new --out" in str(caught.value) and f"delete {run}" in str(caught.value)
    assert _files(run) == before, "nothing written: the run is left as it was"
    assert train(cached, run, POLICY, _cfg(), MeanColour.name, text, progress=False)["epoch"] == 1, \
        "its own inputs resume it (finished: nothing more to do)"


def test_data_is_known_by_its_content_not_its_path(cached, text, run, tmp_path):
    with pytest.raises(ConfigError, match="data"):
        train(other_dataset(cached, tmp_path), run, POLICY, _cfg(), MeanColour.name, text, progress=False)
    moved = tmp_path / "moved"
    shutil.copytree(cached, moved)  # the same dataset in another folder is the same data
    assert train(moved, run, POLICY, _cfg(), MeanColour.name, text, progress=False)["epoch"] == 1


def test_a_resume_state_that_records_no_inputs_is_refused(cached, text, run):
    last = run / "last.pt"
    saved = torch.load(last, weights_only=True)
    torch.save({k: v for k, v in saved.items() if k != "inputs"}, last)  # a rivervln before the inputs were kept
    with pytest.raises(ConfigError, match="records no inputs"):
        train(cached, run, POLICY, _cfg(epochs=2), MeanColour.name, text, progress=False)


@pytest.mark.parametrize("epoch", [10**12, 3, 2.5, True, "1"])
def test_a_resume_state_at_an_epoch_the_run_cannot_have_reached_is_refused(cached, text, run, epoch):
    last = run / "last.pt"
    torch.save(torch.load(last, weights_only=True) | {"epoch": epoch}, last)
    before = _files(run)
    with pytest.raises(CheckpointError, match=f"{last}: .*epoch"):
        train(cached, run, POLICY, _cfg(epochs=2), MeanColour.name, text, progress=False)
    assert _files(run) == before


@pytest.mark.parametrize("how", ["twice", "a link to it", "a copy of it"])
def test_one_dataset_named_twice_is_refused_not_counted_twice(cached, text, tmp_path, how):
    if how == "twice":
        again = cached
    elif how == "a link to it":
        again = tmp_path / "link"
        again.symlink_to(cached, target_is_directory=True)
    else:
        again = tmp_path / "copy"
        shutil.copytree(cached, again)
    out = tmp_path / "run"
    with pytest.raises(ConfigError, match=f"{again}.* is the same dataset as .*{cached}.*twice"):
        train([cached, again], out, POLICY, _cfg(), MeanColour.name, text, progress=False)
    assert not out.exists(), "refused before anything is written"


def test_the_cli_refuses_a_resume_with_another_seed_and_extra_data_naming_data(cached, started, tmp_path):
    from click.testing import CliRunner

    from rivervln.cli import main

    run = tmp_path / "run"
    shutil.copytree(started, run)
    res = CliRunner().invoke(main, ["train", "--data", str(cached), "--out", str(run), "--seed", "3", "--epochs", "2"])
    assert res.exit_code == 1 and res.output.startswith("Error: ConfigError: ") and "seed (0 then, 3 now)" in \
        res.output and len(res.output.strip().splitlines()) == 1, res.output
    res = CliRunner().invoke(main, ["train", "--data", str(cached), "--extra-data", str(cached), "--out",
                                    str(tmp_path / "new")])
    assert res.exit_code == 1 and "is the same dataset as" in res.output, res.output
    assert not (tmp_path / "new").exists()
