"""The receding-horizon loop (paper §III-D): observe, predict six increments, plan to W3, track, repeat.

A :class:`ClosedLoopSession` is one episode's world side. Time runs at the controller's 20 Hz on the
Otter dynamics (100 Hz inside). It takes one observation per metre of travel (render, simulated
detector, phase manager and grounding; the evaluator's oracle and stage tracker see the same pose).
:meth:`ClosedLoopSession.step` takes one decision, six body-frame increments from the newest
observation's pose: the safety planner plans a free path to W3, W4..W6 stay on as look-ahead while
they are free, and the path follower tracks it for ``decision_interval`` s, after which the rest is
discarded. In a stop phase, when the predicted motion is shorter than ``stop_length``, or when the
prediction runs into an obstacle, the vessel slows into the end of the free part and keeps station.
The episode ends at rest (``rest_time`` s below the rest speed), on contact with a bank or obstacle,
or at the time limit (``time_limit_factor`` x the expert's duration).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from rivervln.closed_loop.agent import PolicyAgent
from rivervln.closed_loop.episodes import Scenario
from rivervln.closed_loop.metrics import CONTACT
from rivervln.config import from_dict
from rivervln.data.format import jpeg_roundtrip
from rivervln.geometry import accumulate_increments, body_to_world_points, compose, path_length
from rivervln.navigation.phase_manager import PhaseManager, PhaseManagerConfig
from rivervln.planning import SafetyPlanner
from rivervln.sensors import DetectorConfig, Renderer, SimulatedDetector
from rivervln.tasks.oracle import PhaseOracle
from rivervln.tasks.plan import PhasePlan
from rivervln.tasks.progress import StageTracker
from rivervln.tasks.route import REST_SPEED, RouteGeometry
from rivervln.vessel import Catamaran, ControllerConfig, PathFollower, RiverCurrent, VesselState

STOP_PHASES = ("stop", "stop-before-target", "stop-near-target")
STOP_DECEL = 0.5  # m/s^2 planned deceleration into a stop (the Otter stops from 2 m/s within 1 m)
TRACK_EVERY = 4  # control ticks between stage-tracker updates (0.3 m at 1.5 m/s; crossings are interpolated)


@dataclass(frozen=True)
class ClosedLoopConfig:
    decision_interval: float = 2.0  # s between policy decisions (paper: 2 s)
    frame_spacing: float = 1.0  # m of travel between observations (the dataset's history spacing)
    max_speed: float = 1.5  # m/s (paper: <= 1.5 m/s)
    time_limit_factor: float = 3.0  # x the expert's duration
    rest_time: float = 6.0  # s at rest that ends the episode
    stop_length: float = 1.5  # m; a predicted six-waypoint path shorter than this is a stop ...
    stop_after: float = 10.0  # m ... once the vessel has travelled this far (it starts at rest, like the data)
    detector_noise: float = 1.0
    record_images: bool = False  # keep each observation's RGB (for videos)

    @classmethod
    def from_dict(cls, data: dict) -> ClosedLoopConfig:
        return from_dict(cls, data, where="closed-loop config")


@dataclass
class Observation:
    rgb: np.ndarray
    pose: np.ndarray  # world (x, y, yaw)
    info: dict  # what goes into the record


class ClosedLoopSession:
    """One episode: ``reset()`` gives the first observation, each ``step(increments)`` the new ones."""

    def __init__(self, scenario: Scenario, plan: PhasePlan, renderer: Renderer,
                 config: ClosedLoopConfig | None = None, manager: PhaseManagerConfig | None = None):
        self.scenario, self.plan, self.renderer = scenario, plan, renderer
        self.config = config or ClosedLoopConfig()
        self.manager_config = manager or PhaseManagerConfig.per_metre()
        world = scenario.world
        self.planner = SafetyPlanner(world)
        self.geo = RouteGeometry(world, scenario.route)
        self.control = ControllerConfig(max_speed=self.config.max_speed, decel=STOP_DECEL)
        self.limit = self.config.time_limit_factor * scenario.reference_duration

    def reset(self) -> list[Observation]:
        cfg, sc = self.config, self.scenario
        spec, world = sc.spec, sc.world
        self.wall = time.perf_counter()
        self.renderer.load_world(world)
        self.renderer.randomize(int(np.random.default_rng([spec.trial, spec.route.index, 11]).integers(2**31 - 1)))
        self.detector = SimulatedDetector(DetectorConfig(noise=cfg.detector_noise),
                                          seed=int(np.random.default_rng([spec.trial, spec.route.index, 13])
                                                   .integers(2**31)))
        self.manager = PhaseManager(self.plan, self.manager_config)
        self.vessel = Catamaran(current=RiverCurrent(world, max_speed=sc.expert.current_speed))
        self.oracle = PhaseOracle(world, sc.route, sc.plan)
        self.tracker = StageTracker(world, sc.route)
        s0 = sc.start_state
        self.state = VesselState.from_pose(s0[:3], u=float(s0[3]))
        ahead = compose(self.state.pose, (1.0, 0.0, 0.0))[:2]
        self.follower = PathFollower(self.vessel, [self.state.pose[:2], ahead], self.control, stop_at_end=True)
        self.states, self.observations, self.decisions = [], [], []
        self.images: list[np.ndarray] = []
        self.outcome: str | None = None
        self._rest_since: float | None = None
        self._travel = 0.0  # m since the last observation
        self._ticks = 0
        self._odometer = 0.0  # m travelled in the episode
        self.last_pose = np.array(self.state.pose)
        return [self._observe()]

    @property
    def done(self) -> bool:
        return self.outcome is not None

    @property
    def phase(self) -> str:
        return self.manager.phase

    @property
    def grounding(self):
        return self.manager.grounding

    def step(self, increments: np.ndarray) -> list[Observation]:
        """One decision: ``increments`` (K >= 3, 3) body-frame from :attr:`last_pose`; runs one
        decision interval (or until the episode ends) and returns the observations taken meanwhile."""
        if self.done:
            raise RuntimeError("the episode is over; reset() first")
        self.decisions.append(self._plan(np.asarray(increments, float)))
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
            self._check_end(s)
            if self._ticks % TRACK_EVERY == 0 or self.done:
                self.tracker.update((s.x, s.y))
            if self.done:
                break
            if self._travel >= self.config.frame_spacing:
                new.append(self._observe())
                self._travel = 0.0
        return new

    def _check_end(self, s: VesselState) -> None:
        world, cfg = self.scenario.world, self.config
        if world.footprint_collides(np.array([s.pose]))[0]:
            self.outcome = CONTACT[1] if not world.in_water(np.array([[s.x, s.y]]))[0] else CONTACT[0]
        elif s.speed < REST_SPEED and abs(s.r) < 0.1:
            self._rest_since = s.t if self._rest_since is None else self._rest_since
            if s.t - self._rest_since >= cfg.rest_time and s.t > cfg.rest_time + 2 * cfg.decision_interval:
                self.outcome = "stopped"
        else:
            self._rest_since = None
        if self.outcome is None and s.t >= self.limit:
            self.outcome = "time limit"

    def _observe(self) -> Observation:
        s = self.state
        pose = np.array(s.pose)
        k = len(self.observations)
        frame = self.renderer.render(pose)
        rgb = jpeg_roundtrip(frame.rgb)
        detections = self.detector.detect(frame.rgb, frame.boxes, frame_index=k)
        step = float(np.hypot(*(pose[:2] - self.last_pose[:2]))) if k else 0.0
        self.manager.update(detections, step, float(pose[2]))
        area = self.renderer.camera.width * self.renderer.camera.height
        true_index = self.oracle.update(pose[:2], frame.boxes, area)
        g = self.manager.grounding
        det = g.detection if g.visible else None
        info = {"t": round(s.t, 3), "pose": np.round(pose, 4).tolist(), "phase": self.manager.phase,
                "phase_index": self.manager.index, "true_phase": self.oracle.phase, "true_phase_index": true_index,
                "grounded": det.object_id if det is not None else None,
                "grounded_box": [round(v, 4) for v in g.box] if g.visible else None,
                "grounded_label": det.category if det is not None else None,
                "true_target": self.oracle.target_id, "detections": len(detections)}
        self.observations.append(info)
        if self.config.record_images:
            self.images.append(rgb)
        self.last_pose = pose
        return Observation(rgb, pose, info)

    def _plan(self, increments: np.ndarray) -> dict:
        s, planner, follower = self.state, self.planner, self.follower
        waypoints = accumulate_increments(increments[None], np)[0]  # (K, 3) in the anchor's frame
        world_wp = body_to_world_points(self.last_pose, waypoints[:, :2])
        here = np.array([s.x, s.y])
        stub = np.vstack([here, here + 0.05 * np.array([math.cos(s.yaw), math.sin(s.yaw)])])
        short = path_length(np.vstack([[0.0, 0.0], waypoints[:, :2]])) < self.config.stop_length
        stop = self.phase in STOP_PHASES or (short and self._odometer >= self.config.stop_after)
        plan = planner.plan(here, world_wp)
        path = plan.points
        if not plan.found:
            path, stop = stub, True
        else:
            blocked = plan.goal_moved
            for p in ([] if blocked else world_wp[3:]):
                if not planner.segment_free(path[-1], p):
                    blocked = True
                    break
                path = np.vstack([path, p])
            stop = stop or blocked  # the prediction runs into an obstacle: slow into its free part
            if stop:  # ... and only where the bow keeps clear
                path = planner.stop_short(path)
            if path_length(path) < 0.05:
                path = stub
        follower.retarget(path, stop_at_end=stop)
        return {"t": round(s.t, 3), "anchor": np.round(self.last_pose, 4).tolist(),
                "waypoints": np.round(world_wp, 3).tolist(), "path": np.round(path, 3).tolist(),
                "stop": bool(stop), "goal_moved": bool(plan.goal_moved), "found": bool(plan.found)}

    def record(self) -> dict:
        sc, final = self.scenario, self.state
        traj = np.array(self.states) if self.states else np.array([(final.x, final.y, final.yaw, 0, 0, 0, 0.0)])
        return {
            "episode_id": sc.spec.episode_id, "spec": sc.spec.to_dict(), "task": sc.route.task,
            "instruction": sc.instruction, "plan": self.plan.to_dict(), "true_plan": sc.plan.to_dict(),
            "world_seed": sc.world.seed, "family": sc.world.family,
            "outcome": {"reason": self.outcome,
                        "terminal_satisfied": bool(self.geo.terminal_satisfied(final.x, final.y, final.speed)),
                        "stages": [{"kind": st.kind, "status": st.status, "detail": st.detail}
                                   for st in self.tracker.stages],
                        "final_phase": self.manager.phase,
                        "plan_complete": self.manager.index == len(self.plan.phases) - 1},
            "reference_path": np.round(sc.reference_path, 3).tolist(), "reference_length": sc.reference_length,
            "executed_length": path_length(traj[:, :2]), "duration_s": float(final.t),
            "wall_s": time.perf_counter() - self.wall,
            "trajectory": np.round(traj[::2], 4).tolist(),  # 10 Hz: x, y, yaw, u, v, r, t
            "observations": self.observations, "decisions": self.decisions,
        }


@dataclass
class EpisodeResult:
    """``record`` (JSON-able trajectory, observations, decisions, outcome) and, if asked, the images."""

    record: dict
    images: list[np.ndarray]


def run_episode(scenario: Scenario, agent: PolicyAgent, plan: PhasePlan, renderer: Renderer,
                config: ClosedLoopConfig | None = None) -> EpisodeResult:
    """One closed-loop episode of ``agent`` following ``plan`` (the decomposed instruction)."""
    session = ClosedLoopSession(scenario, plan, renderer, config)
    new = session.reset()
    while not session.done:
        for obs in new:
            agent.observe(obs.rgb, obs.pose)
        new = session.step(agent.decide(session.phase, session.grounding))
    return EpisodeResult(session.record(), session.images)
