import csv
import json

import pytest
import torch

from rivervln.errors import ConfigError
from rivervln.policies.feature_samples import FeatureSamples
from rivervln.policies.registry import config_of
from rivervln.policies.training import TrainConfig, load_trained, train
from stand_in_backbones import MeanColourColumns as MeanColour

SMALL = dict(visual_dim=5, visual_tokens=2, dim=32, heads=4, layers=1, dropout=0.1)




def test_feature_samples(cached, text):
    data = FeatureSamples(cached, "train", MeanColour.name, text)
    s = data[0]
    assert s["visual"].shape == (20, 10) and s["grounding"].shape == (14,) and s["text"].shape == (384,)
    assert s["motion"].shape == (20, 4)
    assert not s["mask"][:-1].any() and s["visual"][:-1].abs().sum() == 0
    assert torch.equal(data[10]["grounding"], data[10]["grounding"]), "seeded noise per sample"


def test_train_checkpoint_and_resume_exactly(cached, text, tmp_path):
    policy = config_of("pgt-nav", **SMALL)
    cfg = TrainConfig.named("cpu", epochs=3, batch=16)
    once = tmp_path / "once"
    best = train(cached, once, policy, cfg, MeanColour.name, text, progress=False)
    rows = list(csv.DictReader((once / "metrics.csv").open()))
    assert [int(r["epoch"]) for r in rows] == [1, 2, 3] and float(rows[2]["train_loss"]) < float(rows[0]["train_loss"])
    assert best["epoch"] in (1, 2, 3) and best["val_teacher_ade"] > 0
    model, loaded = load_trained(once)
    assert loaded == policy
    twice = tmp_path / "twice"
    train(cached, twice, policy, TrainConfig.named("cpu", epochs=1, batch=16), MeanColour.name, text, progress=False)
    train(cached, twice, policy, cfg, MeanColour.name, text, progress=False)  # resumes at epoch 2
    a = torch.load(once / "last.pt", weights_only=True)["model"]
    b = torch.load(twice / "last.pt", weights_only=True)["model"]
    assert all(torch.equal(a[k], b[k]) for k in a), "a resumed run ends exactly where an unbroken one does"


class _Stopped(Exception):
    pass


def test_a_run_stopped_inside_its_first_epoch_resumes_as_itself(cached, text, tmp_path):
    """Stopped after its first candidate was written (the selection's episodes under way), before any
    last.pt of an epoch: the run resumes, and ends where an unbroken one does, one metrics row per epoch."""
    policy = config_of("pgt-nav", **SMALL)
    cfg = TrainConfig.named("cpu", epochs=2, batch=16)

    def scores(candidate, epoch):
        return 0.5 if epoch == 1 else 0.25

    def stops(candidate, epoch):
        assert (candidate / "model.safetensors").exists()
        raise _Stopped

    unbroken, broken = tmp_path / "unbroken", tmp_path / "broken"
    train(cached, unbroken, policy, cfg, MeanColour.name, text, progress=False, selector=scores)
    with pytest.raises(_Stopped):
        train(cached, broken, policy, cfg, MeanColour.name, text, progress=False, selector=stops)
    assert (broken / "candidate").exists() and torch.load(broken / "last.pt", weights_only=True)["epoch"] == 0
    best = train(cached, broken, policy, cfg, MeanColour.name, text, progress=False, selector=scores)
    assert best["epoch"] == 1 and best["val_sr"] == 0.5
    assert [int(r["epoch"]) for r in csv.DictReader((broken / "metrics.csv").open())] == [1, 2]
    a = torch.load(unbroken / "last.pt", weights_only=True)["model"]
    b = torch.load(broken / "last.pt", weights_only=True)["model"]
    assert all(torch.equal(a[k], b[k]) for k in a), "the resumed run ends exactly where the unbroken one does"


def test_a_resumed_run_logs_each_epoch_once(cached, text, tmp_path):
    """A row logged after the resume state's epoch (a run stopped between the two writes) is dropped."""
    policy = config_of("pgt-nav", **SMALL)
    out = tmp_path / "run"
    train(cached, out, policy, TrainConfig.named("cpu", epochs=1, batch=16), MeanColour.name, text, progress=False)
    log = out / "metrics.csv"
    rows = log.read_text().splitlines()
    log.write_text("\n".join([*rows, rows[1].replace("1,", "2,", 1)]) + "\n")  # epoch 2's row, no epoch-2 state
    train(cached, out, policy, TrainConfig.named("cpu", epochs=2, batch=16), MeanColour.name, text, progress=False)
    assert [int(r["epoch"]) for r in csv.DictReader(log.open())] == [1, 2]


def test_resume_refuses_another_policys_run(cached, text, tmp_path):
    policy = config_of("pgt-nav", **SMALL)
    out = tmp_path / "run"
    train(cached, out, policy, TrainConfig.named("cpu", epochs=1, batch=16), MeanColour.name, text, progress=False)
    other = config_of("pgt-nav", **SMALL, target_fix=True, grounding_dim=17)
    with pytest.raises(ConfigError, match="grounding_dim, target_fix"):
        train(cached, out, other, TrainConfig.named("cpu", epochs=2, batch=16), MeanColour.name, text, progress=False)
    (out / "config.json").unlink()  # no checkpoint beside it: the resume state's own record of its inputs names it
    with pytest.raises(ConfigError, match="grounding_dim, target_fix"):
        train(cached, out, other, TrainConfig.named("cpu", epochs=2, batch=16), MeanColour.name, text, progress=False)
    last = torch.load(out / "last.pt", weights_only=True)
    torch.save(last | {"model": dict(list(last["model"].items())[1:])}, out / "last.pt")  # the weights themselves
    with pytest.raises(ConfigError, match="another model's weights"):
        train(cached, out, policy, TrainConfig.named("cpu", epochs=2, batch=16), MeanColour.name, text, progress=False)


def test_named_configs():
    assert TrainConfig.named("paper").epochs == 200 and TrainConfig.named("paper").grad_accum == 4
    with pytest.raises(ConfigError):
        TrainConfig.named("gpu-farm")


def test_unknown_phase_source_is_refused_before_any_work(cached, text, tmp_path):
    policy = config_of("pgt-nav", **SMALL)
    with pytest.raises(ConfigError, match="phases"):
        train(cached, tmp_path / "run", policy, TrainConfig.named("cpu", phases="psychic"), MeanColour.name, text,
              progress=False)
    assert not (tmp_path / "run" / "metrics.csv").exists()
    remembering = config_of("pgt-nav", grounding_memory=True, **SMALL)
    with pytest.raises(ConfigError, match="online"):
        train(cached, tmp_path / "run", remembering, TrainConfig.named("cpu"), MeanColour.name, text, progress=False)


def test_one_instruction_per_frame(cached, text):
    data = FeatureSamples(cached, "train", MeanColour.name, text)
    picked = data.one_instruction_per_frame(3)
    frames = [data.index[i][:2] for i in picked]
    assert len(frames) == len(set(frames)) == sum(ep.n_frames for ep in data.episodes), "every frame once"
    assert picked == data.one_instruction_per_frame(3)
    other = data.one_instruction_per_frame(4)
    assert picked != other and {data.index[i][2] for i in picked} == {0, 1, 2, 3}


def test_nan_features_are_refused_before_training_and_keep_no_checkpoint(cached, text, tmp_path):
    import shutil

    import numpy as np

    from rivervln.data import DatasetFormatError, RiverVLNDataset
    from rivervln.perception.feature_cache import feature_path

    data = tmp_path / "data"
    shutil.copytree(cached, data)
    for rid in RiverVLNDataset(data).route_ids("train"):
        path = feature_path(data, MeanColour.name, rid)
        np.save(path, np.full_like(np.load(path), np.nan))
    out = tmp_path / "run"
    policy = config_of("pgt-nav", **SMALL)
    with pytest.raises(DatasetFormatError, match="not finite"):
        train(data, out, policy, TrainConfig.named("cpu", epochs=2, batch=16), MeanColour.name, text, progress=False)
    assert not (out / "model.safetensors").exists() and not (out / "last.pt").exists(), "no NaN model kept as the best"


def test_a_diverging_run_stops_with_a_named_error_and_keeps_no_checkpoint(cached, text, tmp_path):
    from rivervln.errors import TrainingDiverged

    out = tmp_path / "run"
    policy = config_of("pgt-nav", **SMALL)
    cfg = TrainConfig.named("cpu", epochs=3, batch=16)
    object.__setattr__(cfg, "lr", 1e35)  # past TrainConfig's range, which refuses it: the surest divergence
    with pytest.raises(TrainingDiverged, match="epoch"):
        train(cached, out, policy, cfg, MeanColour.name, text, progress=False)
    assert not (out / "model.safetensors").exists() and not (out / "last.pt").exists(), "no NaN model kept as the best"


def test_nan_weights_do_not_load(cached, text, tmp_path):
    from rivervln.errors import CheckpointError
    from rivervln.policies import checkpoint

    out = tmp_path / "run"
    policy = config_of("pgt-nav", **SMALL)
    train(cached, out, policy, TrainConfig.named("cpu", epochs=1, batch=16), MeanColour.name, text, progress=False)
    from safetensors.torch import load_file, save_file

    state = load_file(out / "model.safetensors")
    key = next(k for k, v in state.items() if v.is_floating_point())
    state[key] = state[key] * float("nan")
    save_file(state, out / "model.safetensors")
    with pytest.raises(CheckpointError, match="NaN or infinite weights"):
        checkpoint.load(out, backbone=MeanColour.name)


@pytest.mark.parametrize("damage", ["truncated", "garbage", "not a dict", "no epoch", "negative epoch",
                                    "best not json", "nan best", "inf best", "best without val_loss",
                                    "best of a later epoch", "no best", "nan weights", "nan optimiser moments"])
def test_damaged_resume_state_is_a_named_error_not_a_traceback(cached, text, tmp_path, damage):
    from rivervln.errors import CheckpointError

    out = tmp_path / "run"
    policy = config_of("pgt-nav", **SMALL)
    cfg = TrainConfig.named("cpu", epochs=1, batch=16)
    train(cached, out, policy, cfg, MeanColour.name, text, progress=False)
    last = out / "last.pt"
    saved = torch.load(last, weights_only=True)
    if damage == "truncated":
        last.write_bytes(last.read_bytes()[:200])
    elif damage == "garbage":
        last.write_bytes(b"\x00not a torch file" * 10)
    elif damage == "not a dict":
        torch.save([1, 2, 3], last)
    elif damage == "no epoch":
        torch.save({k: v for k, v in saved.items() if k != "epoch"}, last)
    elif damage == "negative epoch":
        torch.save(saved | {"epoch": -3}, last)
    elif damage == "best not json":
        torch.save(saved | {"best": "{not json"}, last)
    elif damage in ("nan best", "inf best", "best without val_loss", "best of a later epoch"):
        best = json.loads(saved["best"])
        changed = {"nan best": best | {"val_loss": float("nan")}, "inf best": best | {"train_loss": float("inf")},
                   "best without val_loss": {k: v for k, v in best.items() if k != "val_loss"},
                   "best of a later epoch": best | {"epoch": 7}}[damage]
        torch.save(saved | {"best": json.dumps(changed)}, last)
    elif damage == "no best":
        torch.save(saved | {"best": ""}, last)
    elif damage == "nan weights":
        key = next(k for k, v in saved["model"].items() if v.is_floating_point())
        torch.save(saved | {"model": saved["model"] | {key: saved["model"][key] * float("nan")}}, last)
    else:
        moments = next(iter(saved["optim"]["state"].values()))
        moments["exp_avg"] = moments["exp_avg"] * float("nan")
        torch.save(saved, last)
    says = {"nan best": "val_loss is nan", "inf best": "train_loss is inf", "best without val_loss": "lacks",
            "best of a later epoch": "epoch 7", "no best": "no best row", "nan weights": "model state",
            "nan optimiser moments": "optimiser"}.get(damage, "")
    with pytest.raises(CheckpointError, match=f"damaged resume state.*{says}"):
        train(cached, out, policy, TrainConfig.named("cpu", epochs=2, batch=16), MeanColour.name, text,
              progress=False)
