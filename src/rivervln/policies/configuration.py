"""The policies' configuration (LeRobot-style split: each family's presets in its configuration_*.py).

One ``PolicyConfig`` home for every default of PGT-NAV (paper §III-C: H = 20, 3-layer Transformer,
256-d, 4 heads), its ablations (switches of the same model) and the two baselines, which keep their
papers' design points but share the history, decision interval and six-increment output.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from rivervln.config import from_dict, quoted
from rivervln.errors import ConfigError
from rivervln.language.minilm_shape import TEXT_DIM
from rivervln.perception.backbone_spec import CHANNELS, DEFAULT_COLUMNS
from rivervln.perception.grounding import GROUNDING_DIM
from rivervln.perception.target_fix import FIX_SIZE
from rivervln.tasks.intent import HISTORY, HORIZON
from rivervln.tasks.plan import PHASES

MODEL_KINDS = ("pgt-nav", "gnm-style", "vint-style")  # each registers its model and processor
CONTEXT_ONLY = {"use_phase": False, "use_grounding": False}  # the baselines' inputs: no phase, no G_t
BASE_GROUNDING_DIM = GROUNDING_DIM  # Grounding.vector(): box 4, visible, confidence, last box 4, recency, 3 ids
FIX_GROUNDING_DIM = BASE_GROUNDING_DIM + FIX_SIZE  # G_t with the target fix (target_fix)


SIZE_LIMITS = {"history": (1, 256), "horizon": (3, 32), "dim": (8, 4096), "heads": (1, 64), "layers": (1, 48),
               "ff_mult": (1, 16), "visual_dim": (1, 8192), "visual_tokens": (1, 256), "text_dim": (1, 4096)}
# horizon >= 3: W3 is the execution anchor
MAX_PARAMETERS = 5e8  # about 2 GB of float32: a config asking for more is not one of ours, and is refused
# before any weight is allocated (building it could exhaust the memory)


def _of_type(value, kind: type) -> bool:
    """JSON's reading of a field's type: an int is no bool, a float may be written as an int."""
    if kind is bool:
        return isinstance(value, bool)
    if kind is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if kind is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool) and value == value
    return isinstance(value, kind)


@dataclass(frozen=True)
class PolicyConfig:
    kind: str = "pgt-nav"
    history: int = HISTORY  # H, visual and motion observations
    horizon: int = HORIZON  # predicted body-frame SE(2) increments
    dim: int = 256
    heads: int = 4
    layers: int = 3
    ff_mult: int = 4
    dropout: float = 0.1
    visual_dim: int = CHANNELS  # EfficientNet-Lite0 channels per visual token
    visual_tokens: int = DEFAULT_COLUMNS  # column tokens per frame (backbone ...-cols8); 1: one pooled vector
    text_dim: int = TEXT_DIM  # MiniLM sentence embedding (TextEncoder.dim)
    motion_dim: int = 4  # (dx, dy, dyaw, speed) per observation; 3 leaves the speed out
    motion_dropout: float = 0.3  # training only: share of samples whose whole motion history is hidden
    grounding_dim: int = BASE_GROUNDING_DIM  # rivervln.perception.Grounding.vector(); + 3 with target_fix
    phases: int = len(PHASES)
    use_phase: bool = True  # E_s(z_t)
    use_grounding: bool = True  # E_g(G_t)
    phase_age: bool = True  # E_s(z_t) also reads the m travelled since the phase began; with use_phase only
    grounding_id_embeddings: bool = True  # G_t's category, colour and side ids as embeddings; False: raw numbers
    grounding_memory: bool = False  # G_t keeps the target's last box and recency once it is out of view; needs
    # training on the online phase manager's G_t (TrainConfig.phases "online"), the only one with a memory
    target_fix: bool = False  # G_t also carries the target triangulated from its bearings (forward, left, valid;
    # rivervln.perception.target_fix); grounding_dim is then 3 larger

    def validate(self) -> None:
        for name, (lo, hi) in SIZE_LIMITS.items():
            value = getattr(self, name)
            if not lo <= value <= hi:
                raise ConfigError(f"policy config: {name} must be in [{lo}, {hi}]; got {quoted(value)}")
        if not 0.0 <= self.dropout < 1.0:
            raise ConfigError(f"policy config: dropout must be in [0, 1); got {quoted(self.dropout)}")
        if (weights := self.parameter_estimate()) > MAX_PARAMETERS:
            raise ConfigError(f"policy config: about {weights:.3g} parameters (dim {self.dim}, "
                              f"layers {self.layers}, ff_mult {self.ff_mult}); at most {MAX_PARAMETERS:.0e} are "
                              "built (the shipped models have about 3e6)")
        if self.kind not in MODEL_KINDS:
            raise ConfigError(f"unknown policy kind {quoted(self.kind)}; choose one of {MODEL_KINDS}")
        if self.motion_dim not in (3, 4) or not 0.0 <= self.motion_dropout < 1.0:
            raise ConfigError("motion_dim must be 3 or 4 and motion_dropout in [0, 1)")
        if self.dim % self.heads:
            raise ConfigError(f"dim {self.dim} must be divisible by heads {self.heads}")
        if self.target_fix and not self.use_grounding:
            raise ConfigError("target_fix is part of G_t: it needs use_grounding")
        if self.target_fix and self.grounding_dim != FIX_GROUNDING_DIM:
            raise ConfigError(f"a policy with target_fix reads G_t of {FIX_GROUNDING_DIM} numbers; got "
                              f"grounding_dim {self.grounding_dim}")
        if self.phases != len(PHASES):
            raise ConfigError(f"phases is {self.phases} but there are {len(PHASES)}; the config belongs to "
                              "another phase set")
        if self.grounding_dim not in (BASE_GROUNDING_DIM, FIX_GROUNDING_DIM):
            raise ConfigError(f"grounding_dim {self.grounding_dim} is neither G_t's {BASE_GROUNDING_DIM} numbers "
                              f"nor {FIX_GROUNDING_DIM} with the target fix")
        if self.kind != "pgt-nav" and (self.use_phase or self.use_grounding):
            raise ConfigError(f"{self.kind} gets neither the phase nor grounding (paper §IV-B)")

    def parameter_estimate(self) -> float:
        """Roughly how many weights the model has: its Transformer layers and its input projections."""
        d = float(self.dim)
        return self.layers * (4 + 2 * self.ff_mult) * d * d + (self.visual_dim + self.text_dim + 64) * d

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> PolicyConfig:
        """A config from JSON (a checkpoint's): unknown keys, values of the wrong type and sizes out of
        range are a :class:`ConfigError` before any weight is allocated."""
        data = dict(data)
        for f in dataclasses.fields(cls):
            if f.name in data and not _of_type(data[f.name], type(f.default)):
                raise ConfigError(f"policy config: {f.name} must be of type {type(f.default).__name__}; got "
                                  f"{quoted(data[f.name])}")
        cfg = from_dict(cls, data, where="policy config")
        cfg.validate()
        return cfg
