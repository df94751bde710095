"""Behaviour digests: refactors must not change what a seed produces.

A digest of the tiny build (its worlds, routes, instructions with their phase plans, expert
trajectories) and of two closed-loop expert episodes (trajectory, outcome, metrics), stored below.
Numbers are rounded (worlds and trajectories to 1 mm, metrics to 1e-6) so that a last-bit difference
of a vector math library on another CPU does not count; the parts that depend on rendered pixels
(labels, boxes, images) are covered by the byte-identical resume test instead. If a change is meant
to change behaviour, say so in its commit and replace the digest with the one the failure prints.
"""

import hashlib
import json

from rivervln.closed_loop import EpisodeSpec, ExpertAgent, Scenario, run_episode
from rivervln.closed_loop.metrics import episode_metrics
from rivervln.data import RiverVLNDataset, RouteSpec
from rivervln.language import decompose
from rivervln.sensors import Renderer

TINY_BUILD = "1f9b4d9d2020ac26"  # 2026-12-17, after the dataset checksums
EXPERT_EPISODES = "d3cfea19b24bdf29"  # 2026-12-20: the terminal stop is final (issue 30), obstacles inflated exactly
EPISODES = [EpisodeSpec(RouteSpec(0, "val", 2, "left", ("urban", "rural"), "train"), 0, 0),
            EpisodeSpec(RouteSpec(0, "val", 5, "r-turn", ("urban", "rural"), "train"), 1, 1)]


def _rounded(value, places):
    if isinstance(value, float):
        return round(value, places)
    if isinstance(value, dict):
        return {k: _rounded(v, places) for k, v in sorted(value.items())}
    if isinstance(value, (list, tuple)):
        return [_rounded(v, places) for v in value]
    return value


def _digest(value) -> str:
    return hashlib.sha256(json.dumps(value, sort_keys=True).encode()).hexdigest()[:16]


def tiny_build_digest(root) -> str:
    ds = RiverVLNDataset(root)
    parts = []
    for ep in ds.episodes():
        meta = ep.meta
        parts.append({"route_id": ep.route_id, "spec": meta["spec"], "route": _rounded(meta["route"], 3),
                      "instructions": meta["instructions"], "expert": _rounded(meta["expert"], 3),
                      "world": _rounded(ep.world.to_dict(), 3)})
    return _digest(parts)


def expert_episodes_digest() -> str:
    parts = []
    with Renderer() as renderer:
        for spec in EPISODES:
            sc = Scenario(spec)
            rec = run_episode(sc, ExpertAgent(sc.reference_path), renderer, plan=decompose(sc.instruction)).record
            m = episode_metrics(rec)
            parts.append({"trajectory": _rounded(rec["trajectory"], 3), "reason": rec["outcome"]["reason"],
                          "stages": [s["status"] for s in rec["outcome"]["stages"]],
                          "metrics": _rounded({k: m[k] for k in ("success", "scr", "plr", "ndtw", "spl")}, 6)})
    return _digest(parts)


def test_the_tiny_build_is_what_it_was(tiny):
    got = tiny_build_digest(tiny)
    assert got == TINY_BUILD, f"the tiny build changed: digest {got} (was {TINY_BUILD})"


def test_two_expert_episodes_are_what_they_were():
    got = expert_episodes_digest()
    assert got == EXPERT_EPISODES, f"the expert's closed-loop episodes changed: digest {got} (was {EXPERT_EPISODES})"
