import importlib.util
import json
import os
import re
import shutil
import struct
from pathlib import Path, PureWindowsPath

import pytest
import torch
from checkpoint_helpers import STATS, save_tiny
from safetensors.torch import load_file, save_file

from rivervln.errors import CheckpointError
from rivervln.policies import checkpoint
from rivervln.policies.factory import SHIPPED_CHECKPOINTS
from rivervln.policies.modeling import build_policy
from rivervln.policies.registry import METHOD_NAMES, config_of
from rivervln.policies.run_inputs import CHECKPOINT_FILES, dataset_sha256
from rivervln.policies.training import TrainConfig

SHIPPED = SHIPPED_CHECKPOINTS
ROOT = Path(__file__).resolve().parents[2]
WEIGHTS = checkpoint.WEIGHTS_FILE


def _save(directory, method="pgt-nav"):
    return save_tiny(directory, method)


def test_round_trip_keeps_weights_statistics_and_method(tmp_path):
    ck = checkpoint.load(_save(tmp_path / "a"), backbone="mean-colour")
    assert ck.method == "pgt-nav" and ck.stats == STATS and ck.model.scaler.stats == STATS
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == ["config.json", WEIGHTS], "no model.pt, no pickle"
    again = checkpoint.load(tmp_path / "a")
    assert all(torch.equal(a, b) for a, b in zip(ck.model.state_dict().values(), again.model.state_dict().values(),
                                                 strict=True))
    torch.manual_seed(0)
    saved = build_policy(ck.policy, STATS).state_dict()  # what _save wrote
    stored = load_file(tmp_path / "a" / WEIGHTS)
    assert stored.keys() == saved.keys() and all(stored[k].dtype == v.dtype and torch.equal(stored[k], v)
                                                 for k, v in saved.items())
    assert ck.meta["data"] == [{"name": "none", "dataset_sha256": None}]
    assert CHECKPOINT_FILES == (checkpoint.CONFIG_FILE, WEIGHTS), "a resume's --init digest covers what load reads"


def test_every_bad_checkpoint_is_a_named_error(tmp_path):
    good = _save(tmp_path / "good")
    with pytest.raises(CheckpointError, match="no config.json"):
        checkpoint.load(tmp_path / "missing")
    with pytest.raises(CheckpointError, match="retrain on features"):
        checkpoint.load(good, backbone="efficientnet-lite0-256x144")

    def variant(name, edit):
        d = tmp_path / name
        shutil.copytree(good, d)
        edit(d)
        return d

    cases = {
        "truncated-header": (lambda d: _cut(d, 300), "truncated"),
        "truncated-data": (lambda d: _cut(d, (d / WEIGHTS).stat().st_size - 100), "truncated"),
        "empty": (lambda d: (d / WEIGHTS).write_bytes(b""), "missing or empty"),
        "no-weights": (lambda d: (d / WEIGHTS).unlink(), "missing or empty"),
        "garbage": (lambda d: (d / WEIGHTS).write_bytes(bytes(range(256)) * 40), "truncated or no safetensors"),
        "short": (lambda d: (d / WEIGHTS).write_bytes(b"abc"), "too short"),
        "huge-header": (lambda d: _header(d, struct.pack("<Q", 2**62) + b"{}"), "declares a 4,611,686"),
        "header-past-file": (lambda d: _header(d, struct.pack("<Q", 10**6) + b"{}" * 100), "declares a 1,000,000"),
        "header-over-cap": (lambda d: _header(d, struct.pack("<Q", checkpoint.MAX_HEADER_BYTES + 1)
                                              + b" " * (checkpoint.MAX_HEADER_BYTES + 8)), "at most 4,194,304"),
        "tensor-past-file": (lambda d: _header(d, _declaring([10**6, 10**6], [0, 4 * 10**12])), "cannot be read"),
        "shape-overflow": (lambda d: _header(d, _declaring([2**40, 2**40], [0, 0])), "cannot be read"),
        "oversized": (lambda d: _sparse(d / WEIGHTS, 10**9), "more than"),
        "nan": (lambda d: _edit_weights(d, lambda v: v * float("nan")), "NaN or infinite weights"),
        "inf": (lambda d: _edit_weights(d, lambda v: v + float("inf")), "NaN or infinite weights"),
        "missing-tensor": (lambda d: save_file(dict(list(load_file(d / WEIGHTS).items())[1:]), d / WEIGHTS),
                           "does not fit a pgt-nav model"),
        "bad-json": (lambda d: (d / "config.json").write_text("{not json"), "not valid JSON"),
        "foreign": (lambda d: (d / "config.json").write_text(json.dumps({"format": "other"})), "not a rivervln"),
        "v1": (lambda d: (d / "config.json").write_text(json.dumps({"policy": {}, "train": {}})), "convert"),
        "wrong-method": (lambda d: _rewrite(d, method="gnm-style"), "records method 'gnm-style'"),
        "unregistered": (lambda d: _rewrite(d, method=None, policy=config_of(
            "pgt-nav", dim=32, heads=4, layers=1, history=1, use_phase=False).to_dict()), "no registered method"),
        "other-weights": (lambda d: save_file(build_policy(config_of("gnm-style", dim=32), STATS)
                                              .state_dict(), d / WEIGHTS), "another method"),
        "pickle": (lambda d: (d / WEIGHTS).write_bytes(_malicious_pickle()), "no safetensors weights"),
        "v2-config": (lambda d: _rewrite(d, version=2), "version-2 checkpoint .*convert it once with "
                                                        "`python scripts/convert_checkpoints.py DIR`"),
        "only-model.pt": (lambda d: (d / WEIGHTS).rename(d / "model.pt"), "holds model.pt .* convert it once with "
                                                                         "`python scripts/convert_checkpoints.py"),
        "v4": (lambda d: _rewrite(d, version=4), "checkpoint version 4; this rivervln reads version 3"),
        "pooled-policy-on-columns": (lambda d: _rewrite(d, backbone="efficientnet-lite0-256x144-cols4"),
                                     "reads 8 visual token\\(s\\) of 1280 but its backbone .* gives 5120"),
        "other-text-encoder": (lambda d: _rewrite(d, policy=_policy(d) | {"text_dim": 768}),
                               "768-d instruction embeddings but the text encoder gives 384"),
        "huge-layers": (lambda d: _rewrite(d, policy=_policy(d) | {"layers": 10**6}), "layers must be in"),
        "huge-model": (lambda d: _rewrite(d, policy=_policy(d) | {"dim": 4096, "layers": 48}), "parameters"),
        "huge-history": (lambda d: _rewrite(d, policy=_policy(d) | {"history": 10**9}), "history must be in"),
        "string-layers": (lambda d: _rewrite(d, policy=_policy(d) | {"layers": "3"}), "layers must be of type int"),
        "float-dim": (lambda d: _rewrite(d, policy=_policy(d) | {"dim": 32.5}), "dim must be of type int"),
        "int-flag": (lambda d: _rewrite(d, policy=_policy(d) | {"use_phase": 1}), "use_phase must be of type bool"),
        "negative-dropout": (lambda d: _rewrite(d, policy=_policy(d) | {"dropout": -0.1}), "dropout must be in"),
        "nan-dropout": (lambda d: _rewrite(d, policy=_policy(d) | {"dropout": float("nan")}), "dropout must be"),
        "policy-a-list": (lambda d: _rewrite(d, policy=[1, 2]), "'policy' must be an object"),
        "policy-null": (lambda d: _rewrite(d, policy=None), "'policy' must be an object"),
        "processor-a-number": (lambda d: _rewrite(d, processor=5), "'processor' must be an object"),
    }
    for name, (edit, message) in cases.items():
        with pytest.raises(CheckpointError, match=message):
            checkpoint.load(variant(name, edit))
    assert not Path("pwned").exists(), "no pickle ran"


def _cut(d, size: int) -> None:
    (d / WEIGHTS).write_bytes((d / WEIGHTS).read_bytes()[:size])


def _header(d, data: bytes) -> None:
    (d / WEIGHTS).write_bytes(data)


def _declaring(shape: list, offsets: list) -> bytes:
    """A safetensors file whose header declares one tensor of ``shape`` at ``offsets`` and holds 16 bytes."""
    header = json.dumps({"w": {"dtype": "F32", "shape": shape, "data_offsets": offsets}}).encode()
    return struct.pack("<Q", len(header)) + header + bytes(16)


def _sparse(path: Path, size: int) -> None:
    with open(path, "wb") as fh:
        fh.truncate(size)


def _edit_weights(d, change) -> None:
    state = load_file(d / WEIGHTS)
    key = next(k for k, v in state.items() if v.is_floating_point())
    save_file(state | {key: change(state[key])}, d / WEIGHTS)


def _policy(d) -> dict:
    return json.loads((d / "config.json").read_text())["policy"]


def _rewrite(d, **changes):
    meta = json.loads((d / "config.json").read_text())
    (d / "config.json").write_text(json.dumps(meta | changes))


class _Boom:
    def __reduce__(self):
        return (Path.touch, (Path("pwned"),))


def _malicious_pickle() -> bytes:
    import io

    buf = io.BytesIO()
    torch.save({"x": _Boom()}, buf)
    return buf.getvalue()


@pytest.mark.parametrize("method", METHOD_NAMES)
def test_shipped_checkpoints_load_in_the_current_format(method):
    ck = checkpoint.load(SHIPPED / method)
    assert ck.method == method and ck.meta["version"] == checkpoint.VERSION
    assert 0.9 < ck.stats.mean[0] < 1.1 and min(ck.stats.std) > 0


def test_training_saves_the_statistics_of_its_train_split(tiny, tmp_path):
    from rivervln.language.text_encoder import TextEncoder
    from rivervln.perception.feature_cache import cache_features
    from rivervln.policies.feature_samples import FeatureSamples
    from rivervln.policies.training import train
    from stand_in_backbones import MeanColour

    cache_features(tiny, MeanColour(), progress=False)
    text = TextEncoder()
    policy = config_of("no-phase", visual_dim=5, visual_tokens=1, dim=32, heads=4, layers=1)
    train(tiny, tmp_path, policy, TrainConfig.named("cpu", epochs=1, batch=64), MeanColour.name, text, progress=False)
    ck = checkpoint.load(tmp_path)
    assert ck.method == "no-phase"
    assert ck.meta["data"] == [{"name": tiny.name, "dataset_sha256": dataset_sha256(tiny)}], "by name and content"
    assert str(tiny) not in (tmp_path / "config.json").read_text(), "no path of this machine"
    assert ck.stats == FeatureSamples(tiny, "train", MeanColour.name, text).increment_stats()


def test_load_runs_finds_each_registered_method(tmp_path):
    _save(tmp_path / "pgt-nav")
    _save(tmp_path / "no-phase", "no-phase")
    (tmp_path / "notes").mkdir()
    assert list(checkpoint.load_runs(tmp_path)) == ["no-phase", "pgt-nav"]
    with pytest.raises(CheckpointError, match="no checkpoints under"):
        checkpoint.load_runs(tmp_path / "notes")


def test_phase_and_grounding_sizes_must_be_their_owners(tmp_path):
    from rivervln.errors import ConfigError

    for bad, says in (({"phases": 6}, "phases is 6"), ({"grounding_dim": 13}, "grounding_dim 13")):
        with pytest.raises(ConfigError, match=says):
            config_of("pgt-nav", **bad)
    d = _save(tmp_path / "a")
    _rewrite(d, policy={**json.loads((d / "config.json").read_text())["policy"], "phases": 8})
    with pytest.raises(CheckpointError, match="phases is 8"):
        checkpoint.load(d)


def _converter():
    spec = importlib.util.spec_from_file_location("convert_checkpoints", ROOT / "scripts" / "convert_checkpoints.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _version_2(d, state: dict) -> None:
    """``d`` (a version-3 checkpoint) as the version 2 wrote it: ``state`` in model.pt, a dataset's path."""
    (d / WEIGHTS).unlink()
    torch.save(state, d / "model.pt")
    _rewrite(d, version=2, data="/some/machine/datasets/paper")


def test_conversion_keeps_every_tensor_bit_identical_and_removes_model_pt_last(tmp_path):
    d = _save(tmp_path / "v2")
    state = {k: (v.half() if i % 2 else v) for i, (k, v) in enumerate(load_file(d / WEIGHTS).items())}  # dtypes kept
    key = next(k for k, v in state.items() if v.dtype == torch.float32)
    state[key] = state[key].clone()
    state[key].view(-1)[0] = -0.0  # equal to 0.0 but not the same bytes
    _version_2(d, state)
    with pytest.raises(CheckpointError, match="version-2 checkpoint"):
        checkpoint.load(d)
    assert "converted to version 3" in _converter().convert(d)
    assert sorted(p.name for p in d.iterdir()) == ["config.json", WEIGHTS]
    stored = load_file(d / WEIGHTS)
    assert stored.keys() == state.keys()
    for k, v in state.items():  # the same dtype and the same bytes (-0.0 stays -0.0)
        assert stored[k].dtype == v.dtype and torch.equal(stored[k], v)
        assert stored[k].reshape(-1).view(torch.uint8).tolist() == v.reshape(-1).view(torch.uint8).tolist()
    meta = json.loads((d / "config.json").read_text())
    assert meta["version"] == 3 and meta["data"] == [{"name": "paper", "dataset_sha256": None}]
    assert checkpoint.load(d).method == "pgt-nav"
    assert "already version 3" in _converter().convert(d)


def test_conversion_of_a_damaged_or_hostile_model_pt_keeps_it(tmp_path):
    convert = _converter().convert
    d = _save(tmp_path / "bad")
    _version_2(d, load_file(d / WEIGHTS))
    (d / "model.pt").write_bytes(_malicious_pickle())
    with pytest.raises(CheckpointError, match="cannot be read as plain weights"):
        convert(d)
    assert not Path("pwned").exists(), "no pickle ran"
    assert (d / "model.pt").read_bytes() == _malicious_pickle() and not (d / WEIGHTS).exists()
    torch.save({"w": [1, 2]}, d / "model.pt")
    with pytest.raises(CheckpointError, match="not a flat name -> tensor dict"):
        convert(d)


def test_a_conversion_cut_short_is_finished_by_running_it_again(tmp_path, monkeypatch):
    module = _converter()
    d = _save(tmp_path / "cut")
    state = load_file(d / WEIGHTS)
    _version_2(d, state)
    def interrupted(*args):
        raise KeyboardInterrupt

    before = {p.name: p.read_bytes() for p in d.iterdir()}
    monkeypatch.setattr(module.checkpoint, "write_config", interrupted)  # stopped between the weights and the config
    with pytest.raises(KeyboardInterrupt):
        module.convert(d)
    assert {p.name: p.read_bytes() for p in d.iterdir()} == before, "the folder as it was: model.pt, no new weights"
    monkeypatch.undo()
    module.convert(d)
    assert not (d / "model.pt").exists() and all(torch.equal(load_file(d / WEIGHTS)[k], v) for k, v in state.items())
    torch.save(state, d / "model.pt")  # killed before model.pt was removed: the config is version 3 already
    assert "finished an interrupted conversion" in module.convert(d) and not (d / "model.pt").exists()
    _version_2(d, state)
    module.checkpoint.write_weights(d / WEIGHTS, state)  # killed before the config was written: the weights kept
    assert "converted to version 3" in module.convert(d) and not (d / "model.pt").exists()


_ABSOLUTE = re.compile(r"(?:^|[\s\"'`(=:])/(?:tmp|work|home|root|Users|mnt|opt|var|srv|data|scratch)/|[A-Za-z]:\\")


def _strings(value):
    if isinstance(value, str):
        yield value
    elif isinstance(value, dict):
        for k, v in value.items():
            yield k
            yield from _strings(v)
    elif isinstance(value, list):
        for v in value:
            yield from _strings(v)


def test_no_shipped_file_holds_an_absolute_path():
    files = [p for p in Path(str(SHIPPED)).rglob("*") if p.is_file()]
    assert {p.name for p in files} >= {"README.md", "config.json", WEIGHTS, "metrics.csv"}
    for path in files:
        raw = path.read_bytes()
        if path.suffix == ".safetensors":  # its header (tensor names, metadata) is the only text in it
            (size,) = struct.unpack("<Q", raw[:8])
            values = list(_strings(json.loads(raw[8:8 + size])))
        else:
            text = raw.decode("utf-8")
            assert not _ABSOLUTE.search(text), f"{path}: {_ABSOLUTE.search(text).group(0)!r}"
            values = list(_strings(json.loads(text))) if path.suffix == ".json" else []
        absolute = [v for v in values if os.path.isabs(v) or PureWindowsPath(v).is_absolute() or v.startswith("~")]
        assert not absolute, f"{path} records {absolute[:3]}"
