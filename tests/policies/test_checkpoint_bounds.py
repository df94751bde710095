"""Issue 34's re-probe of checkpoints: the converter leaves a version-3 folder alone, reads its config bounded
and writes nothing that is not whole; every weight is a finite float (no complex, integer, boolean or unknown
dtype); a torch file inflates no further than its model's state can be; a checkpoint's backbone is a name;
integers of hundreds of digits are named errors, quoted in at most about 40 characters."""
import contextlib
import importlib.util
import io
import json
import os
import re
import shutil
import signal
import struct
from dataclasses import asdict
from pathlib import Path

import pytest
import torch
from checkpoint_helpers import deflated, save_tiny
from safetensors.torch import load_file, save_file

from rivervln.config import QUOTE_LIMIT, quoted
from rivervln.errors import CheckpointError, ConfigError
from rivervln.policies import checkpoint
from rivervln.policies.factory import SHIPPED_CHECKPOINTS
from rivervln.policies.processor import IncrementStats
from rivervln.policies.registry import METHOD_NAMES
from rivervln.policies.training import TrainConfig, load_trained

ROOT = Path(__file__).resolve().parents[2]
WEIGHTS = checkpoint.WEIGHTS_FILE
LONG_DIGITS = re.compile(r"\d{60}")  # a number echoed past the quote limit


def _save(directory, method="pgt-nav"):
    return save_tiny(directory, method)


def _converter():
    spec = importlib.util.spec_from_file_location("convert_checkpoints", ROOT / "scripts" / "convert_checkpoints.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.convert


def _files(root: Path) -> dict:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _rewrite(d, **changes):
    meta = json.loads((d / "config.json").read_text())
    (d / "config.json").write_text(json.dumps(meta | changes))


def _version_2(d, state: dict | None = None):
    """``d`` (a version-3 checkpoint) as version 2 wrote it: its weights (or ``state``) in model.pt."""
    state = load_file(d / WEIGHTS) if state is None else state
    (d / WEIGHTS).unlink()
    torch.save(state, d / "model.pt")
    _rewrite(d, version=2, data="/some/machine/datasets/paper")
    return d


@contextlib.contextmanager
def _deadline(seconds: int = 20):
    """Fail (not hang) where a read blocks: the bug these tests guard against."""
    def expired(*_):
        raise TimeoutError("blocked: the file was read unbounded")

    old = signal.signal(signal.SIGALRM, expired)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def _torch_bytes(obj) -> bytes:
    buf = io.BytesIO()
    torch.save(obj, buf)
    return buf.getvalue()


# --- the converter ------------------------------------------------------------------------------------------


def test_a_version_3_folder_with_a_stray_model_pt_is_left_as_it_is(tmp_path):
    d = _save(tmp_path / "v3")
    other = {k: torch.zeros_like(v) for k, v in load_file(d / WEIGHTS).items()}
    torch.save(other, d / "model.pt")
    before = _files(d)
    with pytest.raises(CheckpointError, match="already version 3 .* also holds model.pt.* nothing was changed"):
        _converter()(d)
    assert _files(d) == before, "model.safetensors not replaced, model.pt not deleted"
    (d / "model.pt").write_bytes(b"not a torch file")
    with pytest.raises(CheckpointError, match="already version 3"):
        _converter()(d)
    assert (d / "model.pt").read_bytes() == b"not a torch file"


def test_a_version_3_folder_whose_model_pt_is_its_weights_is_finished(tmp_path):
    """A conversion killed after its config was written: model.pt holds exactly model.safetensors' tensors."""
    d = _save(tmp_path / "v3")
    weights = (d / WEIGHTS).read_bytes()
    torch.save(load_file(d / WEIGHTS), d / "model.pt")
    assert "finished an interrupted conversion" in _converter()(d)
    assert sorted(p.name for p in d.iterdir()) == ["config.json", WEIGHTS] and (d / WEIGHTS).read_bytes() == weights


def test_a_version_2_folder_with_a_foreign_model_safetensors_is_refused_untouched(tmp_path):
    d = _version_2(_save(tmp_path / "v2"))
    save_file({k: torch.zeros_like(v) for k, v in torch.load(d / "model.pt").items()}, d / WEIGHTS)
    before = _files(d)
    with pytest.raises(CheckpointError, match="other weights.*overwrites no file it did not write"):
        _converter()(d)
    assert _files(d) == before


@pytest.mark.parametrize("kind", ["dev-zero", "fifo"])
def test_the_converter_reads_config_json_bounded(tmp_path, kind):
    d = _version_2(_save(tmp_path / "c"))
    (d / "config.json").unlink()
    if kind == "dev-zero":
        (d / "config.json").symlink_to("/dev/zero")
    else:
        os.mkfifo(d / "config.json")
    with _deadline(), pytest.raises(CheckpointError, match="not a regular file"):
        _converter()(d)
    assert (d / "model.pt").exists() and not (d / WEIGHTS).exists()


def _v1(d, **policy_changes):
    """``d`` as a version-1 checkpoint: the statistics in the policy config, no format, no method."""
    meta = json.loads((d / "config.json").read_text())
    policy = meta["policy"] | {"increment_mean": [0.99, 0.0, 0.0], "increment_std": [0.05, 0.02, 0.03]}
    (d / "config.json").write_text(json.dumps({"policy": policy | policy_changes, "train": meta["train"],
                                               "data": "/x/paper", "backbone": meta["backbone"]}))


BAD_CONFIGS = {  # how a version-2 (or 1) config is damaged -> what the refusal says
    "deeply nested": (lambda d: (d / "config.json").write_text("[" * 100_000 + "]" * 100_000), "nested too deeply"),
    "string stats": (lambda d: _rewrite(d, processor={"increment_mean": "abc", "increment_std": [1, 1, 1]}),
                     "increment_mean is 'abc'"),
    "digit-string stats": (lambda d: _rewrite(d, processor={"increment_mean": "123", "increment_std": [1, 1, 1]}),
                           "not three finite numbers"),
    "huge stats": (lambda d: _rewrite(d, processor={"increment_mean": [10**400, 0, 0], "increment_std": [1, 1, 1]}),
                   "not three finite numbers"),
    "stats a number": (lambda d: _rewrite(d, processor=5), "'processor' must be an object"),
    "policy a list": (lambda d: _rewrite(d, policy=[1, 2]), "'policy' must be an object"),
    "huge dropout": (lambda d: _rewrite(d, policy=json.loads((d / "config.json").read_text())["policy"]
                                        | {"dropout": 10**400}), "dropout must be in"),
    "backbone a list": (lambda d: _rewrite(d, backbone=["a"]), "'backbone' must be the name"),
    "no train": (lambda d: (_v1(d), _drop(d, "train")), "lacks 'train'"),
    "v1 string stats": (lambda d: _v1(d, increment_mean="0.99,0,0"), "increment_mean is '0.99,0,0'"),
    "v1 policy a list": (lambda d: (d / "config.json").write_text(json.dumps({"policy": [1], "train": {}})),
                         "'policy' is \\[1\\], not an object"),
    "data a number": (lambda d: _rewrite(d, data=7), "'data' is 7"),
}


def _drop(d, key):
    meta = json.loads((d / "config.json").read_text())
    meta.pop(key)
    (d / "config.json").write_text(json.dumps(meta))


@pytest.mark.parametrize("damage", list(BAD_CONFIGS))
def test_a_config_of_wrong_types_is_a_named_error_and_the_folder_is_left_as_it_was(tmp_path, damage):
    edit, says = BAD_CONFIGS[damage]
    d = _version_2(_save(tmp_path / "c"))
    edit(d)
    before = _files(d)
    with pytest.raises(CheckpointError, match=says) as caught:
        _converter()(d)
    assert not LONG_DIGITS.search(str(caught.value)), "a huge number is not echoed"
    assert _files(d) == before


def test_a_deflated_model_pt_that_inflates_past_its_model_is_refused_before_it_is_read(tmp_path, monkeypatch):
    d = _version_2(_save(tmp_path / "bomb"))
    state = torch.load(d / "model.pt") | {"padding": torch.zeros(16 * 2**20)}  # 64 MiB of zeros
    (d / "model.pt").write_bytes(deflated(_torch_bytes(state)))
    assert (d / "model.pt").stat().st_size < 2**20
    before = _files(d)
    monkeypatch.setattr(torch, "load", lambda *a, **k: pytest.fail("torch.load reached"))
    with pytest.raises(CheckpointError, match="uncompressed, more than"):
        _converter()(d)
    assert _files(d) == before, "no 64 MiB model.safetensors left behind, the config as it was"


@pytest.mark.parametrize("bad", ["nan", "complex nan", "int", "extra tensor"])
def test_a_model_pt_of_bad_weights_is_refused_before_anything_is_written(tmp_path, bad):
    d = _save(tmp_path / "w")
    state = load_file(d / WEIGHTS)
    key = next(iter(state))
    if bad == "nan":
        state[key] = state[key] * float("nan")
    elif bad == "complex nan":
        state[key] = torch.complex(state[key], torch.full_like(state[key], float("nan")))
    elif bad == "int":
        state[key] = state[key].long()
    else:
        state["stray"] = torch.zeros(3)
    _version_2(d, state)
    before = _files(d)
    with pytest.raises(CheckpointError, match="NaN|dtype|does not fit"):
        _converter()(d)
    assert _files(d) == before, "no model.safetensors, no version-3 config of weights that do not load"


# --- dtypes -------------------------------------------------------------------------------------------------


def _tensor_edit(d, change):
    state = load_file(d / WEIGHTS)
    key = next(k for k, v in state.items() if v.dim() == 2)
    save_file(state | {key: change(state[key])}, d / WEIGHTS)


DTYPES = {
    "complex with NaN imaginary parts": (lambda v: torch.complex(v, torch.full_like(v, float("nan"))), "'C64'"),
    "complex": (lambda v: torch.complex(v, torch.zeros_like(v)), "'C64'"),
    "int64": (lambda v: (v * 100).long(), "'I64'"),
    "int8": (lambda v: v.to(torch.int8), "'I8'"),
    "bool": (lambda v: v > 0, "'BOOL'"),
    "float8": (lambda v: v.to(torch.float8_e4m3fn), "'F8_E4M3'"),
    "float64 overflowing float32": (lambda v: v.double() * 1e300, "NaN or infinite"),
}


@pytest.mark.parametrize("dtype", list(DTYPES))
def test_a_weight_of_a_dtype_the_parameter_does_not_take_is_refused(tmp_path, dtype):
    change, says = DTYPES[dtype]
    d = _save(tmp_path / "d")
    _tensor_edit(d, change)
    with pytest.raises(CheckpointError, match=says):
        checkpoint.load(d)


def _with_dtype(d, dtype: str):
    """``d``'s weights file with its first tensor's header dtype replaced (its bytes cut to fit)."""
    raw = (d / WEIGHTS).read_bytes()
    (size,) = struct.unpack("<Q", raw[:8])
    header = json.loads(raw[8:8 + size])
    header["w"] = {"dtype": dtype, "shape": [8], "data_offsets": [0, 8]}
    for k, v in header.items():
        if k not in ("__metadata__", "w"):
            v["data_offsets"] = [o + 8 for o in v["data_offsets"]]
    text = json.dumps(header).encode()
    (d / WEIGHTS).write_bytes(struct.pack("<Q", len(text)) + text + bytes(8) + raw[8 + size:])


@pytest.mark.parametrize("dtype", ["F4", "F6_E2M3", "F6_E3M2", "F8_E8M0", "F8_E4M3", "I64", "BOOL", "C64",
                                   "NOT_A_DTYPE", 7])
def test_a_safetensors_dtype_the_loader_does_not_take_is_a_named_error(tmp_path, dtype):
    d = _save(tmp_path / "h")
    _with_dtype(d, dtype)
    with pytest.raises(CheckpointError, match=f"tensor 'w' is of dtype {re.escape(repr(dtype))}"):
        checkpoint.load(d)


@pytest.mark.parametrize("dtype", [torch.float16, torch.bfloat16, torch.float64])
def test_weights_of_every_float_dtype_load_as_their_float32_values(tmp_path, dtype):
    d = _save(tmp_path / "f")
    stored = {k: v.to(dtype) for k, v in load_file(d / WEIGHTS).items()}
    save_file(stored, d / WEIGHTS)
    model = checkpoint.load(d).model.state_dict()
    assert all(torch.equal(model[k], v.float()) for k, v in stored.items())


@pytest.mark.parametrize("method", METHOD_NAMES)
def test_shipped_checkpoints_load_bit_identically(method):
    stored = load_file(SHIPPED_CHECKPOINTS / method / WEIGHTS)
    assert {str(v.dtype) for v in stored.values()} <= {"torch.float16", "torch.float32"}
    model = checkpoint.load(SHIPPED_CHECKPOINTS / method).model.state_dict()
    assert len(model) == len(stored)
    for k, v in stored.items():
        k = k if k in model else k.replace("grounding.", "grounding.mlp.", 1)  # E_g's MLP under its old keys
        assert model[k].dtype == torch.float32 and torch.equal(model[k], v.float())
        if v.dtype == torch.float32:
            assert model[k].reshape(-1).view(torch.uint8).tolist() == v.reshape(-1).view(torch.uint8).tolist()


# --- the backbone, huge numbers, quoting --------------------------------------------------------------------


@pytest.mark.parametrize("backbone", [["efficientnet-lite0-256x144-cols8"], 7, None, "", "x" * 10_000, "missing"])
def test_a_checkpoint_whose_backbone_is_no_name_is_a_named_error(tmp_path, backbone):
    d = _save(tmp_path / "b")
    if backbone == "missing":
        _drop(d, "backbone")
    else:
        _rewrite(d, backbone=backbone)
    with pytest.raises(CheckpointError, match="backbone") as caught:
        checkpoint.load(d)
    assert len(str(caught.value)) < 400


@pytest.mark.parametrize("command", [["eval", "offline", "--data", "DATA", "--runs", "RUNS"],
                                     ["demo", "--checkpoint", "RUNS/pgt-nav", "--out", "OUT"],
                                     ["eval", "closed-loop", "--checkpoint", "RUNS/pgt-nav", "--out", "OUT",
                                      "--trials", "1", "--tasks", "long"]])
@pytest.mark.parametrize("backbone", [[1, 2], 3, "missing"])
def test_the_cli_names_a_checkpoint_whose_backbone_is_no_name_on_one_line(tmp_path, command, backbone):
    from click.testing import CliRunner

    from rivervln.cli import main

    runs = tmp_path / "runs"
    shutil.copytree(SHIPPED_CHECKPOINTS / "pgt-nav", runs / "pgt-nav")
    if backbone == "missing":
        _drop(runs / "pgt-nav", "backbone")
    else:
        _rewrite(runs / "pgt-nav", backbone=backbone)
    (tmp_path / "data").mkdir()
    places = {"DATA": str(tmp_path / "data"), "RUNS": str(runs), "OUT": str(tmp_path / "out")}
    args = [re.sub("DATA|RUNS|OUT", lambda m: places[m.group(0)], a) for a in command]
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 1 and res.output.startswith("Error: CheckpointError: ") and "backbone" in res.output \
        and len(res.output.strip().splitlines()) == 1, res.output
    assert not (tmp_path / "out").exists()


HUGE = {  # a config written with an integer JSON allows and a float does not hold -> the refusal
    "processor mean": (lambda m: m | {"processor": m["processor"] | {"increment_mean": [10**400, 0.0, 0.0]}},
                       "increment_mean"),
    "target std": (lambda m: m | {"processor": m["processor"] | {"target_mean": [1, 0, 0],
                                                                 "target_std": [10**400] * 3}}, "target_std"),
    "policy dropout": (lambda m: m | {"policy": m["policy"] | {"dropout": 10**400}}, "dropout"),
    "policy layers": (lambda m: m | {"policy": m["policy"] | {"layers": 10**400}}, "layers"),
    "method": (lambda m: m | {"method": "x" * 5_000}, "records method"),
    "version": (lambda m: m | {"version": 10**400}, "checkpoint version"),
}


@pytest.mark.parametrize("where", list(HUGE))
def test_an_integer_of_400_digits_in_a_checkpoint_is_a_named_error_quoted_short(tmp_path, where):
    change, says = HUGE[where]
    d = _save(tmp_path / "n")
    (d / "config.json").write_text(json.dumps(change(json.loads((d / "config.json").read_text()))))
    with pytest.raises(CheckpointError, match=says) as caught:
        checkpoint.load(d)
    assert not LONG_DIGITS.search(str(caught.value)) and "x" * 60 not in str(caught.value)
    assert len(str(caught.value)) < 600


def test_a_training_config_of_400_digits_is_a_config_error(tmp_path):
    d = _save(tmp_path / "t")
    _rewrite(d, train=asdict(TrainConfig()) | {"epochs": 10**400})
    with pytest.raises(ConfigError, match="epochs must be a whole number") as caught:
        load_trained(d)
    assert not LONG_DIGITS.search(str(caught.value))
    for field in ("lr", "grounding_noise", "batch"):
        with pytest.raises(ConfigError, match=field):
            TrainConfig(**{field: 10**400})
        with pytest.raises(ConfigError, match=field):
            TrainConfig(**{field: -(10**400)})


def test_quoted_cuts_a_value_to_its_limit_and_says_how_long_it_was():
    assert quoted("abc") == "'abc'" and quoted(3) == "3"
    long = quoted(10**400)
    assert long.startswith("1" + "0" * (QUOTE_LIMIT - 1)) and "401 characters" in long and len(long) < 80
    assert "digits" in quoted(10**5000) and len(quoted(10**5000)) < 80  # past Python's str() digit limit
    assert len(quoted(["x" * 1000])) < 80
    with pytest.raises(ConfigError) as caught:
        IncrementStats((float("nan"), 0, 0), (1, 1, 1))
    assert "nan" in str(caught.value)
    with pytest.raises(ConfigError, match="three finite"):
        IncrementStats((10**400, 0, 0), (1, 1, 1))
