"""``sample_world(seed, **options)``: the seeded procedural river-world generator."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from rivervln.config import from_dict
from rivervln.errors import ConfigError, WorldGenerationError
from rivervln.world.categories import FAMILIES, FAMILY_SPECS
from rivervln.world.features import place_features
from rivervln.world.model import World
from rivervln.world.network import NetworkGrower, RetryLayout
from rivervln.world.placer import Placer
from rivervln.world.scatter import scatter_bank_landmarks, scatter_clutter, scatter_moorings

MIN_CHANNEL, MAX_CHANNEL = 150.0, 400.0
MAX_FORKS = 2
MAX_LAYOUT_ATTEMPTS = 30


@dataclass(frozen=True)
class WorldOptions:
    """Options of :func:`sample_world`.

    family: "urban", "rural" or "industrial"; None draws one from the seed.
    forks: number of forks in the network (0, 1 or 2).
    length: target total channel length (m) in [150, 350]; None draws one in [180, 330]
        ([200, 290] with two forks). The built network lands within [150, 400] m.
    require_bridge: resample until the world has a bridge with at least two openings.
    """

    family: str | None = None
    forks: int = 1
    length: float | None = None
    require_bridge: bool = True

    def validate(self) -> None:
        if self.family is not None and self.family not in FAMILIES:
            raise ConfigError(f"unknown world family {self.family!r}; choose one of {list(FAMILIES)}")
        if self.forks not in range(MAX_FORKS + 1):
            raise ConfigError(f"forks must be 0 to {MAX_FORKS}; got {self.forks!r}")
        if self.length is not None and not (MIN_CHANNEL <= self.length <= MAX_CHANNEL - 50):
            raise ConfigError(f"length must be in [{MIN_CHANNEL:.0f}, {MAX_CHANNEL - 50:.0f}] m; "
                              f"got {self.length}")


def sample_world(seed: int, **options) -> World:
    """Generate a river world; the same seed and options always give the same world.

    Options are those of :class:`WorldOptions`; an unknown option raises :class:`ConfigError`.
    """
    opts = from_dict(WorldOptions, options, where="sample_world options")
    opts.validate()
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigError(f"seed must be a non-negative integer; got {seed!r}")
    rng = np.random.default_rng(int(seed))
    family = opts.family or str(FAMILIES[int(rng.integers(len(FAMILIES)))])
    spec = FAMILY_SPECS[family]
    default_range = (200.0, 290.0) if opts.forks == 2 else (180.0, 330.0)
    target = opts.length if opts.length is not None else float(rng.uniform(*default_range))
    last_reason = ""
    for _ in range(MAX_LAYOUT_ATTEMPTS):
        try:
            branches = NetworkGrower(rng, spec, opts.forks, target).grow()
        except RetryLayout as exc:
            last_reason = str(exc)
            continue
        total = sum(b.length for b in branches)
        if not (MIN_CHANNEL <= total <= MAX_CHANNEL):
            last_reason = f"channel length {total:.0f} m out of range"
            target = float(np.clip(target * (0.95 if total > MAX_CHANNEL else 1.05), MIN_CHANNEL, MAX_CHANNEL))
            continue
        placer = Placer(rng, branches, family, spec)
        place_features(placer)
        if opts.require_bridge and not any(
            o.category == "bridge" and o.attributes["count"] >= 2 for o in placer.objects
        ):
            last_reason = "no bridge with two or more openings"
            continue
        scatter_moorings(placer)
        scatter_bank_landmarks(placer)
        scatter_clutter(placer)
        trunk = branches[0]
        start = trunk.pose_at(min(4.0, trunk.length / 4))
        return World(int(seed), family, tuple(branches), tuple(placer.objects),
                     (float(start[0]), float(start[1]), float(start[2])),
                     {k: v for k, v in asdict(opts).items()} | {"family": family, "length": target})
    raise WorldGenerationError(
        f"could not build a world for seed {seed} with {asdict(opts)} after {MAX_LAYOUT_ATTEMPTS} "
        f"attempts (last: {last_reason}); try another seed or fewer forks"
    )
