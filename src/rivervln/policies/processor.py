"""The policies' processors (LeRobot-style): normalisation statistics of per-metre SE(2) increments,
and the step from an agent's perception to a decision's inputs.

Motion increments going in and the six predicted increments coming out are body-frame (dx m, dy m,
dyaw rad) per observation (one per metre of travel). :class:`IncrementStats` are computed from the
training split's frames when training starts (or taken from the ``--init`` checkpoint) and saved with
the checkpoint (``config.json``, ``"processor"``), never taken from constants; :class:`IncrementScaler`
applies them inside a model.
Inputs and outputs have statistics of their own: the recorded motion (what the vessel did, std of dy
about 0.03 m) and the targets (the expert's corrections, std of dy about 0.13 m) differ by a factor
of four, and an output scaled by the inputs' spread shrinks every correction towards straight ahead.
A checkpoint without target statistics scales its outputs by the inputs'.

:class:`PolicyProcessor` turns an :class:`~rivervln.perception.onboard.OnboardPerception` into one
decision's :class:`~rivervln.policies.inputs.PolicyInputs` through
:func:`~rivervln.policies.inputs.policy_sample`, the builder training uses; each family's
``processor_*.py`` says which phase and G_t its model is given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from rivervln.config import quoted, quoted_keys
from rivervln.errors import CallOrderError, ConfigError
from rivervln.policies.configuration import PolicyConfig
from rivervln.policies.inputs import PolicyInputs, batch_of_one, policy_sample
from rivervln.tasks.plan import PHASES
from rivervln.vessel.control import EXPERT_SPEED

SPEED_SCALE = EXPERT_SPEED  # m/s, a motion observation's speed is divided by this (the expert's cruise speed)
MIN_STD = 1e-3  # floor of a component's std (a split with no turning would otherwise divide by zero)


def _three_finite(values) -> bool:
    """Three real numbers (no flag, no text), each finite as a float (an integer of 400 digits is not)."""
    try:
        return len(values) == 3 and all(isinstance(v, (int, float, np.floating, np.integer))
                                        and not isinstance(v, (bool, np.bool_)) and math.isfinite(v) for v in values)
    except (TypeError, OverflowError):
        return False


def _mean_std(x, what: str) -> tuple[tuple, tuple]:
    x = np.asarray(x, float).reshape(-1, 3)
    if len(x) < 2:
        raise ConfigError(f"{what} statistics need at least two increments")
    return tuple(float(v) for v in x.mean(0)), tuple(float(max(v, MIN_STD)) for v in x.std(0))


@dataclass(frozen=True)
class IncrementStats:
    """``mean``/``std`` of the motion increments (inputs); ``target_mean``/``target_std`` of the
    targets (outputs; None: the inputs')."""

    mean: tuple[float, float, float]
    std: tuple[float, float, float]
    target_mean: tuple[float, float, float] | None = None
    target_std: tuple[float, float, float] | None = None

    def __post_init__(self):
        if (self.target_mean is None) != (self.target_std is None):
            raise ConfigError("give both target_mean and target_std, or neither")
        for name, mean, std in (("increment", self.mean, self.std), ("target", self.out_mean, self.out_std)):
            if not (_three_finite(mean) and _three_finite(std)) or min(std) <= 0:
                raise ConfigError(f"increment statistics need three finite means and three stds > 0; got {name} mean "
                                  f"{quoted(mean)}, std {quoted(std)}")

    @property
    def out_mean(self) -> tuple:
        return self.mean if self.target_mean is None else self.target_mean

    @property
    def out_std(self) -> tuple:
        return self.std if self.target_std is None else self.target_std

    @classmethod
    def from_increments(cls, increments, targets=None) -> IncrementStats:
        """From (N, 3) per-metre increments (a split's frames, the routes' first frames left out) and,
        if given, the (…, 3) targets the model is trained to predict."""
        mean, std = _mean_std(increments, "increment")
        if targets is None:
            return cls(mean, std)
        return cls(mean, std, *_mean_std(targets, "target"))

    @classmethod
    def nominal(cls) -> IncrementStats:
        """For a model that has seen no data (tests, benchmarks): 1 m forward, unit spread."""
        return cls((1.0, 0.0, 0.0), (1.0, 1.0, 1.0))

    def to_dict(self) -> dict:
        out = {"increment_mean": list(self.mean), "increment_std": list(self.std)}
        if self.target_mean is not None:
            out |= {"target_mean": list(self.target_mean), "target_std": list(self.target_std)}
        return out

    @classmethod
    def from_dict(cls, data: dict) -> IncrementStats:
        known = ("increment_mean", "increment_std", "target_mean", "target_std")
        unknown = sorted(set(data) - set(known))
        if unknown:
            raise ConfigError(f"processor: unknown key(s) {quoted_keys(unknown)}; known keys are {', '.join(known)}")
        hint = ("expected increment_mean and increment_std (and optionally target_mean and target_std), three "
                "numbers each")
        if data.get("increment_mean") is None or data.get("increment_std") is None:
            raise ConfigError(f"processor statistics are malformed (they lack increment_mean or increment_std); {hint}")
        vals = []
        for k in known:
            value = data.get(k)
            if value is not None and not (isinstance(value, (list, tuple)) and _three_finite(value)):
                raise ConfigError(f"processor statistics are malformed ({k} is {quoted(value)}, not three finite "
                                  f"numbers); {hint}")
            vals.append(None if value is None else tuple(float(v) for v in value))
        return cls(*vals)


class IncrementScaler(nn.Module):
    """The processor step inside each model: per-metre increments in physical units <-> unit scale."""

    def __init__(self, stats: IncrementStats):
        super().__init__()
        self.stats = stats
        self.register_buffer("mean", torch.tensor(stats.mean, dtype=torch.float32), persistent=False)
        self.register_buffer("std", torch.tensor(stats.std, dtype=torch.float32), persistent=False)
        self.register_buffer("out_mean", torch.tensor(stats.out_mean, dtype=torch.float32), persistent=False)
        self.register_buffer("out_std", torch.tensor(stats.out_std, dtype=torch.float32), persistent=False)

    def normalise(self, increments: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
        """Increments (..., 3), or motion observations (..., 4) whose last column is a speed (m/s)."""
        z = ((increments[..., :3] - self.mean) / self.std).clamp(-8.0, 8.0)
        if increments.shape[-1] > 3:
            z = torch.cat([z, increments[..., 3:] / SPEED_SCALE], -1)
        return z if mask is None else z * mask[..., None]

    def denormalise(self, z: torch.Tensor) -> torch.Tensor:
        """A model's unit-scale output (..., 3) in increments (m, m, rad), by the targets' statistics."""
        return z * self.out_std + self.out_mean


class PolicyProcessor:
    """A perception's latest H features, motion increments and intervals, its instruction embedding,
    and the family's phase (name, metres since it began) and G_t (:meth:`phase`, :meth:`grounding`)
    -> a batch of one :class:`PolicyInputs`."""

    def __init__(self, cfg: PolicyConfig):
        self.cfg = cfg

    def phase(self, perception) -> tuple[str, float]:
        raise NotImplementedError

    def grounding(self, perception) -> np.ndarray:
        raise NotImplementedError

    def __call__(self, perception) -> PolicyInputs:
        if not perception.features:
            raise CallOrderError("act() before the first observe(): observe the first frame, then decide")
        phase, age = self.phase(perception)
        return batch_of_one(policy_sample(np.stack(perception.features), np.stack(perception.motion), perception.text,
                                          phase, self.grounding(perception), self.cfg.history,
                                          np.array(perception.dt), age))


class ContextProcessor(PolicyProcessor):
    """The baselines' inputs: the context (features, motion) and the goal (the instruction) only. They
    get neither the phase nor G_t (paper §IV-B): the first phase and a zero G_t fill those inputs,
    which their models never read."""

    def phase(self, perception) -> tuple[str, float]:
        return PHASES[0], 0.0

    def grounding(self, perception) -> np.ndarray:
        return np.zeros(self.cfg.grounding_dim, np.float32)
