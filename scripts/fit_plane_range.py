"""Measure the bridge plane's waterline ranging on a split's routes (default: Train of dataset seed 0).

Every route of the split whose instruction ends in a stop before a bridge is driven once through the
closed loop by the expert, with an online phase manager beside it (it reports nothing, so the drive is
the expert's). At each observation where the manager ranges the bridge's plane from its openings'
waterlines (:mod:`rivervln.perception.plane_range`) while the true plane lies 6-20 m ahead (where the
stop's goal is set), the plane's error along the route is recorded. It prints the error's percentiles
and, for candidate half-deck constants, the share of those estimates that would put the goal (the
zone's middle short of the plane) inside the benchmark's stop-before zone. The constant
``rivervln.perception.plane_range.HALF_DECK`` was fitted with this command (seeds 0, 1 and 2):

    python scripts/fit_plane_range.py --split train --seed 0
"""

from __future__ import annotations

import argparse
import multiprocessing as mp

import numpy as np


def _measure(spec_dict: dict) -> list[float] | None:
    from rivervln.closed_loop import ClosedLoopConfig, EpisodeSpec, Scenario, run_episode
    from rivervln.closed_loop.agent import AgentReport
    from rivervln.closed_loop.reference_agents import ExpertAgent
    from rivervln.perception.phase_manager import PhaseManager, PhaseManagerConfig
    from rivervln.tasks.plan import Phase
    from rivervln.tasks.route import RouteGeometry
    from rivervln.utils import parallel

    scenario = Scenario(EpisodeSpec.from_dict(spec_dict))
    t = scenario.route.terminal
    if t.kind != Phase.STOP_BEFORE or scenario.world.object(t.target_id).category != "bridge":
        return None
    geometry = RouteGeometry(scenario.world, scenario.route)
    errors: list[float] = []

    class WatchedExpert(ExpertAgent):
        def reset(self, instruction, plan):
            super().reset(instruction, plan)
            self.manager, self.last = PhaseManager(plan, PhaseManagerConfig.per_metre()), None

        def observe(self, obs):
            super().observe(obs)
            step = 0.0 if self.last is None else float(np.hypot(*(obs.pose[:2] - self.last[:2])))
            self.manager.update(obs.detections, step, float(obs.pose[2]), obs.pose[:2], obs.fork_ahead,
                                obs.channel_offset, obs.channel_s)
            self.last = np.asarray(obs.pose)
            fix = self.manager.plane.fix(obs.pose) if self.manager._ranges_plane() else None
            if fix is not None and 6.0 <= t.plane_s - geometry.along(obs.pose[:2]) <= 20.0:
                errors.append(float(geometry.along(fix.world) - t.plane_s))

        def report(self):
            return AgentReport()

    renderer = parallel.worker_local("fit renderer", _renderer)
    run_episode(scenario, WatchedExpert(scenario.reference_path), renderer, ClosedLoopConfig())
    return errors


def _renderer():
    from rivervln.sensors import Renderer

    return Renderer()


def main() -> None:
    from rivervln.closed_loop import EpisodeSpec
    from rivervln.data import plan_routes
    from rivervln.data.builder import PAPER_SCALE
    from rivervln.perception.plane_range import HALF_DECK
    from rivervln.planning.terminal import STOP_BEFORE_MARGIN
    from rivervln.tasks.route import STOP_BEFORE_RANGE
    from rivervln.tasks.splits import TRAIN

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--split", default=TRAIN)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    specs = [EpisodeSpec(r, 0, 0).to_dict() for r in plan_routes(PAPER_SCALE, args.seed) if r.split == args.split]
    with mp.get_context("spawn").Pool(args.workers) as pool:
        runs = [r for r in pool.imap_unordered(_measure, specs, chunksize=2) if r is not None]
    errors = np.array([e for r in runs for e in r])
    print(f"{len(runs)} stop-before-bridge routes, {len(errors)} plane estimates 6-20 m before the plane")
    if not len(errors):
        return
    print(f"plane error along the route (m, + beyond), percentiles 5/25/50/75/95: "
          f"{np.percentile(errors, [5, 25, 50, 75, 95]).round(2).tolist()}")
    half = (STOP_BEFORE_RANGE[1] - STOP_BEFORE_RANGE[0]) / 2
    for deck in sorted({HALF_DECK, 1.5, 2.0, 3.0, 3.5, 4.0}):
        shifted = errors - (HALF_DECK - deck)  # the estimates as they would be with ``deck``
        inside = np.mean(np.abs(shifted) <= half)
        print(f"  half deck {deck:.1f} m: goal {STOP_BEFORE_MARGIN:.1f} m short of the estimate inside the zone "
              f"for {inside:.3f}")


if __name__ == "__main__":
    main()
