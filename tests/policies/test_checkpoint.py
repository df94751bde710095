import json
import shutil
from dataclasses import asdict
from pathlib import Path

import pytest
import torch

from rivervln.errors import CheckpointError
from rivervln.policies import checkpoint
from rivervln.policies.factory import SHIPPED_CHECKPOINTS
from rivervln.policies.modeling import build_policy
from rivervln.policies.processor import IncrementStats
from rivervln.policies.registry import METHOD_NAMES, config_of
from rivervln.policies.training import TrainConfig

SHIPPED = SHIPPED_CHECKPOINTS
STATS = IncrementStats((0.99, 0.001, -0.002), (0.05, 0.02, 0.03))


def _save(directory, method="pgt-nav"):
    policy = config_of(method, dim=32, heads=4, layers=1)
    torch.manual_seed(0)
    checkpoint.save(directory, build_policy(policy, STATS), method, policy, STATS, train=asdict(TrainConfig()),
                    data="none", backbone="mean-colour")
    return directory


def test_round_trip_keeps_weights_statistics_and_method(tmp_path):
    ck = checkpoint.load(_save(tmp_path / "a"), backbone="mean-colour")
    assert ck.method == "pgt-nav" and ck.stats == STATS and ck.model.scaler.stats == STATS
    again = checkpoint.load(tmp_path / "a")
    assert all(torch.equal(a, b) for a, b in zip(ck.model.state_dict().values(), again.model.state_dict().values(),
                                                 strict=True))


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
        "truncated": (lambda d: (d / "model.pt").write_bytes((d / "model.pt").read_bytes()[:300]), "truncated"),
        "empty": (lambda d: (d / "model.pt").write_bytes(b""), "missing or empty"),
        "no-weights": (lambda d: (d / "model.pt").unlink(), "missing or empty"),
        "bad-json": (lambda d: (d / "config.json").write_text("{not json"), "not valid JSON"),
        "foreign": (lambda d: (d / "config.json").write_text(json.dumps({"format": "other"})), "not a rivervln"),
        "v1": (lambda d: (d / "config.json").write_text(json.dumps({"policy": {}, "train": {}})), "convert"),
        "wrong-method": (lambda d: _rewrite(d, method="gnm-style"), "records method 'gnm-style'"),
        "unregistered": (lambda d: _rewrite(d, method=None, policy=config_of(
            "pgt-nav", dim=32, heads=4, layers=1, history=1, use_phase=False).to_dict()), "no registered method"),
        "other-weights": (lambda d: torch.save(build_policy(config_of("gnm-style", dim=32), STATS)
                                               .state_dict(), d / "model.pt"), "another method"),
        "pickle": (lambda d: (d / "model.pt").write_bytes(_malicious_pickle()), "cannot be read"),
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
