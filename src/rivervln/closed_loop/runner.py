"""The receding-horizon loop (paper §III-D): observe, predict six increments, plan to W3, track, repeat.

A :class:`ClosedLoopSession` is one episode's world side. Time runs at the controller's 20 Hz on the
Otter dynamics (100 Hz inside). It takes one :class:`~rivervln.closed_loop.agent.Observation` per
metre of travel (the rendered frame through the dataset's JPEG pipeline, the pose, the simulated
detector's detections, the time): sensor outputs only. :meth:`ClosedLoopSession.step` takes one
decision, six body-frame increments from the newest observation's pose, hands it to the
:class:`~rivervln.planning.Executor` (plan to W3, look-ahead, stop rule), and the path follower tracks
the result for ``decision_interval`` s, after which the rest is discarded. Its
:class:`~rivervln.closed_loop.probe.EpisodeProbe` holds the evaluator's ground truth and the record.
The episode ends at rest (``rest_time`` s below the rest speed), on contact with a bank or obstacle,
or at the time limit (``time_limit_factor`` x the expert's duration).
"""

from __future__ import annotations

import math
import time
from collections import defaultdict
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass
from functools import cached_property
from typing import Protocol

import numpy as np

from rivervln.closed_loop.actions import real_array
from rivervln.closed_loop.agent import Agent, Observation, terminal_intent
from rivervln.closed_loop.episodes import Scenario
from rivervln.closed_loop.probe import EpisodeProbe
from rivervln.closed_loop.record import TRACK_COLUMNS, EpisodeRecord, Outcome
from rivervln.config import check_ranges, from_dict
from rivervln.data.format import jpeg_roundtrip
from rivervln.errors import ActionError, EpisodeOver
from rivervln.geometry import compose
from rivervln.planning import Executor, SafetyPlanner, Shield
from rivervln.planning.executor import STOP_DECEL, final_hold_yaw, hold_path
from rivervln.planning.terminal import NO_STOP, TerminalIntent
from rivervln.sensors import DetectorConfig, Renderer, SimulatedDetector, public_detections
from rivervln.tasks.plan import Phase, PhasePlan
from rivervln.tasks.route import REST_SPEED
from rivervln.vessel import Catamaran, ControllerConfig, PathFollower, RiverCurrent, VesselState
from rivervln.world.chart import ForkChart
from rivervln.world.queries import FootprintWatch

CLOSED_LOOP_SPEED = 1.5  # m/s, the closed loop's speed cap (paper: <= 1.5 m/s; the expert drives at EXPERT_SPEED)
TRACK_EVERY = 4  # control ticks between stage-tracker updates (0.3 m at 1.5 m/s; crossings are interpolated)


@dataclass(frozen=True)
class ClosedLoopConfig:
    decision_interval: float = 2.0  # s between policy decisions (paper: 2 s)
    frame_spacing: float = 1.0  # m of travel between observations (the dataset's history spacing)
    max_speed: float = CLOSED_LOOP_SPEED  # m/s
    time_limit_factor: float = 3.0  # x the expert's duration
    rest_time: float = 6.0  # s at rest that ends the episode
    stop_length: float = 1.5  # m; a predicted six-waypoint path shorter than this is a stop ...
    stop_after: float = 10.0  # m ... once the vessel has travelled this far (it starts at rest, like the data)
    detector_noise: float = 1.0
    record_images: bool = False  # keep each observation's RGB (for videos)

    def __post_init__(self) -> None:
        check_ranges(self, CLOSED_LOOP_BOUNDS, flags=("record_images",), where="closed-loop config")

    @classmethod
    def from_dict(cls, data: dict) -> ClosedLoopConfig:
        return from_dict(cls, data, where="closed-loop config")


CLOSED_LOOP_BOUNDS = {  # ClosedLoopConfig's numbers: a decision lasts at least one 20 Hz tick, the rest is sane
    "decision_interval": (0.05, 60.0), "frame_spacing": (0.1, 100.0), "max_speed": (0.1, 3.0),
    "time_limit_factor": (0.01, 100.0), "rest_time": (0.0, 600.0), "stop_length": (0.0, 100.0),
    "stop_after": (0.0, 10_000.0), "detector_noise": (0.0, 10.0)}


class ClosedLoopSession:
    """One episode: ``reset()`` gives the first observation, each ``step(increments)`` the new ones.
    ``plan`` is the plan the agent follows (kept in the record beside the true one)."""

    def __init__(self, scenario: Scenario, plan: PhasePlan | None, renderer: Renderer,
                 config: ClosedLoopConfig | None = None,
                 times: PartTimes | None = None):
        self.scenario, self.plan, self.renderer = scenario, plan, renderer
        self.times = times
        self.config = config or ClosedLoopConfig()
        world = scenario.world
        self.chart = ForkChart(world)  # the map's forks and channels, as the safety planner has the map
        self.executor = Executor(SafetyPlanner(world), self.config.stop_length, self.config.stop_after,
                                 decel=STOP_DECEL, chart=self.chart)
        self.shield = Shield(world)  # every decision's motion simulated before it runs
        self.control = ControllerConfig(max_speed=self.config.max_speed, decel=STOP_DECEL)
        self.limit = self.config.time_limit_factor * scenario.reference_duration

    def reset(self) -> list[Observation]:
        cfg, sc = self.config, self.scenario
        spec, world = sc.spec, sc.world
        self.renderer.load_world(world)
        self.renderer.randomize(appearance_seed(spec))
        self.detector = SimulatedDetector(DetectorConfig(noise=cfg.detector_noise), seed=detector_seed(spec))
        self.vessel = Catamaran(current=RiverCurrent(world, max_speed=sc.expert.current_speed))
        self.probe = EpisodeProbe(sc, self.plan)
        self._footprint = FootprintWatch(world.map)  # the hull's collision test, skipped in open water
        s0 = sc.start_state
        self.state = VesselState.from_pose(s0[:3], u=float(s0[3]))
        ahead = compose(self.state.pose, (1.0, 0.0, 0.0))[:2]
        self.follower = PathFollower(self.vessel, [self.state.pose[:2], ahead], self.control, stop_at_end=True)
        self.states = StateLog()
        self.images: list[np.ndarray] = []
        self.outcome: Outcome | None = None
        self._rest_since: float | None = None
        self._travel = 0.0  # m since the last observation
        self._ticks = 0
        self._frames = 0
        self._odometer = 0.0  # m travelled in the episode
        self._terminal = False  # the current decision is a terminal stop (a stop phase's, or the prediction's own)
        self.final_stop: np.ndarray | None = None  # where the vessel came to rest in a terminal stop: held for good
        self.final_stop_t: float | None = None  # s, when it did
        self.last_pose = np.array(self.state.pose)
        return [self._observe()]

    @property
    def done(self) -> bool:
        return self.outcome is not None

    def step(self, increments: np.ndarray, stop_phase: bool = False,
             terminal: TerminalIntent | None = None) -> list[Observation]:
        """One decision: ``increments`` (K >= 3, 3) body-frame from :attr:`last_pose`; ``terminal`` the
        agent's stop phase, its target's fix and a bare stop's expected distance (``stop_phase`` True
        alone: a bare stop phase with neither). Runs one decision interval (or until the episode ends)
        and returns the observations taken meanwhile. Once the vessel has come to rest in a terminal
        stop it holds there: later decisions are recorded but not executed."""
        if self.done:
            raise EpisodeOver(f"the episode is over ({self.outcome}); reset() first")
        increments = real_array(increments)  # text, complex numbers, objects, a ragged list: ActionError
        if increments.ndim != 2 or increments.shape[0] < 3 or increments.shape[1] != 3:
            raise ActionError(f"an action is (K >= 3, 3) body-frame increments (dx, dy, dyaw); got shape "
                              f"{increments.shape}")
        if not np.isfinite(increments).all():
            raise ActionError("the action has non-finite increments (NaN or inf)")
        if terminal is None:
            terminal = TerminalIntent(Phase.STOP, phase_aware=True) if stop_phase else NO_STOP
        s = self.state
        if self.final_stop is not None:
            self.probe.decision(s.t, self.executor.held(self.last_pose, increments, self.final_stop))
        else:
            with _part(self.times, "planner"):
                ex = self.executor.execute((s.x, s.y), s.yaw, self.last_pose, increments, terminal, self._odometer,
                                           s.speed)
            with _part(self.times, "shield"):
                go = self.shield.guard(self.follower, self.vessel, s, ex.path, ex.stop, self.config.decision_interval)
            self.follower.retarget(go.path, stop_at_end=go.stop, speed=go.speed)
            self._terminal = ex.terminal and go.on_plan
            self.probe.decision(s.t, ex.record if go.record is None else {**ex.record, "shield": go.record})
        new: list[Observation] = []
        ticks = int(round(self.config.decision_interval / self.control.dt))
        for _ in range(ticks):
            prev = self.state
            self.state = s = self.vessel.step(prev, self.follower.command(prev), self.control.dt)
            self.states.append((s.x, s.y, s.yaw, s.u, s.v, s.r, s.t))
            step = math.hypot(s.x - prev.x, s.y - prev.y)
            self._travel += step
            self._odometer += step
            self._ticks += 1
            if self._terminal and self.final_stop is None and s.speed < REST_SPEED and self.follower.holding:
                self._hold_here(s)
            self._check_end(s)
            if self._ticks % TRACK_EVERY == 0 or self.done:
                self.probe.track((s.x, s.y))
            if self.done:
                break
            if self._travel >= self.config.frame_spacing:
                new.append(self._observe())
                self._travel = 0.0
        return new

    def _hold_here(self, s: VesselState) -> None:
        """The terminal stop is final: keep station where the vessel came to rest, on its heading, or on
        the channel's axis where it came to rest more than ``planning.executor.HOLD_ACROSS`` off it (the
        hull cannot push sideways, so a current across its heading would carry it off the point)."""
        self.final_stop, self.final_stop_t = np.array([s.x, s.y]), float(s.t)
        yaw = final_hold_yaw(s.yaw, self.chart.heading_at(self.final_stop))
        self.follower.retarget(hold_path(self.final_stop, yaw), stop_at_end=True)

    def _check_end(self, s: VesselState) -> None:
        world, cfg = self.scenario.world, self.config
        if self._footprint.collides(s.pose):
            self.outcome = Outcome.LEFT_WATER if not world.in_water(np.array([[s.x, s.y]]))[0] else Outcome.COLLISION
        elif s.speed < REST_SPEED and abs(s.r) < 0.1:
            self._rest_since = s.t if self._rest_since is None else self._rest_since
            if s.t - self._rest_since >= cfg.rest_time and s.t > cfg.rest_time + 2 * cfg.decision_interval:
                self.outcome = Outcome.STOPPED
        else:
            self._rest_since = None
        if self.outcome is None and s.t >= self.limit:
            self.outcome = Outcome.TIME_LIMIT

    def _observe(self) -> Observation:
        s = self.state
        pose = np.array(s.pose)
        with _part(self.times, "render"):
            frame = self.renderer.render(pose)
        rgb = jpeg_roundtrip(frame.rgb)
        detections = self.detector.detect(frame.rgb, frame.boxes, frame_index=self._frames)
        self._frames += 1
        public = public_detections(detections)
        self.probe.observation(pose, s.t, frame.boxes, self.renderer.camera.width * self.renderer.camera.height,
                               public, [d.object_id for d in detections])
        if self.config.record_images:
            self.images.append(rgb)
        self.last_pose = pose
        ahead, offset, along = self.chart.locate(pose[:2])
        return Observation(rgb, pose, public, float(s.t), ahead, offset, along)

    def record(self) -> EpisodeRecord:
        return self.probe.record(self.states.rows, self.state, self.outcome)

    def metrics(self) -> dict:
        """The episode's metrics so far (equal to ``episode_metrics(self.record())``, kept as it runs)."""
        return self.probe.running_metrics(self.states.rows, self.state, self.outcome)


def appearance_seed(spec) -> int:
    """The trial's appearance (light, water, colours) seed; a route of dataset seed 0 adds no term to the seed
    sequence ``[trial, index, 11]``, another dataset seed is appended to it."""
    other = [spec.route.seed] if spec.route.seed else []
    return int(np.random.default_rng([spec.trial, spec.route.index, 11, *other]).integers(2**31 - 1))


def detector_seed(spec) -> int:
    """The trial's detector-noise seed."""
    other = [spec.route.seed] if spec.route.seed else []
    return int(np.random.default_rng([spec.trial, spec.route.index, 13, *other]).integers(2**31))


class StateLog:
    """The 20 Hz track as it grows: ``rows`` (N, 7) of record.TRACK_COLUMNS, amortised appends."""

    def __init__(self, capacity: int = 1024):
        self._rows = np.empty((capacity, len(TRACK_COLUMNS)))
        self._n = 0

    def append(self, row: tuple) -> None:
        if self._n == len(self._rows):
            self._rows = np.concatenate([self._rows, np.empty_like(self._rows)])
        self._rows[self._n] = row
        self._n += 1

    def __len__(self) -> int:
        return self._n

    @property
    def rows(self) -> np.ndarray:
        return self._rows[:self._n]


@dataclass
class EpisodeResult:
    """``episode`` the typed record (trajectory, observations, decisions, outcome) and, if asked, the
    images; ``record`` its JSON (``episode.to_dict()``)."""

    episode: EpisodeRecord
    images: list[np.ndarray]

    @cached_property
    def record(self) -> dict:
        return self.episode.to_dict()


def run_episode(scenario: Scenario, agent: Agent, renderer: Renderer, config: ClosedLoopConfig | None = None,
                plan: PhasePlan | None = None, times: PartTimes | None = None,
                watch: EpisodeWatcher | None = None, decompose: bool = True) -> EpisodeResult:
    """One closed-loop episode of ``agent`` given the instruction and ``plan`` (default, with
    ``decompose``: the rule decomposer's reading of the instruction, :meth:`Scenario.decomposed_plan`);
    ``times`` collects the wall time of its parts (render, planner, the agent's observe and act);
    ``watch`` is told of every observation (with the agent's report on it) and decision as they happen
    (a live view). Without a plan (the instruction is unreadable) the episode ends before the start
    as a failure (:attr:`Outcome.UNREADABLE`); the agent is never run."""
    if plan is None and decompose:
        plan = scenario.decomposed_plan()[0]
    session = ClosedLoopSession(scenario, plan, renderer, config, times)
    if plan is None:
        session.reset()
        session.outcome = Outcome.UNREADABLE
        return EpisodeResult(session.record(), session.images)
    agent.reset(scenario.instruction, plan)
    new = session.reset()
    if watch is not None:
        watch.started(scenario, plan)

    def observe(observations):
        for obs in observations:
            with _part(times, "observe"):
                agent.observe(obs)
            report = agent.report()
            session.probe.attach(report)
            if watch is not None:
                watch.observed(obs, report)

    while not session.done:
        observe(new)
        with _part(times, "act"):
            action = agent.act()
        new = session.step(action, terminal=terminal_intent(agent.report()))
        if watch is not None:
            watch.decided(session.probe.decisions[-1])
    observe(new)  # the last interval's observations, so every one has the agent's report
    result = EpisodeResult(session.record(), session.images)
    if watch is not None:
        watch.ended(result.episode)
    return result


class EpisodeWatcher(Protocol):
    """What :func:`run_episode` tells a watcher, in order: ``started`` once, then ``observed`` per
    observation (with the agent's report after it) and ``decided`` per decision (the record's decision
    entry: time, anchor, W1..W6 in the world frame, the planned path), then ``ended``."""

    def started(self, scenario: Scenario, plan: PhasePlan) -> None: ...

    def observed(self, obs: Observation, report) -> None: ...

    def decided(self, decision: dict) -> None: ...

    def ended(self, record: EpisodeRecord) -> None: ...


class PartTimes:
    """Wall time (s) per part of the loop, filled by :func:`run_episode` when one is passed in (the
    benchmarks' breakdown; nothing is patched): ``seconds["render"]``, ``["planner"]``, ``["observe"]``
    (the agent's perception), ``["act"]`` (its decision)."""

    def __init__(self):
        self.seconds: dict[str, float] = defaultdict(float)

    @contextmanager
    def part(self, name: str):
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] += time.perf_counter() - start


def _part(times: PartTimes | None, name: str):
    return nullcontext() if times is None else times.part(name)
