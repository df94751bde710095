"""The policies' processor (LeRobot-style): normalisation statistics of per-metre SE(2) increments.

Motion increments going in and the six predicted increments coming out are body-frame (dx m, dy m,
dyaw rad) per observation (one per metre of travel). :class:`IncrementStats` are computed from the
training split's frames when training starts and saved with the checkpoint (``config.json``,
``"processor"``), never taken from constants; :class:`IncrementScaler` applies them inside a model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from rivervln.errors import ConfigError

SPEED_SCALE = 2.0  # m/s, a motion observation's speed is divided by this (the expert's cruise speed)
MIN_STD = 1e-3  # floor of a component's std (a split with no turning would otherwise divide by zero)


@dataclass(frozen=True)
class IncrementStats:
    mean: tuple[float, float, float]
    std: tuple[float, float, float]

    def __post_init__(self):
        if len(self.mean) != 3 or len(self.std) != 3 or not all(np.isfinite(self.mean + self.std)) \
                or min(self.std) <= 0:
            raise ConfigError(f"increment statistics need three finite means and three stds > 0; got {self}")

    @classmethod
    def from_increments(cls, increments) -> IncrementStats:
        """From (N, 3) per-metre increments (a split's frames, the routes' first frames left out)."""
        x = np.asarray(increments, float).reshape(-1, 3)
        if len(x) < 2:
            raise ConfigError("increment statistics need at least two increments")
        return cls(tuple(float(v) for v in x.mean(0)), tuple(float(max(v, MIN_STD)) for v in x.std(0)))

    @classmethod
    def nominal(cls) -> IncrementStats:
        """For a model that has seen no data (tests, benchmarks): 1 m forward, unit spread."""
        return cls((1.0, 0.0, 0.0), (1.0, 1.0, 1.0))

    def to_dict(self) -> dict:
        return {"increment_mean": list(self.mean), "increment_std": list(self.std)}

    @classmethod
    def from_dict(cls, data: dict) -> IncrementStats:
        unknown = sorted(set(data) - {"increment_mean", "increment_std"})
        if unknown:
            raise ConfigError(f"processor: unknown key(s) {unknown}; known keys are increment_mean, increment_std")
        try:
            return cls(tuple(float(v) for v in data["increment_mean"]), tuple(float(v) for v in data["increment_std"]))
        except (KeyError, TypeError, ValueError) as e:
            raise ConfigError(f"processor statistics are malformed ({e}); expected increment_mean and "
                              f"increment_std, three numbers each") from None


class IncrementScaler(nn.Module):
    """The processor step inside each model: per-metre increments in physical units <-> unit scale."""

    def __init__(self, stats: IncrementStats):
        super().__init__()
        self.stats = stats
        self.register_buffer("mean", torch.tensor(stats.mean, dtype=torch.float32), persistent=False)
        self.register_buffer("std", torch.tensor(stats.std, dtype=torch.float32), persistent=False)

    def normalise(self, increments: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
        """Increments (..., 3), or motion observations (..., 4) whose last column is a speed (m/s)."""
        z = ((increments[..., :3] - self.mean) / self.std).clamp(-8.0, 8.0)
        if increments.shape[-1] > 3:
            z = torch.cat([z, increments[..., 3:] / SPEED_SCALE], -1)
        return z if mask is None else z * mask[..., None]

    def denormalise(self, z: torch.Tensor) -> torch.Tensor:
        return z * self.std + self.mean
