"""Closed-loop scenarios: a dataset route (regenerated from its spec, no dataset on disk needed), one of
its instructions, and a trial seed for what varies between trials (appearance, detector noise, and the
start heading: up to ``START_YAW`` rad off the expert's, so no trial points exactly down the channel's
centerline, where a blind agent would meet every fork's spit head-on and the planner's tie-break would
choose its branch). The start position stays the expert's: a route may start a few metres before a
pier, and a sideways offset there can leave no room to line up with the opening from rest.

Trials of a task cycle through the split's routes of that task first, then through their instructions,
so 20 trials on 6 routes use each route 3-4 times with different instructions and seeds.
"""

from __future__ import annotations

import dataclasses
from dataclasses import asdict, dataclass
from functools import cached_property

import numpy as np

from rivervln.config import from_dict
from rivervln.data import RouteSpec, plan_routes
from rivervln.data.builder import MAX_SEED, PAPER_SCALE
from rivervln.data.episode import INSTRUCTIONS_PER_ROUTE, route_instructions, sample_episode
from rivervln.data.format import SPLITS
from rivervln.errors import ConfigError
from rivervln.geometry import path_length
from rivervln.tasks import TASK_FAMILIES
from rivervln.tasks.lexicon import LEXICONS
from rivervln.tasks.plan import PhasePlan
from rivervln.tasks.splits import TEST_UNSEEN
from rivervln.world.categories import FAMILIES

START_YAW = 0.08  # rad (about 4.6 degrees), the largest heading offset of a trial's start


@dataclass(frozen=True)
class EpisodeSpec:
    route: RouteSpec
    instruction: int  # index among the route's instructions
    trial: int  # seeds the appearance, the detector's noise and the phase manager's inputs

    @property
    def episode_id(self) -> str:
        """``<split>_<nnnn>_i<k>_t<nnn>``, prefixed ``s<seed>_`` for a dataset seed other than 0."""
        prefix = f"s{self.route.seed}_" if self.route.seed else ""
        return f"{prefix}{self.route.route_id}_i{self.instruction}_t{self.trial:03d}"

    def to_dict(self) -> dict:
        return {"route": asdict(self.route), "instruction": self.instruction, "trial": self.trial}

    @classmethod
    def from_dict(cls, data: dict) -> EpisodeSpec:
        """An episode spec from its dict (``to_dict()``'s), every field checked (:class:`ConfigError`)."""
        if not isinstance(data, dict) or set(data) != {"route", "instruction", "trial"}:
            raise ConfigError(f"an episode spec is a dict of 'route', 'instruction' and 'trial'; got {data!r:.80}")
        route = from_dict(RouteSpec, data["route"], where="an episode spec's route")
        if route.split not in SPLITS or route.task not in TASK_FAMILIES or route.lexicon not in LEXICONS:
            raise ConfigError(f"an episode spec's route has split {route.split!r:.20}, task {route.task!r:.20} and "
                              f"lexicon {route.lexicon!r:.20}; they are of {list(SPLITS)}, {list(TASK_FAMILIES)} "
                              f"and {list(LEXICONS)}")
        families = route.families
        if not isinstance(families, (list, tuple)) or not families or not set(families) <= set(FAMILIES):
            raise ConfigError(f"an episode spec's route families must be a non-empty list of {list(FAMILIES)}; got "
                              f"{families!r:.60}")
        if route.turn_side not in (None, "left", "right"):
            raise ConfigError(f"an episode spec's turn_side must be null, 'left' or 'right'; got "
                              f"{route.turn_side!r:.20}")
        for name, value, high in (("seed", route.seed, MAX_SEED), ("index", route.index, 10**6),
                                  ("instruction", data["instruction"], INSTRUCTIONS_PER_ROUTE - 1),
                                  ("trial", data["trial"], 10**6)):
            if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= high:
                raise ConfigError(f"an episode spec's {name} must be a whole number in [0, {high}]; got {value!r:.40}")
        gusts = route.disturbance
        if isinstance(gusts, bool) or not isinstance(gusts, (int, float)) or not 0 <= gusts <= 10:
            raise ConfigError(f"an episode spec's disturbance must be a finite number in [0, 10]; got {gusts!r:.40}")
        return cls(dataclasses.replace(route, families=tuple(families)), data["instruction"], data["trial"])


class Scenario:
    """Everything one closed-loop episode needs from its spec: world, route, plan, the expert's run."""

    def __init__(self, spec: EpisodeSpec):
        self.spec = spec
        self.world, self.route, self.expert = sample_episode(spec.route)

    @cached_property
    def plans(self) -> list[PhasePlan]:
        return route_instructions(self.spec.route, self.world, self.route)

    @property
    def plan(self) -> PhasePlan:
        """The true plan of this episode's instruction (the oracle's, for P-Acc)."""
        return self.plans[self.spec.instruction]

    @property
    def instruction(self) -> str:
        return self.plan.instruction

    def decomposed_plan(self) -> tuple[PhasePlan | None, str]:
        """The plan the online phase manager follows: the rule decomposer's reading of the instruction,
        and where it came from. None where the instruction is unreadable: the episode then ends at once
        as a failure (no agent is ever handed the true plan)."""
        from rivervln.language import UnreadableInstruction, decompose

        try:
            return decompose(self.instruction), "rules"
        except UnreadableInstruction as e:
            return None, f"unreadable ({e})"

    @property
    def reference_path(self) -> np.ndarray:
        return self.expert.path

    @property
    def reference_length(self) -> float:
        return path_length(self.expert.path)

    @property
    def reference_duration(self) -> float:
        return float(self.expert.trajectory.t[-1])

    @property
    def start_state(self) -> np.ndarray:
        """The trial's start: the expert's first state (x, y, yaw, u, ...) turned by the trial's seeded
        heading offset (rad, counter-clockwise)."""
        s0 = np.array(self.expert.trajectory.states[0], float)
        rng = np.random.default_rng([self.spec.route.seed, self.spec.route.index, self.spec.trial, 17])
        s0[2] += rng.uniform(-1.0, 1.0) * START_YAW
        return s0


def episode_specs(split: str, tasks: list[str] | tuple[str, ...], trials: int, scale: str = PAPER_SCALE,
                  seed: int = 0) -> list[EpisodeSpec]:
    """``trials`` episodes per task on ``split``'s routes of that task (the dataset's own specs)."""
    if split not in SPLITS:
        raise ConfigError(f"unknown split {split!r:.40}; choose one of {list(SPLITS)}")
    unknown = [t for t in tasks if t not in TASK_FAMILIES]
    if unknown:
        raise ConfigError(f"unknown task(s) {unknown}; choose from {list(TASK_FAMILIES)} or 'all'")
    routes = [r for r in plan_routes(scale, seed) if r.split == split]
    out = []
    for task in tasks:
        mine = [r for r in routes if r.task == task]
        if not mine:
            raise ConfigError(f"the {scale} {split} split has no {task} routes")
        for t in range(trials):
            route = mine[t % len(mine)]
            out.append(EpisodeSpec(route, (t // len(mine)) % INSTRUCTIONS_PER_ROUTE, t))
    return out


def test_unseen_specs(trials: int = 20, scale: str = PAPER_SCALE, seed: int = 0) -> list[EpisodeSpec]:
    """The paper's Test-Unseen closed-loop row: held-out left/right bridge-opening scenarios (unseen
    world family and phrasing), split evenly between left and right."""
    half = trials // 2
    return (episode_specs(TEST_UNSEEN, ["left"], trials - half, scale, seed)
            + episode_specs(TEST_UNSEEN, ["right"], half, scale, seed))
