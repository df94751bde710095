"""A resumed `dagger` continues only its own run: its finished rounds are kept only where the run's every
input (data, method, β of each round, epochs, routes, selection, seed, --init, training configuration) is
this run's; and the best round is one of this run's rounds."""
import shutil

import pytest

from dataset_variants import other_dataset
from rivervln.errors import ConfigError
from rivervln.evaluation.dagger import DaggerConfig, dagger_inputs, run_dagger
from rivervln.policies.training import TrainConfig
from rivervln.utils.owned_outputs import OwnedOutputs

CFG = DaggerConfig(rounds=1, betas=(0.5,), workers=1)
TRAIN = TrainConfig.named("cpu")


def _files(root):
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _finished(out, data, rounds=(0, 1), inputs=True, cfg=CFG):
    """OUT as a DAgger run of ``cfg`` on ``data`` leaves it with ``rounds`` finished (Val SR rising)."""
    rows = [{"round": k, "beta": cfg.beta(k) if k else None, "val_sr": 0.1 * (k + 1)} for k in rounds]
    log = {"rounds": rows} | ({"inputs": dagger_inputs(data, "pgt-nav", cfg, TRAIN, None)} if inputs else {})
    OwnedOutputs(out, "dagger").write_json("dagger.json", log)
    for k in rounds:
        (out / f"round_{k}").mkdir(parents=True)
        (out / f"round_{k}" / "model.safetensors").write_text(f"round {k}")


CHANGES = {  # -> (run_dagger's arguments changed, what the refusal names)
    "data": (lambda tiny, tmp: {"data": other_dataset(tiny, tmp)}, r"data \(--data"),
    "method": (lambda tiny, tmp: {"method": "no-phase"}, r"method \(\"pgt-nav\" then, \"no-phase\" now\)"),
    "betas": (lambda tiny, tmp: {"cfg": DaggerConfig(rounds=1, betas=(0.25,), workers=1)},
              r"betas \(round 1: 0.5 then, 0.25 now\)"),
    "init epochs": (lambda tiny, tmp: {"cfg": DaggerConfig(rounds=1, betas=(0.5,), init_epochs=2, workers=1)},
                    r"init_epochs \(4 then, 2 now\)"),
    "routes": (lambda tiny, tmp: {"cfg": DaggerConfig(rounds=1, betas=(0.5,), routes=2, workers=1)}, "routes"),
    "seed": (lambda tiny, tmp: {"cfg": DaggerConfig(rounds=1, betas=(0.5,), seed=4, workers=1)}, "seed"),
    "selection": (lambda tiny, tmp: {"cfg": DaggerConfig(rounds=1, betas=(0.5,), selection_trials=5, workers=1)},
                  "selection_trials"),
    "training configuration": (lambda tiny, tmp: {"train_cfg": TrainConfig.named("paper")}, "lr"),
    "init": (lambda tiny, tmp: {"init": tmp / "out" / "round_0"}, "--init"),
}


@pytest.mark.parametrize("change", list(CHANGES))
def test_a_resume_with_another_input_is_refused_naming_it(tiny, tmp_path, change):
    out = tmp_path / "out"
    _finished(out, tiny)
    make, names = CHANGES[change]
    args = {"data": tiny, "method": "pgt-nav", "cfg": CFG, "train_cfg": TRAIN, "init": None} | make(tiny, tmp_path)
    before = _files(out)
    with pytest.raises(ConfigError, match=names) as caught:
        run_dagger(args["data"], out, args["method"], args["cfg"], args["train_cfg"], args["init"], progress=False)
    assert f"new --out, or delete {out}" in str(caught.value)
    assert _files(out) == before, "refused before anything runs or is written"


def test_a_log_that_records_no_inputs_is_refused(tiny, tmp_path):
    out = tmp_path / "out"
    _finished(out, tiny, inputs=False)
    before = _files(out)
    with pytest.raises(ConfigError, match="records no inputs"):
        run_dagger(tiny, out, "pgt-nav", CFG, TRAIN, None, progress=False)
    assert _files(out) == before


def test_the_same_inputs_resume_and_the_best_round_is_one_of_this_runs(tiny, tmp_path):
    out = tmp_path / "out"
    three = DaggerConfig(rounds=2, betas=(0.5,), workers=1)
    _finished(out, tiny, rounds=(0, 1, 2), cfg=three)  # round 2 has the best Val SR
    moved = tmp_path / "moved"
    shutil.copytree(tiny, moved)  # the same dataset elsewhere is the same data
    result = run_dagger(moved, out, "pgt-nav", CFG, TRAIN, None, progress=False)  # rounds 0-1 of them
    assert result["best_round"] == 1 and [r["round"] for r in result["rounds"]] == [0, 1]
    assert (out / "best" / "model.safetensors").read_text() == "round 1"
