import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from rivervln.closed_loop.env import RiverVLNEnv  # importing it registers RiverVLN-v0
from rivervln.errors import ActionError
from rivervln.world.categories import CATEGORIES


def test_env_passes_gymnasium_checker():
    env = gym.make("RiverVLN-v0", tasks=("left", "bridge"))
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_env_steps_are_receding_horizon_cycles(renderer):
    env = RiverVLNEnv(tasks=("left",), renderer=renderer, render_mode="rgb_array")
    obs, info = env.reset(seed=1)
    again, _ = env.reset(seed=1)
    assert np.array_equal(obs["image"], again["image"]) and obs["instruction"] == again["instruction"]
    assert obs["image"].shape == (288, 512, 3)
    assert set(obs) == {"image", "pose", "detections", "time", "instruction", "fork_ahead"}
    assert env.observation_space["fork_ahead"].contains(obs["fork_ahead"]), "the chart's distance to the fork"
    assert info["plan"]["phases"][0]["phase"] == "search", "the decomposed plan comes with reset"
    dets = obs["detections"]
    real = dets[dets[:, 0] >= 0]
    assert np.all(real[:, 0] < len(CATEGORIES)) and np.all((real[:, 1:5] >= 0) & (real[:, 1:5] <= 1))
    start = obs["pose"].copy()
    total = 0.0
    for _ in range(4):
        obs, reward, terminated, truncated, info = env.step(np.tile([1.0, 0.0, 0.0], (6, 1)))
        total += reward
    assert not terminated and not truncated
    assert 6.0 < np.hypot(*(obs["pose"][:2] - start[:2])) < 14.0, "four 2 s cycles at up to 1.5 m/s"
    assert 5.0 < total < 14.0, "the reward is progress along the route (m)"
    assert set(info["metrics"]) >= {"success", "scr", "plr", "collision", "wrong_passage", "spl", "ndtw"}
    assert env.render().shape == (288, 512, 3)


def test_env_refuses_bad_actions_and_use_after_close(renderer):
    env = RiverVLNEnv(tasks=("left",), renderer=renderer)
    obs, _ = env.reset(seed=2)
    pose = obs["pose"].copy()
    ok = np.tile([1.0, 0.0, 0.0], (6, 1))
    for shape in [(18,), (6, 3, 1), (3, 6)]:
        with pytest.raises(ActionError, match="shape"):
            env.step(np.ones(shape))
    partial = ok.copy()
    partial[4, 1] = np.nan
    for bad in (np.full((6, 3), np.nan), partial):
        with pytest.raises(ActionError, match="NaN"):
            env.step(bad)
    assert np.array_equal(env._obs()["pose"], pose), "a refused action does not move the boat"
    env.step(np.where(ok > 0, np.inf, ok))  # ±inf is clipped to the action space, as before
    own = RiverVLNEnv(tasks=("left",))
    own.reset(seed=2)
    own.close()
    with pytest.raises(ActionError, match="closed"):
        own.step(ok)


def test_calls_after_close_are_named_errors():
    env = gym.make("RiverVLN-v0").unwrapped
    env.close()
    with pytest.raises(ActionError, match="closed"):
        env.reset(seed=1)
    with pytest.raises(ActionError, match="closed"):
        env.step(np.zeros((6, 3)))
