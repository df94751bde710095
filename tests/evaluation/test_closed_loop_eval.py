import importlib.util
import json
from dataclasses import asdict

import pytest
import torch
from click.testing import CliRunner
from safetensors.torch import load_file, save_file

from rivervln.cli import main
from rivervln.closed_loop import ClosedLoopConfig, episode_specs
from rivervln.errors import CheckpointError, ConfigError
from rivervln.evaluation.closed_loop_eval import evaluate_closed_loop
from rivervln.evaluation.closed_loop_jobs import resolve_checkpoints
from rivervln.evaluation.closed_loop_tables import write_tables
from rivervln.evaluation.demo import run_demo
from rivervln.perception.backbone_spec import POLICY_BACKBONE
from rivervln.policies import checkpoint
from rivervln.policies.modeling import build_policy
from rivervln.policies.processor import IncrementStats
from rivervln.policies.registry import config_of
from rivervln.policies.training import TrainConfig

SHORT = ClosedLoopConfig(time_limit_factor=0.15)  # a few decisions per episode keep the test fast


def _checkpoint(root, method, backbone=POLICY_BACKBONE):
    policy = config_of(method, dim=32, heads=4, layers=1)
    torch.manual_seed(0)
    out = root / method
    stats = IncrementStats.nominal()
    checkpoint.save(out, build_policy(policy, stats), method, policy, stats, train=asdict(TrainConfig()),
                    data="none", backbone=backbone)
    return out


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    _checkpoint(root, "pgt-nav")
    _checkpoint(root, "gnm-style")
    return root


def test_closed_loop_eval_writes_records_tables_and_media(runs, tmp_path):
    ck = resolve_checkpoints(runs, ["pgt-nav", "gnm-style"])
    groups = {"left": episode_specs("val", ["left"], 1), "right": episode_specs("val", ["right"], 1)}
    info = evaluate_closed_loop(ck, groups, tmp_path, workers=1, videos=1, config=SHORT, progress=False)
    assert len(info["per_episode"]) == 4 and set(info["aggregated"]) == {"pgt-nav", "gnm-style"}
    runtime = "onnxruntime" if importlib.util.find_spec("onnxruntime") else "torch"
    assert info["backbone_runtime"] == info["policy_runtime"] == {"pgt-nav": runtime, "gnm-style": runtime}
    assert {(r["backbone_runtime"], r["policy_runtime"]) for r in info["per_episode"]} == {(runtime, runtime)}
    for m in ("pgt-nav", "gnm-style"):
        for g in ("left", "right"):
            agg = info["aggregated"][m][g]
            assert agg["trials"] == 1 and 0.0 <= agg["scr"] <= 1.0 and agg["p_acc"] is not None
        assert (tmp_path / "media" / m / f"{groups['left'][0].episode_id}.gif").stat().st_size > 10_000
        assert (tmp_path / "media" / m / f"{groups['left'][0].episode_id}.png").exists()
    rec = json.loads((tmp_path / "episodes" / "pgt-nav" / f"{groups['right'][0].episode_id}.json").read_text())
    assert rec["outcome"]["reason"] in ("time limit", "stopped", "collision", "left the water")
    assert rec["decisions"] and rec["observations"] and rec["row"]["method"] == "pgt-nav"
    text = write_tables(info, tmp_path)
    assert "Table II" in text and "Table III" in text and "GNM-style" in (tmp_path / "table3.md").read_text()
    assert (tmp_path / "table2.csv").read_text().startswith("task,trials,sr")
    again = evaluate_closed_loop(ck, groups, tmp_path, workers=1, config=SHORT, progress=False)
    assert again["per_episode"] == info["per_episode"], "records on disk are reused"


def test_checkpoint_free_agents_share_the_command_and_the_tables(tmp_path):
    result = CliRunner().invoke(main, ["eval", "closed-loop", "--methods", "expert,straight,always-left",
                                       "--tasks", "left,right", "--trials", "1", "--seed", "1", "--workers", "1",
                                       "--videos", "0", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    info = json.loads((tmp_path / "eval_info.json").read_text())
    assert set(info["aggregated"]) == {"expert", "straight", "always-left"}
    assert info["aggregated"]["expert"]["average"]["sr"] == 1.0
    assert set(info["backbone_runtime"].values()) == set(info["policy_runtime"].values()) == {None}, \
        "no network runs for a checkpoint-free agent"
    assert info["aggregated"]["expert"]["left"]["p_acc"] is None, "the expert has no phase to score"
    assert all(r["episode_id"].startswith(("s1_val_", "s1_test")) for r in info["per_episode"])
    assert json.loads(next((tmp_path / "episodes" / "expert").glob("*.json")).read_text())["spec"]["route"]["seed"] == 1
    assert "Expert (ceiling)" in (tmp_path / "table3.md").read_text() and "Straight (floor)" in result.output
    with pytest.raises(ConfigError, match="unknown method"):
        resolve_checkpoints(None, ["oracle"])


def test_checkpoint_errors_are_named(runs, tmp_path):
    with pytest.raises(ConfigError, match="no checkpoint for"):
        resolve_checkpoints(runs, ["vint-style"])
    old = _checkpoint(tmp_path, "pgt-nav", backbone="efficientnet-lite0")
    with pytest.raises(CheckpointError, match="retrain"):
        run_demo(tmp_path / "demo", old, config=SHORT)
    result = CliRunner().invoke(main, ["eval", "closed-loop", "--checkpoint", str(runs), "--methods", "no-phase",
                                       "--tasks", "left", "--trials", "1", "--out", str(tmp_path / "x")])
    assert result.exit_code == 1 and "no checkpoint for ['no-phase']" in result.output


def test_demo_writes_video_map_and_metrics(runs, tmp_path, capsys):
    text = run_demo(tmp_path / "demo", runs / "pgt-nav", config=SHORT, progress=True)
    shown = capsys.readouterr().err
    assert "demo episode" in shown and "decisions" in shown, "the demo shows its progress while it runs"
    assert "three" in text or "bridge" in text
    for name in ("episode.gif", "map.png", "metrics.json", "episode.json"):
        assert (tmp_path / "demo" / name).stat().st_size > 0
    metrics = json.loads((tmp_path / "demo" / "metrics.json").read_text())
    assert metrics["real_time_factor"] > 1 and set(metrics["metrics"]) >= {"success", "scr", "ndtw"}
    assert metrics["method"] == "pgt-nav" and text.startswith("pgt-nav on: ")
    run_demo(tmp_path / "demo_gnm", runs / "gnm-style", config=SHORT)
    for name in ("metrics.json", "episode.json"):
        assert json.loads((tmp_path / "demo_gnm" / name).read_text())["method"] == "gnm-style", \
            "the demo records the checkpoint's true method"
    run_demo(tmp_path / "demo", runs / "gnm-style", config=SHORT)  # a re-run replaces what the demo wrote
    assert json.loads((tmp_path / "demo" / "metrics.json").read_text())["method"] == "gnm-style"



def test_runtime_and_the_learned_stop_variant(runs, tmp_path):
    """``--runtime torch`` runs the backbone and the decisions on eager PyTorch; ``pgt-nav-learned-stop``
    runs PGT-NAV's checkpoint with the terminal goal off and gets its own Table II."""
    ck = resolve_checkpoints(runs, ["pgt-nav", "pgt-nav-learned-stop"])
    assert ck["pgt-nav-learned-stop"] == ck["pgt-nav"] == runs / "pgt-nav"
    groups = {"left": episode_specs("val", ["left"], 1)}
    info = evaluate_closed_loop(ck, groups, tmp_path, workers=1, config=SHORT, progress=False, runtime="torch")
    assert info["backbone_runtime"] == info["policy_runtime"] == {"pgt-nav": "torch", "pgt-nav-learned-stop": "torch"}
    text = write_tables(info, tmp_path)
    assert "PGT-NAV, learned stop" in text and (tmp_path / "table2_learned_stop.md").exists()
    with pytest.raises(ConfigError, match="unknown runtime"):
        evaluate_closed_loop(ck, groups, tmp_path / "x", workers=1, config=SHORT, progress=False, runtime="tpu")


def test_learned_stop_reports_no_terminal_goal(runs):
    import numpy as np

    from rivervln.closed_loop import Scenario
    from rivervln.closed_loop.agent import Observation, terminal_intent
    from rivervln.evaluation.closed_loop_jobs import learned_agent, worker_tools
    from rivervln.perception.target_fix import TargetFix

    scenario = Scenario(episode_specs("val", ["left"], 1)[0])
    tools = worker_tools()
    system = learned_agent(str(runs / "pgt-nav"), tools, "torch")
    learned = learned_agent(str(runs / "pgt-nav"), tools, "torch", terminal_goal=False)
    gnm = learned_agent(str(runs / "gnm-style"), tools, "torch")
    assert system.terminal_goal and not learned.terminal_goal and not gnm.terminal_goal, \
        "a policy that tracks no phase gets no terminal goal"
    for agent in (system, learned):
        agent.reset(scenario.instruction, scenario.plan)
        agent.observe(Observation(np.zeros((288, 512, 3), np.uint8), np.array(scenario.start_state[:3]), [], 0.0))
        agent.manager.index = len(scenario.plan.phases) - 1  # in the stop phase, with a fix of its target
        agent.manager.fix = TargetFix(10.0, 5.0, 0.3, 12, (1.0, 2.0))
    assert terminal_intent(system.report()).target_xy == (1.0, 2.0)
    intent = terminal_intent(learned.report())
    assert intent.stopping and intent.phase_aware and intent.target_xy is None and intent.stop_in is None


def test_the_demo_is_the_first_val_long_route_first_trial():
    from rivervln.evaluation.demo import DEMO_SPEC

    assert DEMO_SPEC == episode_specs("val", ["long"], 1, seed=1)[0]


def test_records_of_another_checkpoint_or_configuration_are_never_reused(runs, tmp_path):
    from rivervln.evaluation.episode_inputs import EvaluationInputsError
    from rivervln.utils.folder_lock import FolderBusyError, exclusive_folder

    groups = {"left": episode_specs("val", ["left"], 1)}
    first = evaluate_closed_loop({"pgt-nav": runs / "pgt-nav"}, groups, tmp_path, workers=1, config=SHORT,
                                 progress=False)
    other = _checkpoint(tmp_path / "b", "pgt-nav")  # same method and path shape, other weights
    state = load_file(other / checkpoint.WEIGHTS_FILE)
    first_key = next(k for k, v in state.items() if v.is_floating_point())
    state[first_key] = state[first_key] + 1.0
    save_file(state, other / checkpoint.WEIGHTS_FILE)
    with pytest.raises(EvaluationInputsError, match="another checkpoint"):
        evaluate_closed_loop({"pgt-nav": other}, groups, tmp_path, workers=1, config=SHORT, progress=False)
    with pytest.raises(EvaluationInputsError, match="another config"):
        evaluate_closed_loop({"pgt-nav": runs / "pgt-nav"}, groups, tmp_path, workers=1,
                             config=ClosedLoopConfig(time_limit_factor=0.2), progress=False)
    (tmp_path / "episodes" / "pgt-nav.inputs.json").unlink()
    with pytest.raises(EvaluationInputsError, match="no readable"):
        evaluate_closed_loop({"pgt-nav": runs / "pgt-nav"}, groups, tmp_path, workers=1, config=SHORT, progress=False)
    fresh = tmp_path / "fresh"
    again = evaluate_closed_loop({"pgt-nav": runs / "pgt-nav"}, groups, fresh, workers=1, config=SHORT,
                                 progress=False)
    def timeless(rows):
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]

    assert timeless(again["per_episode"]) == timeless(first["per_episode"]), "the same inputs, the same results"
    with exclusive_folder(fresh, "eval closed-loop"):
        with pytest.raises(FolderBusyError):
            evaluate_closed_loop({"pgt-nav": runs / "pgt-nav"}, groups, fresh, workers=1, config=SHORT,
                                 progress=False)


@pytest.mark.parametrize("edit, says", [
    (lambda r: r["row"].update(success=not r["row"]["success"]), "its row.success is"),
    (lambda r: r["row"].update(scr=r["row"]["scr"] + 0.5), "its row.scr is"),
    (lambda r: r["row"].pop("method"), "its row lacks \\['method'\\]"),
    (lambda r: r["row"].update(group="right"), "its row.group is 'right'"),
    (lambda r: r["row"].update(method="expert"), "its row.method is 'expert'"),
    (lambda r: r["metrics"].update(success=not r["metrics"]["success"]), "its metrics.success is"),
    (lambda r: r["outcome"].update(terminal_satisfied=True, reason="stopped"), "disagrees with its own run"),
    (lambda r: r["trajectory"].__setitem__(-1, [v + (40.0 if i < 2 else 0.0) for i, v in
                                                enumerate(r["trajectory"][-1])]), "disagrees with its own run"),
    (lambda r: r["observations"][0].update(pose=[1.0, 2.0]), "observations\\[0\\].pose is malformed"),
], ids=["success flipped", "scr raised", "row without method", "row of another group", "row of another method",
        "metrics edited", "outcome edited", "track edited", "observation pose malformed"])
def test_a_reused_record_must_agree_with_its_own_run(tmp_path, edit, says):
    from rivervln.evaluation.episode_inputs import EvaluationInputsError

    groups = {"left": episode_specs("val", ["left"], 1)}
    first = evaluate_closed_loop({"straight": None}, groups, tmp_path, workers=1, config=SHORT, progress=False)
    path = tmp_path / "episodes" / "straight" / f"{groups['left'][0].episode_id}.json"
    assert evaluate_closed_loop({"straight": None}, groups, tmp_path, workers=1, config=SHORT,
                                progress=False)["per_episode"] == first["per_episode"], "an untouched record is reused"
    record = json.loads(path.read_text())
    edit(record)
    path.write_text(json.dumps(record))
    with pytest.raises(EvaluationInputsError, match=says):
        evaluate_closed_loop({"straight": None}, groups, tmp_path, workers=1, config=SHORT, progress=False)
    assert json.loads(path.read_text()) == record, "the record is left as it was, for its owner to look at"
