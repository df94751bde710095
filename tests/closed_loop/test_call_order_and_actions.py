"""The Python API's call order and arguments are named errors, never tracebacks (issue 34C, item 4):
PolicyAgent.act() before reset(), reset() of the wrong types, an action of text, complex numbers or
objects, and a NaN or infinite pose entering the onboard perception's motion history."""

import numpy as np
import pytest

from rivervln.closed_loop import ClosedLoopConfig, PolicyAgent
from rivervln.closed_loop.agent import Observation
from rivervln.closed_loop.env import RiverVLNEnv
from rivervln.closed_loop.runner import ClosedLoopSession
from rivervln.errors import ActionError, CallOrderError, ConfigError, VesselStateError
from rivervln.language import decompose
from rivervln.perception.onboard import OnboardPerception
from rivervln.policies.registry import config_of

PLAN = decompose("Stop.")
FRAME = np.zeros((2, 2, 3), np.uint8)


class Text:
    def encode(self, texts):
        return np.zeros((len(texts), 4), np.float32)


def _features(frames):
    return np.zeros((len(frames), 5), np.float32)


def _agent():
    return PolicyAgent(None, config_of("pgt-nav", visual_dim=5, visual_tokens=1), _features, Text())


def test_policy_agent_act_before_reset_or_the_first_observation_says_what_to_call():
    agent = _agent()
    with pytest.raises(CallOrderError, match=r"act\(\) before reset\(\).*reset\(instruction, plan\)"):
        agent.act()  # was an AttributeError from the processor
    with pytest.raises(CallOrderError, match="before reset"):
        agent.inputs()
    with pytest.raises(CallOrderError, match="reset"):
        agent.observe(Observation(FRAME, np.zeros(3)))
    assert agent.report().phase is None, "a report before reset() is empty, as before"
    agent.reset("Stop.", PLAN)
    with pytest.raises(CallOrderError, match="observe the first frame"):
        agent.act()


@pytest.mark.parametrize("instruction, plan", [(5, PLAN), ("Stop.", "Stop."), (None, None), (PLAN, "Stop."),
                                               (["Stop."], PLAN), ("Stop.", PLAN.to_dict())])
def test_reset_with_arguments_of_the_wrong_type_is_a_config_error(instruction, plan):
    for target in (_agent(), OnboardPerception(Text())):
        with pytest.raises(ConfigError, match=r"reset\(instruction, plan\) takes the instruction's text"):
            target.reset(instruction, plan)
    agent = _agent()
    agent.reset("Stop.", PLAN)  # the right types still start an episode
    agent.observe(Observation(FRAME, np.zeros(3)))
    assert len(agent.perception.features) == 1


@pytest.mark.parametrize("pose, t", [
    ([np.nan, 0.0, 0.0], 0.5), ([0.0, np.inf, 0.0], 0.5), ([0.0, 0.0, -np.inf], 0.5), ([1.0, 0.0, 0.0], np.nan),
    ([1.0, 0.0, 0.0], np.inf), ([1.0, 0.0], 0.5), ([1.0, 0.0, 0.0, 0.0], 0.5), (["a", "b", "c"], 0.5),
    ([1.0, [2.0], 0.0], 0.5), (None, 0.5), ([1.0, 0.0, 0.0], "soon"),
])
@pytest.mark.parametrize("backbone", [True, False])
def test_a_pose_that_is_not_three_finite_numbers_is_refused_where_it_enters(pose, t, backbone):
    """A NaN pose made NaN increments, speeds and phase-manager distances silently."""
    perception = OnboardPerception(Text(), backbone=_features if backbone else None, history=3 if backbone else None)
    perception.reset("Stop.", PLAN)
    perception.observe(Observation(FRAME, np.zeros(3), t=0.0))
    kept = (list(perception.motion), list(perception.dt), perception.step, perception.speed, perception.last_t)
    with pytest.raises(VesselStateError, match="three finite numbers|is \\(x m, y m, yaw rad\\)"):
        perception.observe(Observation(FRAME, pose, t=t))
    assert (list(perception.motion), list(perception.dt), perception.step, perception.speed,
            perception.last_t) == kept, "nothing of the refused observation is kept"
    assert np.array_equal(perception.last_pose, np.zeros(3))
    perception.observe(Observation(FRAME, np.array([1.0, 0.0, 0.0]), t=1.0))  # and the next good one is taken
    assert perception.step == 1.0 and perception.speed == 1.0


BAD_ACTIONS = {
    "object dtype": np.array([[object()] * 3] * 6, dtype=object),
    "object dtype of floats": np.ones((6, 3)).astype(object),
    "strings": np.full((6, 3), "1.0"),
    "a list of strings": [["1", "0", "0"]] * 6,
    "bytes": np.full((6, 3), b"1"),
    "ragged": [[1.0, 0.0, 0.0]] * 5 + [[1.0, 0.0]],
    "complex": np.ones((6, 3)) * 1j,
    "complex of zero imaginary part": np.ones((6, 3), complex),
    "python complex": [[1 + 0j, 0, 0]] * 6,
    "None": None,
    "a dict": {"dx": 1.0},
    "dates": np.full((6, 3), np.datetime64("2026-01-01")),
}


@pytest.fixture(scope="module")
def env(renderer):
    env = RiverVLNEnv(tasks=("left",), renderer=renderer, config={"time_limit_factor": 0.5})
    env.reset(seed=2)
    return env


@pytest.mark.parametrize("name", list(BAD_ACTIONS))
def test_env_step_with_an_action_of_no_real_numbers_is_an_action_error(env, name):
    pose = env._obs()["pose"].copy()
    with pytest.raises(ActionError, match="an action is an array of real numbers"):
        env.step(BAD_ACTIONS[name])
    assert np.array_equal(env._obs()["pose"], pose), "a refused action does not move the boat"


def test_env_still_takes_what_it_took(env):
    for good in ([[1, 0, 0]] * 6, np.ones((6, 3), np.float32), np.ones((6, 3), bool), np.ones((6, 3), np.int8)):
        env.step(good)


def test_the_session_refuses_an_action_of_no_real_numbers(left_scenario, renderer):
    session = ClosedLoopSession(left_scenario, left_scenario.plan, renderer, ClosedLoopConfig(time_limit_factor=0.2))
    session.reset()
    for name in ("strings", "complex", "ragged", "object dtype"):
        with pytest.raises(ActionError, match="an action is an array of real numbers"):
            session.step(BAD_ACTIONS[name])
    session.step(np.tile([1.0, 0.0, 0.0], (6, 1)))
