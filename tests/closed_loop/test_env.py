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


NAN, INF = float("nan"), float("inf")


@pytest.mark.parametrize("key, value", [
    ("decision_interval", NAN), ("decision_interval", -1.0), ("decision_interval", 0.0), ("decision_interval", INF),
    ("decision_interval", 1e9), ("decision_interval", "2"), ("decision_interval", True), ("frame_spacing", 0.0),
    ("frame_spacing", NAN), ("max_speed", -1.0), ("max_speed", NAN), ("time_limit_factor", INF),
    ("time_limit_factor", 0.0), ("rest_time", NAN), ("rest_time", -6.0), ("stop_length", -1.0), ("stop_after", NAN),
    ("detector_noise", NAN), ("detector_noise", -1.0), ("record_images", "yes")])
def test_env_config_numbers_are_bounded(key, value):
    from rivervln.closed_loop import ClosedLoopConfig
    from rivervln.errors import ConfigError

    with pytest.raises(ConfigError, match=f"closed-loop config: {key} must be"):
        RiverVLNEnv(tasks=("left",), config={key: value})
    with pytest.raises(ConfigError, match=f"closed-loop config: {key} must be"):
        gym.make("RiverVLN-v0", tasks=("left",), config={key: value})
    with pytest.raises(ConfigError, match=key):
        ClosedLoopConfig(**{key: value})


@pytest.mark.parametrize("kwargs, says", [
    ({"tasks": ()}, "tasks must be a non-empty list"), ({"tasks": "left"}, "tasks must be a non-empty list"),
    ({"split": "bogus"}, "unknown split 'bogus'"),
    ({"dataset_seed": -1}, "dataset seed"), ({"dataset_seed": 2**40}, "dataset seed"),
    ({"dataset_seed": NAN}, "dataset seed"), ({"render_mode": "human"}, "render_mode"),
    ({"config": 3}, "config must be"), ({"config": {"observation": "numeric"}}, "observation config")])
def test_env_arguments_are_named_errors(kwargs, says):
    from rivervln.errors import ConfigError

    with pytest.raises(ConfigError, match=says):
        RiverVLNEnv(**({"tasks": ("left",)} | kwargs))


def test_env_reset_options_and_a_step_after_the_end_are_named_errors(renderer):
    from rivervln.errors import ConfigError, EpisodeOver

    env = RiverVLNEnv(tasks=("left",), renderer=renderer, config={"time_limit_factor": 0.01})
    for options, says in [({"task": "right"}, "not one of this env's tasks"), ({"episode": {"x": 1}}, "episode spec"),
                          ({"episode": 3}, "EpisodeSpec"), ({"seed": 1}, "reset options"), ("left", "reset options"),
                          ({"task": ["left"]}, "a task's name")]:
        with pytest.raises(ConfigError, match=says):
            env.reset(seed=1, options=options)
    env.reset(seed=1)
    *_, terminated, truncated, _ = env.step(np.tile([1.0, 0.0, 0.0], (6, 1)))
    assert terminated or truncated
    with pytest.raises(EpisodeOver, match="episode is over") as caught:
        env.step(np.tile([1.0, 0.0, 0.0], (6, 1)))
    assert isinstance(caught.value, ActionError) and isinstance(caught.value, RuntimeError), "as before, and named"
    env.reset(seed=1)  # the next episode runs
    env.step(np.tile([1.0, 0.0, 0.0], (6, 1)))


@pytest.mark.parametrize("spec_edit, says", [
    (lambda s: s.update(instruction=9), "instruction must be"), (lambda s: s.update(trial=-1), "trial must be"),
    (lambda s: s["route"].update(split="nowhere"), "split"), (lambda s: s["route"].update(seed=-3), "seed must be"),
    (lambda s: s["route"].pop("task"), "lacks \\['task'\\]"), (lambda s: s["route"].update(families=[]), "families"),
    (lambda s: s["route"].update(disturbance=NAN), "disturbance"), (lambda s: s.update(extra=1), "episode spec is"),
])
def test_an_episode_spec_dict_is_checked_field_by_field(spec_edit, says):
    from rivervln.closed_loop import EpisodeSpec
    from rivervln.data import RouteSpec
    from rivervln.errors import ConfigError

    spec = EpisodeSpec(RouteSpec(0, "val", 2, "left", ("urban", "rural"), "train"), 0, 0).to_dict()
    assert EpisodeSpec.from_dict(spec).to_dict() == spec
    spec_edit(spec)
    with pytest.raises(ConfigError, match=says):
        EpisodeSpec.from_dict(spec)


@pytest.mark.parametrize("key, value", [("noise", NAN), ("noise", -1.0), ("recall_max", 2.0), ("pixel_scale", 0.0),
                                        ("min_pixels", 1.5), ("range_decay", INF), ("jitter", NAN)])
def test_detector_config_numbers_are_bounded(key, value):
    from rivervln.errors import ConfigError
    from rivervln.sensors import DetectorConfig

    with pytest.raises(ConfigError, match=f"detector config: {key} must be"):
        DetectorConfig(**{key: value})
