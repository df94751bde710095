"""Policy configurations (LeRobot-style split: configuration here, modeling and losses beside it).

One ``PolicyConfig`` home for every default of PGT-NAV (paper §III-C: H = 20, 3-layer Transformer,
256-d, 4 heads), its ablations (switches of the same model) and the two baselines, which keep their
papers' design points but share the history, decision interval and six-increment output.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from rivervln.config import from_dict
from rivervln.errors import ConfigError

MODEL_KINDS = ("pgt-nav", "gnm-style", "vint-style")
METHODS = ("pgt-nav", "gnm-style", "vint-style", "no-phase", "no-temporal", "no-grounding")


@dataclass(frozen=True)
class PolicyConfig:
    kind: str = "pgt-nav"
    history: int = 20  # H, visual and motion observations
    horizon: int = 6  # predicted body-frame SE(2) increments
    dim: int = 256
    heads: int = 4
    layers: int = 3
    ff_mult: int = 4
    dropout: float = 0.1
    visual_dim: int = 1280  # EfficientNet-Lite0 pooled features
    text_dim: int = 384  # MiniLM sentence embedding
    motion_dim: int = 3  # (dx, dy, dyaw) per observation
    grounding_dim: int = 14  # rivervln.navigation.Grounding.vector()
    phases: int = 7
    use_phase: bool = True  # E_s(z_t)
    use_grounding: bool = True  # E_g(G_t)
    # The processor's normalisation of body-frame per-metre increments (dx m, dy m, dyaw rad), for the
    # motion history going in and the six predicted increments coming out: the paper-scale train
    # split's statistics (frames are 1 m of travel apart, so they do not depend on the dataset's size).
    increment_mean: tuple[float, float, float] = (0.996, 0.0, 0.0)
    increment_std: tuple[float, float, float] = (0.055, 0.021, 0.025)

    def validate(self) -> None:
        if self.kind not in MODEL_KINDS:
            raise ConfigError(f"unknown policy kind {self.kind!r}; choose one of {MODEL_KINDS}")
        if self.history < 1 or self.horizon < 3:
            raise ConfigError("history must be >= 1 and horizon >= 3 (W3 is the execution anchor)")
        if len(self.increment_mean) != 3 or len(self.increment_std) != 3 or min(self.increment_std) <= 0:
            raise ConfigError("increment_mean and increment_std need three values (dx, dy, dyaw), std > 0")
        if self.dim % self.heads:
            raise ConfigError(f"dim {self.dim} must be divisible by heads {self.heads}")
        if self.kind != "pgt-nav" and (self.use_phase or self.use_grounding):
            raise ConfigError(f"{self.kind} gets neither the phase nor grounding (paper §IV-B)")

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> PolicyConfig:
        data = dict(data)
        for key in ("increment_mean", "increment_std"):
            if key in data:
                data[key] = tuple(float(v) for v in data[key])
        cfg = from_dict(cls, data, where="policy config")
        cfg.validate()
        return cfg

    @classmethod
    def for_method(cls, method: str, **overrides) -> PolicyConfig:
        """The configuration of one row of the paper's Table I."""
        presets = {
            "pgt-nav": {},
            "no-phase": {"use_phase": False},
            "no-grounding": {"use_grounding": False},
            "no-temporal": {"history": 1},
            "gnm-style": {"kind": "gnm-style", "use_phase": False, "use_grounding": False},
            "vint-style": {"kind": "vint-style", "use_phase": False, "use_grounding": False},
        }
        if method not in presets:
            raise ConfigError(f"unknown method {method!r}; choose one of {METHODS}")
        cfg = dataclasses.replace(cls(), **(presets[method] | overrides))
        cfg.validate()
        return cfg
