"""The receding-horizon loop (paper §III-D): observe, predict six increments, plan to W3, track, repeat.

Time runs at the controller's 20 Hz on the Otter dynamics (100 Hz inside). One observation per metre
of travel (render, backbone, detector, phase manager and grounding; the evaluator's oracle and stage
tracker see the same pose). Every ``decision_interval`` s the policy predicts W1..W6 from the newest
observation; the safety planner plans a free path to W3, W4..W6 stay on as look-ahead while they are
free, and the path follower tracks it until the next decision discards it. In a stop phase, or when
the predicted motion is shorter than ``stop_length``, the vessel stops at the end of the prediction
and keeps station there. The episode ends at rest (``rest_time`` s below the rest speed), on contact
with a bank or obstacle, or at the time limit (``time_limit_factor`` x the expert's duration).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from rivervln.closed_loop.agent import PolicyAgent
from rivervln.closed_loop.episodes import Scenario
from rivervln.config import from_dict
from rivervln.geometry import accumulate_increments, body_to_world_points, compose, path_length
from rivervln.planning import SafetyPlanner
from rivervln.sensors import DetectorConfig, Renderer, SimulatedDetector
from rivervln.tasks.oracle import PhaseOracle
from rivervln.tasks.progress import StageTracker
from rivervln.tasks.route import REST_SPEED, RouteGeometry
from rivervln.vessel import Catamaran, ControllerConfig, PathFollower, RiverCurrent, VesselState

STOP_PHASES = ("stop", "stop-before-target", "stop-near-target")
BOW_MARGIN = 1.5  # m a path that ends at an obstacle is shortened by (half the 2 m hull, plus 0.5 m)


@dataclass(frozen=True)
class ClosedLoopConfig:
    decision_interval: float = 2.0  # s between policy decisions (paper: 2 s)
    frame_spacing: float = 1.0  # m of travel between observations (the dataset's history spacing)
    max_speed: float = 1.5  # m/s (paper: <= 1.5 m/s)
    time_limit_factor: float = 3.0  # x the expert's duration
    rest_time: float = 4.0  # s at rest that ends the episode
    stop_length: float = 1.5  # m; a predicted six-waypoint path shorter than this is a stop
    detector_noise: float = 1.0
    record_images: bool = False  # keep each observation's RGB (for videos)

    @classmethod
    def from_dict(cls, data: dict) -> ClosedLoopConfig:
        return from_dict(cls, data, where="closed-loop config")


@dataclass
class EpisodeResult:
    """What happened: ``record`` (JSON-able trajectory, observations, decisions, outcome) and, if asked,
    the observations' images."""

    record: dict
    images: list[np.ndarray]


def run_episode(scenario: Scenario, agent: PolicyAgent, renderer: Renderer,
                config: ClosedLoopConfig | None = None) -> EpisodeResult:
    cfg = config or ClosedLoopConfig()
    wall = time.perf_counter()
    world, route, spec = scenario.world, scenario.route, scenario.spec
    renderer.load_world(world)
    renderer.randomize(int(np.random.default_rng([spec.trial, spec.route.index, 11]).integers(2**31 - 1)))
    detector = SimulatedDetector(DetectorConfig(noise=cfg.detector_noise),
                                 seed=int(np.random.default_rng([spec.trial, spec.route.index, 13]).integers(2**31)))
    planner = SafetyPlanner(world)
    vessel = Catamaran(current=RiverCurrent(world, max_speed=scenario.expert.current_speed))
    control = ControllerConfig(max_speed=cfg.max_speed)
    oracle = PhaseOracle(world, route, scenario.plan)
    tracker = StageTracker(world, route)
    geo = RouteGeometry(world, route)
    s0 = scenario.start_state
    state = VesselState.from_pose(s0[:3], u=float(s0[3]))
    follower = PathFollower(vessel, [state.pose[:2], compose(state.pose, (1.0, 0.0, 0.0))[:2]], control,
                            stop_at_end=True)
    area = renderer.camera.width * renderer.camera.height
    dt = control.dt
    limit = cfg.time_limit_factor * scenario.reference_duration
    states, observations, decisions, images = [], [], [], []
    travel_since = math.inf
    next_decision, rest_since = 0.0, None
    outcome = None
    while outcome is None:
        if travel_since >= cfg.frame_spacing:
            obs = _observe(state, renderer, detector, agent, oracle, tracker, area, len(observations))
            observations.append(obs[0])
            if cfg.record_images:
                images.append(obs[1])
            travel_since = 0.0
        if state.t >= next_decision - 1e-9:
            decisions.append(_decide(state, agent, planner, follower, cfg))
            next_decision += cfg.decision_interval
        prev = state
        state = vessel.step(state, follower.command(state), dt)
        states.append(_row(state))
        travel_since += math.hypot(state.x - prev.x, state.y - prev.y)
        tracker.update((state.x, state.y))
        if world.footprint_collides(np.array([state.pose]))[0]:
            outcome = "left the water" if not world.in_water(np.array([[state.x, state.y]]))[0] else "collision"
        elif state.speed < REST_SPEED and abs(state.r) < 0.1:
            rest_since = state.t if rest_since is None else rest_since
            if state.t - rest_since >= cfg.rest_time and state.t > cfg.rest_time + 2 * cfg.decision_interval:
                outcome = "stopped"
        else:
            rest_since = None
        if outcome is None and state.t >= limit:
            outcome = "time limit"
    final = state
    traj = np.array(states)
    record = {
        "episode_id": spec.episode_id, "spec": spec.to_dict(), "task": route.task, "instruction": scenario.instruction,
        "plan": agent.manager.plan.to_dict(), "true_plan": scenario.plan.to_dict(),
        "world_seed": world.seed, "family": world.family,
        "outcome": {"reason": outcome,
                    "terminal_satisfied": bool(geo.terminal_satisfied(final.x, final.y, final.speed)),
                    "stages": [{"kind": st.kind, "status": st.status, "detail": st.detail} for st in tracker.stages],
                    "final_phase": agent.phase,
                    "plan_complete": agent.phase_index == len(agent.manager.plan.phases) - 1},
        "reference_path": np.round(scenario.reference_path, 3).tolist(),
        "reference_length": scenario.reference_length, "executed_length": path_length(traj[:, :2]),
        "duration_s": float(final.t), "wall_s": time.perf_counter() - wall,
        "trajectory": np.round(traj[::2], 4).tolist(),  # 10 Hz: x, y, yaw, u, v, r, t
        "observations": observations, "decisions": decisions,
    }
    return EpisodeResult(record, images)


def _observe(state: VesselState, renderer: Renderer, detector: SimulatedDetector, agent: PolicyAgent,
             oracle: PhaseOracle, tracker: StageTracker, area: int, k: int) -> tuple[dict, np.ndarray]:
    pose = np.array(state.pose)
    frame = renderer.render(pose)
    detections = detector.detect(frame.rgb, frame.boxes, frame_index=k)
    agent.observe(frame.rgb, pose, detections)
    true_index = oracle.update(pose[:2], frame.boxes, area)
    true_target = oracle.target_id
    g = agent.grounding
    return {"t": round(state.t, 3), "pose": np.round(pose, 4).tolist(), "phase": agent.phase,
            "phase_index": agent.phase_index, "true_phase": oracle.phase, "true_phase_index": true_index,
            "grounded": g.detection.object_id if g.visible and g.detection is not None else None,
            "grounded_box": [round(v, 4) for v in g.box] if g.visible else None,
            "grounded_label": g.detection.category if g.visible and g.detection is not None else None,
            "true_target": true_target, "detections": len(detections)}, frame.rgb


def _decide(state: VesselState, agent: PolicyAgent, planner: SafetyPlanner, follower: PathFollower,
            cfg: ClosedLoopConfig) -> dict:
    increments = agent.decide()
    anchor = agent.anchor
    waypoints = accumulate_increments(increments[None], np)[0]  # (6, 3) in the anchor's frame
    world_wp = body_to_world_points(anchor, waypoints[:, :2])
    here = np.array([state.x, state.y])
    stop = agent.phase in STOP_PHASES or path_length(np.vstack([[0.0, 0.0], waypoints[:, :2]])) < cfg.stop_length
    plan = planner.plan(here, world_wp)
    path = plan.points
    if not plan.found:
        path = np.vstack([here, here + 0.05 * np.array([math.cos(state.yaw), math.sin(state.yaw)])])
        follower.retarget(path, stop_at_end=True)
    else:
        blocked = plan.goal_moved
        for p in ([] if blocked else world_wp[3:]):
            if not planner.segment_free(path[-1], p):
                blocked = True
                break
            path = np.vstack([path, p])
        if blocked:  # the prediction runs into an obstacle: stop short of it, the bow included
            path = trim_end(path, BOW_MARGIN)
            stop = True
        if path_length(path) < 0.05:
            path = np.vstack([here, here + 0.05 * np.array([math.cos(state.yaw), math.sin(state.yaw)])])
        follower.retarget(path, stop_at_end=stop)
    return {"t": round(state.t, 3), "anchor": np.round(anchor, 4).tolist(),
            "waypoints": np.round(world_wp, 3).tolist(), "path": np.round(path, 3).tolist(),
            "stop": bool(stop), "goal_moved": bool(plan.goal_moved), "found": bool(plan.found)}


def trim_end(path: np.ndarray, metres: float) -> np.ndarray:
    """``path`` (N, 2) without its last ``metres`` of length (at least its first point and a stub)."""
    seg = np.hypot(*np.diff(path, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    keep = s[-1] - metres
    if keep <= 0.05:
        return path[:1].repeat(2, 0) + np.array([[0.0, 0.0], [1e-3, 0.0]])
    k = int(np.searchsorted(s, keep))
    t = (keep - s[k - 1]) / max(seg[k - 1], 1e-9)
    return np.vstack([path[:k], path[k - 1] + t * (path[k] - path[k - 1])])


def _row(s: VesselState) -> tuple:
    return (s.x, s.y, s.yaw, s.u, s.v, s.r, s.t)
