import numpy as np
import pytest
from closed_loop_helpers import PerceivingExpert

from rivervln.closed_loop import ClosedLoopConfig, ClosedLoopSession, ExpertAgent, Scenario, StraightAgent, run_episode
from rivervln.closed_loop.metrics import episode_metrics, ndtw
from rivervln.closed_loop.record import Outcome
from rivervln.evaluation.demo import DEMO_SPEC
from rivervln.geometry import increments_from_waypoints
from rivervln.language import decompose


@pytest.mark.parametrize("which", ["left", "demo"])
def test_reference_intent_succeeds_in_closed_loop(which, left_scenario, renderer):
    """The whole loop (render, detector, phase manager, planner, 20 Hz control, Otter dynamics) with the
    expert's intent as the policy: the route is completed and scored a success. "demo" is the Long
    route of ``rivervln demo``: a three-opening bridge, a gate, a turn and a stop."""
    sc = left_scenario if which == "left" else Scenario(DEMO_SPEC)
    agent = PerceivingExpert(sc.reference_path)
    result = run_episode(sc, agent, renderer, plan=decompose(sc.instruction))
    rec = result.record
    m = episode_metrics(rec)
    assert rec["outcome"]["reason"] == "stopped", rec["outcome"]
    assert [s["status"] for s in rec["outcome"]["stages"]] == ["done"] * len(sc.route.subgoals), rec["outcome"]
    assert rec["outcome"]["terminal_satisfied"] and m["success"] and m["scr"] == 1.0 and not m["wrong_passage"]
    assert 0.9 < m["plr"] < 1.15 and m["ndtw"] > 0.6 and m["spl"] > 0.85
    assert m["p_total"] == len(rec["observations"]) == agent.seen and m["p_correct"] / m["p_total"] > 0.6
    assert rec["outcome"]["plan_complete"], "the online phase manager reached the stop phase"
    spacing = np.hypot(*np.diff(np.array([o["pose"][:2] for o in rec["observations"]]), axis=0).T)
    assert np.all(spacing[:-1] < 1.2), "one observation per metre of travel"
    assert len(rec["decisions"]) == pytest.approx(rec["duration_s"] / 2.0, abs=1.5), "a decision every 2 s"
    if which == "demo":
        assert [s["kind"] for s in rec["outcome"]["stages"]] == ["pass_bridge", "pass_gate", "turn"]
        return
    again = run_episode(sc, PerceivingExpert(sc.reference_path), renderer).record
    assert again["trajectory"] == rec["trajectory"], "same seed, same episode"
    assert again["observations"] == rec["observations"]


def test_the_expert_corrects_from_an_off_reference_start(left_scenario, renderer):
    """The expert's intent is from the current state: started 4 m to the side of the reference and
    turned 25 degrees away, it rejoins it and still takes the instructed opening. (To the right of the
    reference: 4 m to its left the hull starts 1.4 m from a gate post it is turned toward, and from rest
    it cannot turn away in time; the planner has no model of the hull's turn.)"""
    import dataclasses

    sc = Scenario(left_scenario.spec)
    x, y, yaw = sc.start_state[:3]
    off = np.array(sc.start_state, float)
    off[:3] = [x + 4.0 * np.sin(yaw), y - 4.0 * np.cos(yaw), yaw - np.radians(25)]
    sc.expert = dataclasses.replace(sc.expert, trajectory=dataclasses.replace(
        sc.expert.trajectory, states=np.vstack([off[None], sc.expert.trajectory.states[1:]])))
    rec = run_episode(sc, ExpertAgent.for_scenario(sc), renderer).record
    m = episode_metrics(rec)
    assert m["success"], rec["outcome"]
    assert m["p_total"] == 0 and m["g_total"] == 0, "an agent without a phase reports none"


def test_agents_get_sensor_outputs_only_and_bad_actions_are_named(left_scenario, renderer):
    from rivervln.errors import ActionError

    sess = ClosedLoopSession(left_scenario, decompose(left_scenario.instruction), renderer)
    obs = sess.reset()[0]
    assert obs.detections and all(d.object_id is None and not d.extra for d in obs.detections)
    assert sess.probe._shown[0][1] != [None] * len(obs.detections), "the probe keeps the truth"
    assert all(d.pixels is not None and d.pixels > 0 for d in obs.detections), "the detector's mask areas"
    from rivervln.world.chart import ForkChart
    assert obs.fork_ahead == ForkChart(left_scenario.world).fork_ahead(obs.pose[:2]) > 0, "the chart's fork"
    for bad in (np.zeros((2, 3)), np.full((6, 3), np.nan), np.zeros(18)):
        with pytest.raises(ActionError):
            sess.step(bad)


def test_straight_floor_runs_and_is_scored(left_scenario, renderer):
    from rivervln.closed_loop import PartTimes

    times = PartTimes()
    rec = run_episode(left_scenario, StraightAgent(), renderer, times=times).record
    assert len(rec["decisions"]) > 3 and all(o["phase"] is None for o in rec["observations"])
    assert not episode_metrics(rec)["success"]
    assert set(times.seconds) == {"render", "planner", "shield", "observe", "act"}
    assert all(v > 0 for v in times.seconds.values())
    assert sum(times.seconds.values()) < rec["wall_s"], "the parts are timed inside the episode's wall time"


def test_planner_keeps_a_bad_policy_off_the_bank(left_scenario, renderer):
    """A policy that always heads for the left bank: the safety planner stops it short of the bank."""
    sc = left_scenario
    sess = ClosedLoopSession(sc, decompose(sc.instruction), renderer, ClosedLoopConfig(time_limit_factor=0.5))
    sess.reset()
    bank = sc.start_state[2] + np.pi / 2
    ahead = np.arange(1, 7)[:, None] * np.array([np.cos(bank), np.sin(bank)])
    turn_left = None
    while not sess.done:
        anchor = sess.last_pose
        turn_left = increments_from_waypoints(np.column_stack([anchor[:2] + ahead, np.full(6, bank)]), anchor)
        sess.step(turn_left)
    rec = sess.record()
    assert rec.outcome.reason in (Outcome.STOPPED, Outcome.TIME_LIMIT), rec.outcome
    assert any(d["goal_moved"] or not d["found"] for d in rec.decisions)
    assert not episode_metrics(rec)["success"]
    with pytest.raises(RuntimeError, match="over"):
        sess.step(turn_left)


def test_ndtw():
    line = np.column_stack([np.linspace(0, 50, 51), np.zeros(51)])
    assert ndtw(line, line) == pytest.approx(1.0)
    assert ndtw(line + [0, 3.0], line) == pytest.approx(np.exp(-1.0), rel=0.05)
    assert ndtw(line + [0, 10.0], line) < ndtw(line + [0, 3.0], line)


def test_running_ndtw_equals_the_whole_computation_as_the_path_grows():
    from rivervln.closed_loop.metrics import RunningNDTW

    rng = np.random.default_rng(3)
    reference = np.column_stack([np.linspace(0, 40, 81), 3 * np.sin(np.linspace(0, 3, 81))])
    steps = rng.normal([0.25, 0.0], [0.05, 0.08], size=(400, 2))
    executed = np.cumsum(np.vstack([[0.0, 0.5], steps]), axis=0)  # a wobbly track, 10 Hz-like points
    running = RunningNDTW(reference)
    for n in (1, 2, 5, 17, 40, 41, 120, 121, 122, 300, 401):
        assert running.update(executed[:n]) == ndtw(executed[:n], reference), f"after {n} points"
    assert running.kept > 50, "the settled samples' rows are kept, not recomputed"


def test_env_metrics_use_the_running_ndtw_and_match_the_record(renderer):
    from rivervln.closed_loop.env import RiverVLNEnv

    env = RiverVLNEnv(tasks=("left",), renderer=renderer)
    env.reset(seed=2)
    for _ in range(4):
        _, _, _, _, info = env.step(np.tile([[1.5, 0.0, 0.0]], (6, 1)))
    assert info["metrics"]["ndtw"] == episode_metrics(env.session.record())["ndtw"]


def test_a_terminal_stop_is_final_and_holds_against_the_current(left_scenario, renderer):
    """Once the vessel comes to rest in a terminal stop it keeps station there: in the strongest current
    the benchmark draws (0.5 m/s downstream), the expert's stop moves it no more than 1 m until the
    episode ends, and later decisions are recorded but not executed."""
    from rivervln.closed_loop.agent import terminal_intent
    from rivervln.vessel import RiverCurrent
    from rivervln.vessel.current import MAX_CONFIGURABLE_CURRENT

    sc = left_scenario
    session = ClosedLoopSession(sc, decompose(sc.instruction), renderer)
    agent = ExpertAgent.for_scenario(sc)
    agent.reset(sc.instruction, session.plan)
    new = session.reset()
    session.vessel.current = RiverCurrent(sc.world, max_speed=MAX_CONFIGURABLE_CURRENT)
    while not session.done:
        for obs in new:
            agent.observe(obs)
        new = session.step(agent.act(), terminal=terminal_intent(agent.report()))
    assert session.final_stop is not None and session.outcome == Outcome.STOPPED
    rows = session.states.rows
    after = rows[rows[:, 6] >= session.final_stop_t]
    assert len(after) * session.control.dt >= session.config.rest_time, "it rested there until the end"
    assert np.hypot(*(after[:, :2] - session.final_stop).T).max() <= 1.0
    finals = [d for d in session.probe.decisions if d.get("final")]
    assert all(d["hold"] == np.round(session.final_stop, 3).tolist() for d in finals)
    assert episode_metrics(session.record())["success"]


def test_an_unreadable_instruction_ends_the_episode_as_a_failure(left_scenario, renderer, monkeypatch):
    """No agent is handed the true plan: an instruction the decomposer cannot read ends its episode before
    the start, with its own outcome, and scores a failure."""
    from rivervln.closed_loop.record import EpisodeRecord

    sc = Scenario(left_scenario.spec)
    monkeypatch.setattr(type(sc), "instruction", property(lambda self: "Glide past the heron and moor by the willow."))
    plan, source = sc.decomposed_plan()
    assert plan is None and source.startswith("unreadable")

    class Untouchable(StraightAgent):
        def reset(self, instruction, plan):
            raise AssertionError("the agent must not run")

    rec = run_episode(sc, Untouchable(), renderer)
    assert rec.episode.outcome.reason == Outcome.UNREADABLE and rec.episode.plan is None
    m = episode_metrics(rec.record)
    assert not m["success"] and m["scr"] == 0.0
    again = EpisodeRecord.from_dict(rec.record)
    assert again.plan is None and again.outcome.reason == "unreadable instruction"


def test_the_executor_hears_whether_the_plans_stop_target_stands_in_the_water():
    from rivervln.closed_loop.agent import AgentReport, terminal_intent
    from rivervln.perception.target_fix import TargetFix
    from rivervln.tasks.plan import Phase

    fix = TargetFix(10.0, 5.0, 0.3, 12, (1.0, 2.0))
    for target, in_water in (("moored_boat", True), ("buoy", True), ("building", False), (None, False)):
        intent = terminal_intent(AgentReport(Phase.STOP_NEAR, 3, None, fix, None, target))
        assert intent.in_water is in_water and intent.target_xy == (1.0, 2.0)
        assert intent.to_dict()["in_water"] is in_water
