"""Nothing a command did not make is overwritten: a foreign manifest, a finished checkpoint."""
import json

import pytest

from rivervln.data import build_dataset
from rivervln.errors import ConfigError
from rivervln.navigation.backbone_spec import POLICY_BACKBONE
from rivervln.navigation.policy_config import PolicyConfig
from rivervln.navigation.training import TrainConfig, train


@pytest.mark.parametrize("content", ['{"format": "someone-else", "scale": "tiny", "seed": 0}', "not json", "[1, 2]"])
def test_a_build_never_overwrites_a_dataset_json_it_did_not_write(tmp_path, content):
    out = tmp_path / "d"
    out.mkdir()
    (out / "dataset.json").write_text(content)
    with pytest.raises(ConfigError, match="not a rivervln dataset manifest"):
        build_dataset(out, "tiny", seed=0, progress=False)
    assert (out / "dataset.json").read_text() == content
    assert sorted(p.name for p in out.iterdir()) == ["dataset.json"], "nothing else written"


@pytest.mark.parametrize("present", [("model.pt", "config.json"), ("model.pt",), ("config.json",)])
def test_train_never_overwrites_a_checkpoint_it_did_not_write(tmp_path, present):
    out = tmp_path / "ck"
    out.mkdir()
    for name in present:
        (out / name).write_bytes(json.dumps({"mine": name}).encode())
    with pytest.raises(ConfigError, match="did not write"):
        train(tmp_path / "no-data", out, PolicyConfig.for_method("pgt-nav"), TrainConfig(), POLICY_BACKBONE, None,
              progress=False)
    for name in present:
        assert json.loads((out / name).read_text()) == {"mine": name}
    assert sorted(p.name for p in out.iterdir()) == sorted(present)
