"""RiverVLN-v0's observation types: the numeric one is arrays only, so RL libraries train on it."""

import warnings

import numpy as np
import pytest

from rivervln.closed_loop.env import RiverVLNEnv
from rivervln.errors import ConfigError
from rivervln.language import decompose
from rivervln.language.minilm_shape import TEXT_DIM
from rivervln.perception.grounding import GROUNDING_DIM
from rivervln.tasks.plan import PHASES

AHEAD = np.tile([[1.5, 0.0, 0.0]], (6, 1))


def _numeric(renderer, visual="none"):
    return RiverVLNEnv(tasks=("left",), renderer=renderer,
                       config={"observation": {"type": "numeric", "visual": visual}, "time_limit_factor": 0.5})


def test_stable_baselines3_accepts_the_numeric_observation_and_rejects_none_of_it(renderer):
    from stable_baselines3.common.env_checker import check_env

    env = _numeric(renderer)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # its advice on action scaling
        check_env(env)
    obs, _ = env.reset(seed=1)
    assert set(obs) == {"instruction", "phase", "grounding", "pose", "speed", "time", "fork_ahead"}
    assert obs["instruction"].shape == (TEXT_DIM,) and abs(np.linalg.norm(obs["instruction"]) - 1) < 1e-4
    assert obs["grounding"].shape == (GROUNDING_DIM,)
    phases = [PHASES[int(obs["phase"].argmax())]]
    for _ in range(30):
        obs, _, terminated, truncated, info = env.step(AHEAD)
        assert obs in env.observation_space and obs["phase"].sum() == 1.0
        phases.append(PHASES[int(obs["phase"].argmax())])
        if terminated or truncated:
            break
    assert len(set(phases)) > 1, "the online phase manager follows the plan"
    m = info["metrics"]
    assert m["p_total"] > 10, "the manager's phases are attached to the record: P-Acc is scored"


def test_the_numeric_observation_can_carry_pixels_or_the_frozen_features(renderer):
    env = _numeric(renderer, "features")
    obs, _ = env.reset(seed=2)
    assert obs["visual"].shape == (1280,) and obs["visual"].dtype == np.float32 and np.abs(obs["visual"]).sum() > 0
    env = _numeric(renderer, "pixels")
    obs, _ = env.reset(seed=2)
    assert obs["image"].shape == (288, 512, 3) and obs in env.observation_space


def test_observation_configs_are_strict(renderer):
    with pytest.raises(ConfigError, match="observation type 'kinematics'"):
        RiverVLNEnv(tasks=("left",), renderer=renderer, config={"observation": {"type": "kinematics"}})
    with pytest.raises(ConfigError, match="unknown key"):
        RiverVLNEnv(tasks=("left",), renderer=renderer, config={"observation": {"type": "numeric", "colour": 1}})
    with pytest.raises(ConfigError, match="unknown key"):
        RiverVLNEnv(tasks=("left",), renderer=renderer, config={"max_sped": 2.0})


def test_a_few_hundred_ppo_steps_train_on_it(renderer, tmp_path, monkeypatch):
    from stable_baselines3 import PPO

    monkeypatch.setenv("SB3_LOGDIR", str(tmp_path))  # its logger makes a folder, by default in the system's /tmp

    env = _numeric(renderer)
    model = PPO("MultiInputPolicy", env, n_steps=64, batch_size=32, n_epochs=2, seed=0, device="cpu")
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(total_timesteps=256)
    assert model.num_timesteps >= 256
    assert any(not np.array_equal(a.numpy(), b.detach().numpy()) for a, b in zip(before, model.policy.parameters(),
                                                                                 strict=True)), "PPO updated"
    obs, _ = env.reset(seed=3)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (6, 3) and action in env.action_space


def test_agents_and_the_perception_name_a_call_out_of_order():
    from rivervln.closed_loop import ExpertAgent
    from rivervln.closed_loop.agent import Observation
    from rivervln.errors import CallOrderError
    from rivervln.perception.onboard import OnboardPerception
    from rivervln.policies.modeling import make_processor
    from rivervln.policies.registry import config_of

    class Text:
        def encode(self, texts):
            return np.zeros((len(texts), 4), np.float32)

    perception = OnboardPerception(Text(), backbone=lambda frames: np.zeros((len(frames), 5), np.float32),
                                   history=3)
    obs = Observation(np.zeros((2, 2, 3), np.uint8), np.zeros(3))
    with pytest.raises(CallOrderError, match="reset"):
        perception.observe(obs)
    perception.reset("Stop.", decompose("Stop."))
    with pytest.raises(CallOrderError, match="observe the first frame"):
        make_processor(config_of("pgt-nav", visual_dim=5, visual_tokens=1))(perception)
    expert = ExpertAgent(np.array([[0.0, 0.0], [10.0, 0.0]]))
    expert.reset("Stop.", decompose("Stop."))
    with pytest.raises(CallOrderError, match="observe the first frame"):
        expert.act()
