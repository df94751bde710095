"""The instruction-swap check: mirrored text, the same scenario, the opening passed, the pairing."""

from dataclasses import asdict

import torch

from rivervln.closed_loop import ClosedLoopConfig, Scenario, episode_specs
from rivervln.evaluation.instruction_swap import (
    _ToldOtherwise,
    evaluate_instruction_swap,
    mirror_instruction,
    passed_opening,
    summarise,
    swap_markdown,
)
from rivervln.language import decompose
from rivervln.perception.backbone_spec import POLICY_BACKBONE
from rivervln.policies import checkpoint
from rivervln.policies.modeling import build_policy
from rivervln.policies.processor import IncrementStats
from rivervln.policies.registry import config_of
from rivervln.policies.training import TrainConfig
from rivervln.tasks.progress import StageState


def test_mirror_swaps_side_words_only():
    text = "Aim for the Left-side archway, keep to port of the buoy, then stop by the rightmost house. Bright."
    assert mirror_instruction(text) == ("Aim for the Right-side archway, keep to starboard of the buoy, then stop "
                                        "by the leftmost house. Bright.")
    assert mirror_instruction(mirror_instruction(text)) == text


def test_mirrored_val_instructions_decompose_to_the_other_opening():
    for spec in episode_specs("val", ["left"], 4) + episode_specs("val", ["right"], 4):
        scenario = Scenario(spec)
        told = _ToldOtherwise(scenario, mirror_instruction(scenario.instruction))
        assert told.world is scenario.world and told.plan is scenario.plan
        sides = [p.attributes.get("side") for p in decompose(told.instruction).phases if p.target == "bridge_opening"]
        true = [p.attributes.get("side") for p in scenario.plan.phases if p.target == "bridge_opening"]
        assert sides and sides == [{"left": "right", "right": "left"}.get(s, s) for s in true]


def test_passed_opening_and_pairs():
    wrong = StageState("pass_opening", "wrong", "opening right instead of left")
    assert passed_opening([StageState("pass_gate", "done", "between the posts"), wrong]) == "right"
    assert passed_opening([StageState("pass_opening")]) is None
    rows = [{"episode_id": "a", "task": "left", "mirrored": False, "opening": "left", "readable": True},
            {"episode_id": "a", "task": "left", "mirrored": True, "opening": "right", "readable": True},
            {"episode_id": "b", "task": "left", "mirrored": False, "opening": "left", "readable": True},
            {"episode_id": "b", "task": "left", "mirrored": True, "opening": "left", "readable": True},
            {"episode_id": "c", "task": "right", "mirrored": False, "opening": None, "readable": True},
            {"episode_id": "c", "task": "right", "mirrored": True, "opening": "left", "readable": True}]
    s = summarise(rows)
    assert s == {"trials": 3, "both_passed": 2, "changed": 1, "changed_share": 0.5, "unreadable_mirrors": 0}
    assert "| left | left | right | 1 |" in swap_markdown({"rows": rows, "summary": s})


def test_a_real_pair_of_episodes(tmp_path):
    policy = config_of("pgt-nav", dim=32, heads=4, layers=1)
    torch.manual_seed(0)
    stats = IncrementStats.nominal()
    checkpoint.save(tmp_path / "ck", build_policy(policy, stats), "pgt-nav", policy, stats,
                    train=asdict(TrainConfig()), data="none", backbone=POLICY_BACKBONE)
    spec = episode_specs("val", ["left"], 1)[0]
    info = evaluate_instruction_swap(tmp_path / "ck", [spec], tmp_path / "out", workers=1,
                                     config=ClosedLoopConfig(time_limit_factor=0.1), progress=False)
    told, mirrored = sorted(info["rows"], key=lambda r: r["mirrored"])
    assert mirrored["instruction"] == mirror_instruction(told["instruction"]) != told["instruction"]
    assert info["summary"]["trials"] == 1 and (tmp_path / "out" / "instruction_swap.json").exists()
