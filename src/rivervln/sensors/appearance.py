"""Domain randomisation: the look of one episode (sun, sky, water, fog, exposure, colour jitter).

``Appearance.sample(rng)`` draws one from documented ranges; ``Appearance()`` is the neutral default
(a clear afternoon). Object colour jitter stays within the object's named colour: a brightness
factor and a small per-channel tint, so red stays red.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Appearance:
    sun_azimuth: float = 0.9  # rad, world frame
    sun_elevation: float = 0.7  # rad above the horizon
    sun_color: tuple[float, float, float] = (1.0, 0.95, 0.85)
    sky_zenith: tuple[float, float, float] = (0.25, 0.45, 0.80)
    sky_horizon: tuple[float, float, float] = (0.72, 0.80, 0.88)
    water_color: tuple[float, float, float] = (0.10, 0.20, 0.22)
    fog_density: float = 0.0025  # 1/m
    exposure: float = 1.5
    wave_phase: float = 0.0  # rad
    wave_amplitude: float = 0.10
    color_jitter: float = 0.0  # brightness spread of object colours (fraction)

    @property
    def sun_direction(self) -> np.ndarray:
        ce = math.cos(self.sun_elevation)
        az = self.sun_azimuth
        return np.array([ce * math.cos(az), ce * math.sin(az), math.sin(self.sun_elevation)])

    @classmethod
    def sample(cls, rng: np.random.Generator) -> Appearance:
        """A random appearance: sun anywhere in azimuth, 15–65° high; hazy to clear skies; green-brown to
        blue-grey water; fog visibility ~250 m to ~1.5 km; exposure ±25 %; 10 % colour jitter."""
        elevation = float(rng.uniform(math.radians(15), math.radians(65)))
        warm = float(np.clip((0.6 - elevation) / 0.4, 0.0, 1.0))  # low sun is warmer
        haze = float(rng.uniform(0.0, 1.0))
        zenith = np.array([0.22, 0.42, 0.80]) * (1 - 0.5 * haze) + np.array([0.6, 0.65, 0.7]) * 0.5 * haze
        horizon = np.array([0.70, 0.78, 0.88]) * (1 - 0.3 * warm) + np.array([0.95, 0.78, 0.6]) * 0.3 * warm
        water = np.array([rng.uniform(0.06, 0.14), rng.uniform(0.15, 0.24), rng.uniform(0.14, 0.26)])
        return cls(
            sun_azimuth=float(rng.uniform(-math.pi, math.pi)),
            sun_elevation=elevation,
            sun_color=tuple((np.array([1.0, 0.95, 0.85]) * (1 - 0.25 * warm) + np.array([1.0, 0.7, 0.45]) * 0.25 * warm)
                            .tolist()),
            sky_zenith=tuple(zenith.tolist()),
            sky_horizon=tuple(horizon.tolist()),
            water_color=tuple(water.tolist()),
            fog_density=float(rng.uniform(0.0015, 0.008) * (0.6 + haze)),
            exposure=float(rng.uniform(1.15, 1.9)),
            wave_phase=float(rng.uniform(0, 2 * math.pi)),
            wave_amplitude=float(rng.uniform(0.05, 0.16)),
            color_jitter=0.10,
        )

    def jitter_table(self, n_ids: int, rng: np.random.Generator) -> np.ndarray:
        """Per-pixel-id RGB multipliers (n_ids, 3), float32; id 0 (ground, water) is never jittered."""
        if self.color_jitter <= 0:
            return np.ones((n_ids, 3), np.float32)
        bright = rng.uniform(1 - self.color_jitter, 1 + self.color_jitter, size=(n_ids, 1))
        tint = rng.uniform(1 - self.color_jitter / 3, 1 + self.color_jitter / 3, size=(n_ids, 3))
        table = (bright * tint).astype(np.float32)
        table[0] = 1.0
        return table
