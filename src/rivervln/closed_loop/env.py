"""``RiverVLN-v0``: the closed loop as a Gymnasium environment; one step is one receding-horizon cycle.

- Observation (a ``Dict``; ``config={"observation": {"type": "numeric", ...}}`` gives arrays only
  instead, see :mod:`rivervln.closed_loop.observations`), by default exactly what a closed-loop
  :class:`~rivervln.closed_loop.agent.Agent` gets:
  ``image`` the newest camera frame (288, 512, 3) uint8 after the dataset's JPEG pipeline; ``pose``
  world (x m, y m, yaw rad); ``detections`` the simulated detector's output on that frame,
  (MAX_DETECTIONS, 6) rows of (category index into :data:`rivervln.world.categories.CATEGORIES`,
  normalised box x0 y0 x1 y1, score), padded with rows of -1; ``time`` the episode time (s);
  ``fork_ahead`` the chart's distance (m along the channel) to the next fork downstream (capped at
  FORK_HORIZON, 10 km: no fork ahead);
  ``instruction`` the text. ``info["plan"]`` after reset is the rule decomposer's plan of it (what
  the :class:`~rivervln.closed_loop.PolicyAgent` follows with its own phase manager).
- Action: six body-frame SE(2) increments (6, 3) = (dx m, dy m, dyaw rad) from the newest
  observation's pose (REP-103: x forward, y left, yaw counter-clockwise), clipped to the action space
  (±inf included); another shape, a NaN, or what is no array of real numbers (text, complex numbers,
  objects, a ragged list) raises ``ActionError``. The safety planner plans to W3 and
  the vessel tracks it for 2 s.
- Reward: metres of progress along the route's centerline, +10 on success, -10 on contact.
- ``terminated`` when the episode ends at rest or on contact, ``truncated`` at the time limit;
  ``info`` has the running metrics (SR, SCR, PLR, Coll, WPR, SPL, nDTW).
- ``config``: a ClosedLoopConfig, or a dict of its keys plus ``"observation"`` (ObservationConfig's).
- ``reset(seed=..., options={"episode": EpisodeSpec or its dict, "task": name})``: without an
  episode, one of the split's scenarios is drawn with the seed. ``dataset_seed`` picks the dataset
  seed the scenarios come from (0: the seed of the shipped models' training build; how its Long routes
  relate to the ones they were trained on: docs/closed_loop.md).

``import rivervln.closed_loop.env`` registers it; ``gymnasium.make("rivervln.closed_loop.env:RiverVLN-v0")``
imports and makes it in one call.
"""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from rivervln.closed_loop.actions import real_array
from rivervln.closed_loop.episodes import EpisodeSpec, Scenario, episode_specs
from rivervln.closed_loop.observations import ObservationConfig, make_observer
from rivervln.closed_loop.record import Outcome
from rivervln.closed_loop.runner import ClosedLoopConfig, ClosedLoopSession
from rivervln.data.builder import PAPER_SCALE
from rivervln.errors import ActionError, ConfigError, EpisodeOver
from rivervln.tasks import TASK_FAMILIES
from rivervln.tasks.intent import HORIZON
from rivervln.tasks.splits import VAL

ACTION_LOW = np.array([-1.0, -2.0, -math.pi / 2], np.float32)
ACTION_HIGH = np.array([3.0, 2.0, math.pi / 2], np.float32)
SUCCESS_REWARD, CONTACT_PENALTY = 10.0, -10.0


class RiverVLNEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 2}

    def __init__(self, split: str = VAL, tasks: tuple[str, ...] | list[str] = TASK_FAMILIES, scale: str = PAPER_SCALE,
                 config: ClosedLoopConfig | dict | None = None, render_mode: str | None = None, renderer=None,
                 dataset_seed: int = 0):
        from rivervln.sensors import Renderer

        if render_mode not in (None, "rgb_array"):
            raise ConfigError(f"render_mode must be None or 'rgb_array'; got {render_mode!r:.40}")
        self.render_mode = render_mode
        self.config, observation = _configs(config)
        self.specs = {t: episode_specs(split, [t], 24, scale, dataset_seed) for t in _task_names(tasks)}
        self.renderer = renderer or Renderer()
        cam = self.renderer.camera
        self.observer = make_observer(observation, (cam.height, cam.width, 3))
        self.observation_space = self.observer.space
        self.action_space = spaces.Box(np.tile(ACTION_LOW, (HORIZON, 1)), np.tile(ACTION_HIGH, (HORIZON, 1)),
                                       (HORIZON, 3), np.float32)
        self.session: ClosedLoopSession | None = None
        self._last = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if self.renderer is None:
            raise ActionError("this environment is closed; make a new one")
        super().reset(seed=seed)
        options = _reset_options(options)
        spec = options.get("episode")
        if isinstance(spec, dict):
            spec = EpisodeSpec.from_dict(spec)
        if spec is None:
            task = options.get("task") or list(self.specs)[int(self.np_random.integers(len(self.specs)))]
            if task not in self.specs:
                raise ConfigError(f"task {task!r:.40} is not one of this env's tasks {list(self.specs)}")
            pool = self.specs[task]
            spec = pool[int(self.np_random.integers(len(pool)))]
        scenario = Scenario(spec)
        plan, source = scenario.decomposed_plan()
        if plan is None:
            raise ConfigError(f"episode {spec.episode_id}: the instruction {scenario.instruction!r} is {source}; "
                              f"the environment hands no agent the true plan, so it cannot run this episode")
        self.session = ClosedLoopSession(scenario, plan, self.renderer, self.config)
        self.observer.reset(scenario.instruction, plan)
        new = self.session.reset()
        self._observe(new)
        self._last = new[-1]
        self._progress = self._along()
        return self._obs(), self._info() | {"plan": plan.to_dict(), "plan_source": source}

    def step(self, action):
        if self.renderer is None:
            raise ActionError("this environment is closed; make a new one")
        if self.session is None:
            raise ActionError("call reset() before step()")
        if self.session.done:
            raise EpisodeOver(f"the episode is over ({self.session.outcome}: terminated or truncated); call reset() "
                              "before the next step()")
        action = real_array(action)  # text, complex numbers, objects, a ragged list: ActionError
        if action.shape != (HORIZON, 3):
            raise ActionError(f"an action is ({HORIZON}, 3) body-frame increments (dx m, dy m, dyaw rad); got shape "
                              f"{action.shape}")
        action = np.clip(action, ACTION_LOW, ACTION_HIGH)  # ±inf clips; a NaN stays and the session refuses it
        new = self.session.step(action, terminal=self.observer.terminal)
        self._observe(new)
        if new:
            self._last = new[-1]
        along = self._along()
        reward = along - self._progress
        self._progress = along
        info = self._info()
        outcome = self.session.outcome
        terminated = outcome is not None and outcome != Outcome.TIME_LIMIT
        truncated = outcome == Outcome.TIME_LIMIT
        if outcome is not None:
            m = info["metrics"]
            reward += SUCCESS_REWARD * m["success"] + CONTACT_PENALTY * outcome.is_contact
        return self._obs(), float(reward), terminated, truncated, info

    def render(self):
        if self.render_mode == "rgb_array" and self._last is not None:
            return self._last.rgb
        return None

    def close(self):
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None

    def _along(self) -> float:
        s = self.session.state
        return self.session.probe.geo.along((s.x, s.y))

    def _observe(self, new: list) -> None:
        for obs in new:
            self.observer.observe(obs)
            report = self.observer.report()
            if report is not None:
                self.session.probe.attach(report)

    def _obs(self) -> dict:
        return self.observer(self._last)

    def _info(self) -> dict:
        sess = self.session
        return {"episode_id": sess.scenario.spec.episode_id, "task": sess.scenario.route.task,
                "outcome": sess.outcome, "stages": [dataclasses.asdict(st) for st in sess.probe.tracker.stages],
                "true_phase": sess.probe.observations[-1].true_phase, "metrics": sess.metrics()}


def _task_names(tasks) -> list[str]:
    """The env's task families: a non-empty list or tuple of names (a bare string would be its letters)."""
    if isinstance(tasks, str) or not isinstance(tasks, (list, tuple)) or not tasks:
        raise ConfigError(f"tasks must be a non-empty list of task families (of {list(TASK_FAMILIES)}); got "
                          f"{tasks!r:.60}")
    return list(dict.fromkeys(tasks))


def _reset_options(options) -> dict:
    """``reset``'s options: None or a dict of "episode" (an EpisodeSpec or its dict) and "task"."""
    options = {} if options is None else options
    if not isinstance(options, dict) or set(options) - {"episode", "task"}:
        raise ConfigError(f"reset options are a dict of 'episode' (an EpisodeSpec or its dict) and 'task'; got "
                          f"{options!r:.80}")
    spec = options.get("episode")
    if spec is not None and not isinstance(spec, (dict, EpisodeSpec)):
        raise ConfigError(f"options['episode'] must be an EpisodeSpec or its dict; got {type(spec).__name__}")
    if not isinstance(options.get("task") or "", str):
        raise ConfigError(f"options['task'] must be a task's name; got {options['task']!r:.40}")
    return options


def _configs(config: ClosedLoopConfig | dict | None) -> tuple[ClosedLoopConfig, ObservationConfig]:
    """The closed loop's config and the observation's: a dict holds ClosedLoopConfig's keys and, under
    ``"observation"``, ObservationConfig's (strict about unknown keys in both)."""
    if config is not None and not isinstance(config, (dict, ClosedLoopConfig)):
        raise ConfigError(f"config must be a ClosedLoopConfig or a dict of its keys; got {type(config).__name__}")
    if not isinstance(config, dict):
        return config or ClosedLoopConfig(), ObservationConfig()
    rest = dict(config)
    observation = ObservationConfig.from_dict(rest.pop("observation", None) or {})
    return ClosedLoopConfig.from_dict(rest), observation


gym.register(id="RiverVLN-v0", entry_point="rivervln.closed_loop.env:RiverVLNEnv")
