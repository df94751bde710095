"""Fit the phase manager's bare-stop distance on a split's routes (default: Train of dataset seed 0).

Every route of the split whose instruction ends in a bare stop ("... then stop") is driven once through
the closed loop: by the expert, with an online phase manager beside it (it reports nothing, so the
drive is the expert's), or with ``--driver pgt-nav`` by the shipped policy itself (its own manager).
For each, the manager's anchor of the last stage (the passed structure's plane, ranged from its
waterline; the fork's junction, from the chart) is compared with where the reference stops, in the
chart's channel metres (a route's along-route s is the channel coordinate of its lineage). It prints,
per kind of last stage, how far after the anchor the reference stops, and for passes a least-squares
fit against the chart's lateral offset at the plane (the way back to mid-channel), then the share of
routes a few candidate constants put inside the benchmark's stop window (route.STOP_AFTER_TOLERANCE).
The constants in ``rivervln.perception.bare_stop`` (BARE_STOP_*) came from this command:

    python scripts/fit_bare_stop.py --split train --seed 0 --driver pgt-nav
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp

import numpy as np


def _measure(job: tuple[dict, str]) -> dict | None:
    from rivervln.closed_loop import ClosedLoopConfig, EpisodeSpec, Scenario, run_episode
    from rivervln.closed_loop.agent import AgentReport
    from rivervln.closed_loop.reference_agents import ExpertAgent
    from rivervln.perception.phase_manager import PhaseManager, PhaseManagerConfig
    from rivervln.utils import parallel

    spec_dict, driver = job
    renderer = parallel.worker_local("fit renderer", _renderer)
    scenario = Scenario(EpisodeSpec.from_dict(spec_dict))
    if scenario.route.terminal.kind != "stop":
        return None

    class WatchedExpert(ExpertAgent):
        def reset(self, instruction, plan):
            super().reset(instruction, plan)
            self.manager, self.last, self.anchor = PhaseManager(plan, PhaseManagerConfig.per_metre()), None, None

        def observe(self, obs):
            super().observe(obs)
            step = 0.0 if self.last is None else float(np.hypot(*(obs.pose[:2] - self.last[:2])))
            had = self.manager.stop_anchor
            self.manager.update(obs.detections, step, float(obs.pose[2]), obs.pose[:2], obs.fork_ahead,
                                obs.channel_offset, obs.channel_s)
            if had is None and self.manager.stop_anchor is not None:
                self.anchor = (self.manager.stop_anchor.channel, abs(obs.channel_offset or 0.0))
            self.last = np.asarray(obs.pose)

        def report(self):
            return AgentReport()

    class WatchedPolicy:
        def __init__(self, policy):
            self.policy, self.anchor = policy, None

        def reset(self, instruction, plan):
            self.policy.reset(instruction, plan)

        def observe(self, obs):
            had = self.policy.manager.stop_anchor
            self.policy.observe(obs)
            if had is None and self.policy.manager.stop_anchor is not None:
                self.anchor = (self.policy.manager.stop_anchor.channel, abs(obs.channel_offset or 0.0))

        def act(self):
            return self.policy.act()

        def report(self):
            return self.policy.report()

    if driver == "expert":
        agent = WatchedExpert(scenario.reference_path)
    else:
        from rivervln.evaluation.closed_loop_jobs import make_agent, resolve_checkpoints, worker_tools

        checkpoint = str(resolve_checkpoints(None, [driver])[driver])
        agent = WatchedPolicy(make_agent(driver, scenario, worker_tools(True), checkpoint))
    record = run_episode(scenario, agent, renderer, ClosedLoopConfig()).episode
    last = [p for p in scenario.plan.phases if p.phase in ("pass", "maneuver")][-1]
    return {"episode": record.episode_id, "last": last.phase,
            "after": None if agent.anchor is None else scenario.route.terminal.s - agent.anchor[0],
            "offset": None if agent.anchor is None else agent.anchor[1]}


def _renderer():
    from rivervln.sensors import Renderer

    return Renderer()


def main() -> None:
    from rivervln.closed_loop import EpisodeSpec
    from rivervln.data import plan_routes
    from rivervln.data.builder import PAPER_SCALE
    from rivervln.tasks.route import STOP_AFTER_TOLERANCE
    from rivervln.tasks.splits import TRAIN

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--split", default=TRAIN)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--driver", default="expert", help="who drives: the expert, or a shipped policy (pgt-nav)")
    ap.add_argument("--out", default=None, help="write the per-route measurements as JSON")
    args = ap.parse_args()
    specs = [(EpisodeSpec(r, 0, 0).to_dict(), args.driver) for r in plan_routes(PAPER_SCALE, args.seed)
             if r.split == args.split]
    with mp.get_context("spawn").Pool(args.workers) as pool:
        rows = [r for r in pool.imap_unordered(_measure, specs, chunksize=2) if r is not None]
    if args.out:
        with open(args.out, "w") as f:
            json.dump(rows, f, indent=1)
    print(f"{len(rows)} bare-stop routes; without an anchor: {sum(r['after'] is None for r in rows)}")
    fork = np.array([r["after"] for r in rows if r["last"] == "maneuver" and r["after"] is not None])
    if len(fork):
        print(f"after a fork ({len(fork)}): m after the junction, percentiles 5/50/95 "
              f"{np.percentile(fork, [5, 50, 95]).round(1).tolist()}")
        for a in (np.median(fork).round(1), 60.0):
            print(f"  {a} m: {np.mean(np.abs(fork - a) <= STOP_AFTER_TOLERANCE):.3f} inside the window")
    passed = [r for r in rows if r["last"] == "pass" and r["after"] is not None]
    if passed:
        d = np.array([r["after"] for r in passed])
        off = np.array([r["offset"] for r in passed])
        coef = np.linalg.lstsq(np.stack([np.ones_like(off), off], 1), d, rcond=None)[0]
        inside = np.mean(np.abs(d - coef[0] - coef[1] * off) <= STOP_AFTER_TOLERANCE)
        print(f"after a pass ({len(d)}): least squares {coef[0]:.1f} m + {coef[1]:.2f} x |offset|: {inside:.3f}"
              " inside the window")
        for b in (coef[1], 2.0, 2.2, 2.4, 2.6):
            a = float(np.median(d - b * off))
            print(f"  {a:.1f} m + {b:.2f} x |offset|: {np.mean(np.abs(d - a - b * off) <= STOP_AFTER_TOLERANCE):.3f}"
                  " inside the window")


if __name__ == "__main__":
    main()
