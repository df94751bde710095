import shutil

import numpy as np
import pytest
import torch
from checkpoint_helpers import save_tiny
from click.testing import CliRunner
from test_training import SMALL

from rivervln.cli import main
from rivervln.evaluation.offline import evaluate_offline, table_markdown
from rivervln.geometry import compose, increments_from_poses
from rivervln.language.text_encoder import TextEncoder
from rivervln.perception.feature_cache import cache_features
from rivervln.policies.factory import SHIPPED_CHECKPOINTS
from rivervln.policies.feature_samples import FeatureSamples
from rivervln.policies.modeling import build_policy
from rivervln.policies.registry import config_of
from stand_in_backbones import MeanColourColumns as MeanColour


class Oracle(torch.nn.Module):
    """Predicts the targets (the expert's intent from each frame): the teacher-forced errors are ~0."""

    def __init__(self, data):
        super().__init__()
        self.targets = torch.stack([data[i]["targets"] for i in range(len(data))])
        self.calls = 0

    def forward(self, x):
        out = self.targets[self.calls:self.calls + len(x.phase)]
        self.calls += len(x.phase)
        return out


class Recorder(Oracle):
    """Predicts what the recorded run did next: chained, it retraces the recording exactly."""

    def __init__(self, data):
        torch.nn.Module.__init__(self)
        self.targets = torch.stack([torch.from_numpy(data.episodes[e].recorded_future(k).astype(np.float32))
                                    for e, k, _ in data.index])
        self.calls = 0


@pytest.fixture(scope="module")
def val_data(tiny):
    cache_features(tiny, MeanColour(), progress=False)
    return FeatureSamples(tiny, "val", MeanColour.name, TextEncoder())


def test_perfect_predictions_score_zero(val_data):
    r = evaluate_offline(Oracle(val_data), val_data, batch=len(val_data))
    assert r["teacher_ade"] < 1e-5 and r["anchor_yaw_err"] < 1e-3
    r = evaluate_offline(Recorder(val_data), val_data, batch=len(val_data))
    assert r["rec_ade"] < 1e-3 and r["rec_fde"] < 1e-3 and r["exec_yaw_err"] < 1e-2


def test_recursive_rollout_accumulates_drift(val_data):
    torch.manual_seed(0)
    model = build_policy(config_of("pgt-nav", **SMALL), val_data.increment_stats())
    r = evaluate_offline(model, val_data)
    assert r["rec_ade"] > r["teacher_ade"] > 0, "an untrained model drifts further when it anchors on itself"
    md = table_markdown({"pgt-nav": r})
    assert "| PGT-NAV |" in md and "2.8171" in md


def test_w3_anchoring_matches_the_geometry():
    poses = np.array([[0, 0, 0], [1, 0, 0.1], [2, 0.1, 0.2], [3, 0.3, 0.3]], float)
    inc = increments_from_poses(poses)
    anchor = poses[0]
    for d in inc:
        anchor = compose(anchor, d)
    assert np.allclose(anchor, poses[-1])


def test_eval_offline_command(tiny, val_data, tmp_path):
    import json

    from click.testing import CliRunner

    from rivervln.cli import main
    from rivervln.policies.training import TrainConfig, train

    train(tiny, tmp_path / "runs" / "pgt-nav", config_of("pgt-nav", **SMALL),
          TrainConfig.named("cpu", epochs=1, batch=64), MeanColour.name, TextEncoder(), progress=False)
    out = tmp_path / "t1.json"
    res = CliRunner().invoke(main, ["eval", "offline", "--data", str(tiny), "--runs", str(tmp_path / "runs"),
                                    "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "| PGT-NAV |" in res.output and json.loads(out.read_text())["pgt-nav"]["rec_ade"] > 0
    res = CliRunner().invoke(main, ["eval", "offline", "--data", str(tiny), "--runs", str(tmp_path)])
    assert res.exit_code != 0 and "no checkpoints" in res.output


class Broken(Oracle):
    """The oracle, with one sample's prediction NaN (what non-finite inputs make of any network)."""

    def forward(self, x):
        out = super().forward(x).clone()
        if self.calls >= 3 > self.calls - len(x.phase):
            out[3 - (self.calls - len(x.phase))] = float("nan")
        return out


def test_a_nan_prediction_is_named_not_tabled(val_data):
    from rivervln.data import DatasetFormatError

    with pytest.raises(DatasetFormatError, match="frame .* the prediction is not finite"):
        evaluate_offline(Broken(val_data), val_data, batch=2)


def test_nan_features_are_refused_where_they_are_read(tiny, tmp_path):
    import shutil

    from rivervln.data import DatasetFormatError
    from rivervln.perception.feature_cache import feature_path, load_features

    root = tmp_path / "d"
    shutil.copytree(tiny, root)
    cache_features(root, MeanColour(), progress=False)
    route = sorted(p.name for p in (root / "routes").iterdir())[0]
    path = feature_path(root, MeanColour.name, route)
    feats = np.load(path)
    feats[2, 0] = np.nan
    np.save(path, feats)
    with pytest.raises(DatasetFormatError, match="not finite"):
        load_features(root, MeanColour.name, route)
    with pytest.raises(DatasetFormatError, match="not finite"):
        FeatureSamples(root, "train" if route.startswith("train") else route.split("_")[0], MeanColour.name,
                       TextEncoder())


def _features_of_width(root, backbone, width):
    """Every route's cached ``backbone`` features replaced by finite ones of another ``width``."""
    from rivervln.data import RiverVLNDataset
    from rivervln.perception.feature_cache import feature_path

    for ep in RiverVLNDataset(root).episodes():
        path = feature_path(root, backbone, ep.route_id)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.save(path, np.zeros((ep.n_frames, width), np.float16))


def test_features_of_another_width_name_the_backbone_the_checkpoint_needs(tiny, tmp_path):
    """Through eval offline: a stand-in backbone's features (the command checks them against the checkpoint) and
    a real one's (the feature loader checks them against the backbone), never the model's shape error."""
    import shutil

    from click.testing import CliRunner

    from rivervln.cli import main
    from rivervln.perception.backbone_spec import POLICY_BACKBONE
    from rivervln.policies.factory import SHIPPED_CHECKPOINTS
    from rivervln.policies.training import TrainConfig, train

    root = tmp_path / "d"
    shutil.copytree(tiny, root, ignore=shutil.ignore_patterns("features"))
    cache_features(root, MeanColour(), progress=False)
    train(root, tmp_path / "runs" / "pgt-nav", config_of("pgt-nav", **SMALL),
          TrainConfig.named("cpu", epochs=1, batch=64), MeanColour.name, TextEncoder(), progress=False)
    _features_of_width(root, MeanColour.name, 7)
    shutil.copytree(SHIPPED_CHECKPOINTS / "pgt-nav", tmp_path / "shipped" / "pgt-nav")
    _features_of_width(root, POLICY_BACKBONE, 1280)  # the pooled backbone's width, not the columns'
    for runs, says in ((tmp_path / "runs", f"reads 10: it needs features of backbone {MeanColour.name}"),
                       (tmp_path / "shipped", f"but backbone {POLICY_BACKBONE} gives 10240 numbers per frame")):
        res = CliRunner().invoke(main, ["eval", "offline", "--data", str(root), "--runs", str(runs),
                                        "--out", str(tmp_path / "t.json")])
        assert res.exit_code == 1 and "Error: DatasetFormatError: " in res.output and says in res.output, res.output
        assert f"rivervln features {root} --backbone" in res.output and "Traceback" not in res.output
        assert not (tmp_path / "t.json").exists()


def test_sensitivity_over_checkpoints_of_several_backbones_is_a_named_error(tmp_path):
    runs = tmp_path / "runs"  # the shipped PGT-NAV beside a GNM-style read with another backbone
    shutil.copytree(SHIPPED_CHECKPOINTS / "pgt-nav", runs / "pgt-nav")
    save_tiny(runs / "gnm-style", "gnm-style")
    result = CliRunner().invoke(main, ["eval", "sensitivity", "--data", str(tmp_path), "--runs", str(runs)])
    assert result.exit_code == 1 and "Error: ConfigError: " in result.output, result.output
    assert "different backbones" in result.output and "gnm-style: mean-colour" in result.output
    assert "pgt-nav: efficientnet-lite0-256x144-cols8" in result.output
