"""A resumed `train` continues only its own run: every input the run was started with (data, method, policy
and training configuration, seed, backbone, --init, selection) must be this run's, its resume state must
be at an epoch the run can have reached, and no dataset is counted twice."""
import shutil

import pytest
import torch
from checkpoint_helpers import deflated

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


def _no_train_routes(cached, tmp_path):
    """A dataset whose manifest lists no route in any split (``cached``'s manifest, emptied)."""
    import json

    empty = tmp_path / "empty"
    (empty / "routes").mkdir(parents=True)
    manifest = json.loads((cached / "dataset.json").read_text())
    manifest |= {"splits": {split: [] for split in manifest["splits"]}, "episode_sha256": {}}
    (empty / "dataset.json").write_text(json.dumps(manifest))
    return empty


def test_extra_data_without_train_routes_is_refused_naming_it(cached, text, tmp_path):
    from click.testing import CliRunner

    from rivervln.cli import main

    empty, out = _no_train_routes(cached, tmp_path), tmp_path / "run"
    with pytest.raises(ConfigError, match=f"{empty} holds no train routes"):
        train([cached, empty], out, POLICY, _cfg(), MeanColour.name, text, progress=False)
    assert not out.exists(), "refused before anything is written"
    res = CliRunner().invoke(main, ["train", "--data", str(cached), "--extra-data", str(empty), "--out", str(out)])
    assert res.exit_code == 1 and res.output.startswith("Error: ConfigError: ") and f"{empty} holds no train routes" \
        in res.output, res.output
    assert not out.exists()


# --- cached features, and a resume state bounded by what the run's state can be (issue 34's re-probe) ---------


@pytest.fixture(scope="module")
def features_run(cached, text, tmp_path_factory):
    """A dataset of its own (a copy of the tiny one and its features) and a one-epoch run on it."""
    base = tmp_path_factory.mktemp("features_run")
    shutil.copytree(cached, base / "data")
    train(base / "data", base / "run", POLICY, _cfg(), MeanColour.name, text, progress=False)
    return base


def _edit_features(data, split, how):
    import numpy as np

    from rivervln.data import RiverVLNDataset
    from rivervln.perception.feature_cache import feature_path

    path = feature_path(data, MeanColour.name, RiverVLNDataset(data).route_ids(split)[0])
    feats = np.load(path)
    if how == "edited":
        feats[0, 0] += np.float16(0.5)
    with open(path, "wb") as fh:  # "re-made": the same values written again (a new file, a new mtime)
        np.save(fh, feats)


@pytest.mark.parametrize("split, how, refused", [("train", "edited", True), ("val", "edited", True),
                                                 ("train", "re-made", False), ("test-unseen", "edited", False)])
def test_a_resume_on_cached_features_changed_since_the_run_began_is_refused(features_run, text, tmp_path, split, how,
                                                                            refused):
    shutil.copytree(features_run, tmp_path / "c")
    data, out = tmp_path / "c" / "data", tmp_path / "c" / "run"
    _edit_features(data, split, how)
    before = _files(out)
    if not refused:  # features training does not read, or the same bytes again: the run goes on
        assert train(data, out, POLICY, _cfg(epochs=2), MeanColour.name, text, progress=False)["epoch"] in (1, 2)
        return
    with pytest.raises(ConfigError, match=r"cached features .*new --out") as caught:
        train(data, out, POLICY, _cfg(epochs=2), MeanColour.name, text, progress=False)
    assert "data (--data" not in str(caught.value), "the manifest is the same: only the features differ"
    assert _files(out) == before


def test_a_resume_state_that_inflates_past_the_runs_state_is_refused_before_it_is_read(cached, text, run,
                                                                                      monkeypatch):
    import io

    last = run / "last.pt"
    saved = torch.load(last, weights_only=True)
    buf = io.BytesIO()
    torch.save(saved | {"model": saved["model"] | {"padding": torch.zeros(16 * 2**20)}}, buf)  # 64 MiB of zeros
    last.write_bytes(deflated(buf.getvalue()))
    assert last.stat().st_size < 2**20
    before = _files(run)
    monkeypatch.setattr(torch, "load", lambda *a, **k: pytest.fail("torch.load reached"))
    with pytest.raises(CheckpointError, match=f"{last}: .*uncompressed, more than the .* model and optimiser state"):
        train(cached, run, POLICY, _cfg(epochs=2), MeanColour.name, text, progress=False)
    assert _files(run) == before


def test_a_resume_state_that_is_a_fifo_is_refused_unread(cached, text, run):
    import os
    import signal

    (run / "last.pt").unlink()
    os.mkfifo(run / "last.pt")

    def blocked(*_):
        raise TimeoutError("last.pt was opened: a FIFO blocks")

    old = signal.signal(signal.SIGALRM, blocked)
    signal.alarm(20)
    try:
        with pytest.raises(CheckpointError, match="not a regular file"):
            train(cached, run, POLICY, _cfg(epochs=2), MeanColour.name, text, progress=False)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def _first_weight(state):
    return next(k for k, v in state.items() if v.dim() == 2)


RESUME_DTYPES = {  # a resume state's tensor replaced -> what the refusal names
    "complex NaN weights": (lambda s: s | {"model": s["model"] | {(k := _first_weight(s["model"])): torch.complex(
        s["model"][k], torch.full_like(s["model"][k], float("nan")))}}, "model state's .* dtype complex64"),
    "integer weights": (lambda s: s | {"model": s["model"] | {(k := _first_weight(s["model"])): s["model"][k].long()}},
                        "model state's .* dtype int64"),
    "boolean weights": (lambda s: s | {"model": s["model"] | {(k := _first_weight(s["model"])): s["model"][k] > 0}},
                        "dtype bool"),
    "complex moments": (lambda s: _moments(s, lambda m: torch.complex(m, torch.full_like(m, float("nan")))),
                        "optimiser.* dtype complex64"),
    "NaN learning rate": (lambda s: s | {"optim": s["optim"] | {"param_groups": [
        s["optim"]["param_groups"][0] | {"lr": float("nan")}]}}, "'lr' is nan"),
}


def _moments(saved, change):
    moments = next(iter(saved["optim"]["state"].values()))
    moments["exp_avg"] = change(moments["exp_avg"])
    return saved


@pytest.mark.parametrize("damage", list(RESUME_DTYPES))
def test_a_resume_state_of_complex_integer_or_nan_numbers_is_refused(cached, text, run, damage):
    change, says = RESUME_DTYPES[damage]
    last = run / "last.pt"
    torch.save(change(torch.load(last, weights_only=True)), last)
    before = _files(run)
    with pytest.raises(CheckpointError, match=f"damaged resume state.*{says}"):
        train(cached, run, POLICY, _cfg(epochs=2), MeanColour.name, text, progress=False)
    assert _files(run) == before
