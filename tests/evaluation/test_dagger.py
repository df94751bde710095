"""DAgger: the learner drives, the expert labels every visited state; rounds aggregate and resume."""

import json

import numpy as np
import pytest

from rivervln.closed_loop import ClosedLoopConfig, EpisodeSpec, Scenario, StraightAgent
from rivervln.closed_loop.demonstrations import MixtureAgent, rollout, write_rollout
from rivervln.closed_loop.reference_agents import ExpertAgent
from rivervln.data import RiverVLNDataset, plan_routes
from rivervln.data.format import FORMAT_NAME, FORMAT_VERSION
from rivervln.errors import ConfigError
from rivervln.evaluation.dagger import DaggerConfig, run_dagger, selection_specs
from rivervln.policies.run_inputs import dataset_sha256
from rivervln.policies.training import TrainConfig
from rivervln.sensors import Renderer
from rivervln.utils.atomic import write_json_atomic

SHORT = ClosedLoopConfig(time_limit_factor=0.4)


@pytest.fixture(scope="module")
def scenario():
    spec = next(s for s in plan_routes("tiny") if s.split == "train")
    return Scenario(EpisodeSpec(spec, 0, 0))


@pytest.mark.parametrize("beta", [0.0, 1.0])
def test_mixture_takes_the_experts_decisions_at_rate_beta(scenario, beta, tmp_path):
    agent = MixtureAgent(StraightAgent(), ExpertAgent.for_scenario(scenario), beta, np.random.default_rng(0))
    with Renderer() as renderer:
        result = rollout(scenario, agent, renderer, SHORT)
        assert result.expert_share == beta and agent.decisions > 3
        summary = write_rollout(tmp_path, "r1_route", scenario, result, 5, renderer,
                                {"kind": "dagger", "round": 1, "beta": beta})
    write_json_atomic(tmp_path / "dataset.json", {"format": FORMAT_NAME, "version": FORMAT_VERSION,
                                                  "splits": {"train": ["r1_route"], "val": [], "test-unseen": []}})
    ep = RiverVLNDataset(tmp_path).episode("r1_route")
    assert ep.meta["source"]["beta"] == beta and ep.meta["source"]["outcome"] == result.outcome
    assert summary["frames"] == ep.n_frames > 5
    assert np.allclose(ep.meta["expert"]["reference_path"], scenario.reference_path, atol=1e-3)
    if beta == 1.0:  # driven by the expert: the labels are its own next moves
        assert np.abs(ep.targets(3)[:, 1]).max() < 0.3
    with pytest.raises(ValueError, match="beta"):
        MixtureAgent(StraightAgent(), StraightAgent(), 1.5, np.random.default_rng(0))


def test_selection_set_is_fixed_and_not_the_reported_trials(tiny):
    groups = selection_specs(tiny, 2)
    assert groups and all(len(v) == 2 for v in groups.values())
    assert all(s.trial >= 1000 and s.route.split == "val" for v in groups.values() for s in v)
    assert selection_specs(tiny, 2) == groups


def test_dagger_round_trains_on_its_rollouts_and_resumes(tiny, tmp_path):
    from rivervln.perception.backbone import backbone_from_name
    from rivervln.perception.backbone_spec import POLICY_BACKBONE
    from rivervln.perception.feature_cache import cache_features

    cache_features(tiny, backbone_from_name(POLICY_BACKBONE), progress=False)
    cfg = DaggerConfig(rounds=1, betas=(0.5,), init_epochs=1, round_epochs=1, routes=2, selection_trials=1,
                       workers=1)
    lines = []
    result = run_dagger(tiny, tmp_path, "pgt-nav", cfg, TrainConfig.named("cpu", batch=64), None, progress=False,
                        echo=lines.append)
    assert [r["round"] for r in result["rounds"]] == [0, 1] and len(lines) == 2 and "Val SR" in lines[1]
    rollouts = RiverVLNDataset(tmp_path / "rollouts" / "r1")
    assert 1 <= len(rollouts.route_ids("train")) <= 2 and rollouts.manifest["source"]["beta"] == 0.5
    for ep in rollouts.episodes("train"):
        assert ep.meta["source"]["learner"] == str(tmp_path / "round_0")
    meta = json.loads((tmp_path / "round_1" / "config.json").read_text())
    assert meta["data"] == [{"name": tiny.name, "dataset_sha256": dataset_sha256(tiny)},
                            {"name": "r1", "dataset_sha256": dataset_sha256(tmp_path / "rollouts" / "r1")}]
    assert "val_sr" in meta["best"] and (tmp_path / "best" / "model.safetensors").exists()
    again = run_dagger(tiny, tmp_path, "pgt-nav", cfg, TrainConfig.named("cpu", batch=64), None, progress=False,
                       echo=lines.append)
    assert again["rounds"] == result["rounds"] and len(lines) == 2, "finished rounds are not redone"
    with pytest.raises(ConfigError, match="betas"):
        DaggerConfig(betas=(2.0,)).validate()


def test_a_resumed_round_refuses_a_rollout_edited_before_its_manifest(tiny, tmp_path, monkeypatch):
    """A round interrupted after its rollouts, before its manifest: a rollout's instruction edited then (its
    files and their checksums as the round left them) was taken as the round's own on resume."""
    import shutil

    import rivervln.evaluation.dagger as dagger
    from rivervln.data.integrity import DatasetIntegrityError
    from rivervln.evaluation.dagger import collect_round
    from rivervln.policies.factory import SHIPPED_CHECKPOINTS

    cfg = DaggerConfig(rounds=1, betas=(1.0,), routes=1, workers=1)
    root = tmp_path / "rollouts" / "r1"

    def interrupted(*args):
        raise KeyboardInterrupt

    with monkeypatch.context() as m:
        m.setattr(dagger, "manifest_checksums", interrupted)
        with pytest.raises(KeyboardInterrupt):
            collect_round(tiny, root, SHIPPED_CHECKPOINTS / "pgt-nav", 1, cfg, progress=False)
    assert not (root / "dataset.json").exists()
    [route] = list((root / "routes").iterdir())
    unchanged = tmp_path / "unchanged"
    shutil.copytree(root, unchanged)
    episode = route / "episode.json"
    meta = json.loads(episode.read_text())
    meta["instructions"][0]["instruction"] += " Then turn right."
    episode.write_text(json.dumps(meta))
    with pytest.raises(DatasetIntegrityError, match=f"{route.name} is not a route this build finished.*record of the "
                                                    "finished route"):
        collect_round(tiny, root, SHIPPED_CHECKPOINTS / "pgt-nav", 1, cfg, progress=False)
    assert json.loads(episode.read_text()) == meta and not (root / "dataset.json").exists()
    done = collect_round(tiny, unchanged, SHIPPED_CHECKPOINTS / "pgt-nav", 1, cfg, progress=False)  # not rolled out
    assert done["routes"] == 1 and RiverVLNDataset(unchanged).route_ids("train") == [route.name]
    assert not (unchanged / ".partial" / ".finished").exists(), "the manifest vouches for it now"
