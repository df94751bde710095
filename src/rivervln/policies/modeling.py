"""The policies: PGT-NAV (eq. 4–5) and the GNM-style and ViNT-style baselines, in plain torch.

All take the same batch (``PolicyInputs``) and predict six body-frame increments (B, 6, 3) =
(dx m, dy m, dyaw rad), each ≈1 m of progress. History is oldest first, the current observation
last; ``mask`` is False for missing history, which no token attends to.

- PGT-NAV: tokens [E_v(O_t) × H, E_m(M_t) × H, E_l(I), E_s(z_t), E_g(G_t)] plus modality and time
  embeddings and a learned readout token → Transformer encoder → head. With column features
  (``visual_tokens`` = C > 1) the newest frame enters as C column tokens (left to right, each with a
  column embedding), keeping where banks, openings and the target lie across the view; older frames
  enter as their columns' mean. Ablations drop E_s or E_g, or use H = 1.
- GNM-style (Shah et al., GNM 2023): early fusion — the H stacked context features (visual + motion)
  and the goal (here the instruction embedding) concatenated through an MLP.
- ViNT-style (Shah et al., ViNT 2023): one token per frame (visual + motion) plus a goal token (the
  instruction embedding) through a Transformer, pooled readout.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import torch
from torch import nn

from rivervln.perception.grounding import GROUNDING_ID_SIZES
from rivervln.policies.configuration import PolicyConfig
from rivervln.policies.processor import IncrementScaler, IncrementStats


@dataclass
class PolicyInputs:
    """A batch: visual (B, H, Dv), motion (B, H, 4) (dx m, dy m, dyaw rad, speed m/s; a model reads its
    ``motion_dim`` first columns), mask (B, H) bool, text (B, Dt), phase (B,) long, grounding (B, Dg),
    phase_age (B,) m travelled since the phase began (None: 0)."""

    visual: torch.Tensor
    motion: torch.Tensor
    mask: torch.Tensor
    text: torch.Tensor
    phase: torch.Tensor
    grounding: torch.Tensor
    phase_age: torch.Tensor | None = None

    @classmethod
    def from_batch(cls, b: dict) -> PolicyInputs:
        """From a collated batch of :class:`~rivervln.policies.feature_samples.FeatureSamples`."""
        return cls(b["visual"], b["motion"], b["mask"], b["text"], b["phase"], b["grounding"], b.get("phase_age"))

    def last(self, h: int) -> PolicyInputs:
        """Only the latest ``h`` observations (for H = 1, the ablation without temporal context)."""
        return replace(self, visual=self.visual[:, -h:], motion=self.motion[:, -h:], mask=self.mask[:, -h:])


def _mlp(d_in: int, d_out: int, hidden: int | None = None, dropout: float = 0.0) -> nn.Sequential:
    hidden = hidden or d_out
    return nn.Sequential(nn.Linear(d_in, hidden), nn.GELU(), nn.Dropout(dropout), nn.Linear(hidden, d_out))


def _projection(d_in: int, d_out: int) -> nn.Sequential:
    """LayerNorm then Linear: how frozen features (visual, text) enter a model."""
    return nn.Sequential(nn.LayerNorm(d_in), nn.Linear(d_in, d_out))


def _encoder(cfg: PolicyConfig) -> nn.TransformerEncoder:
    layer = nn.TransformerEncoderLayer(cfg.dim, cfg.heads, cfg.dim * cfg.ff_mult, cfg.dropout, activation="gelu",
                                       batch_first=True, norm_first=True)
    return nn.TransformerEncoder(layer, cfg.layers, enable_nested_tensor=False)


PHASE_AGE_SCALE = 20.0  # m: the phase age enters as age / scale, clipped at AGE_CLIP
AGE_CLIP = 5.0


class GroundingEncoder(nn.Module):
    """E_g(G_t): the box, visibility, confidence, last box and recency through an MLP; the category,
    colour and side ids (the vector's last entries, -1 for none) as embeddings, or, for checkpoints from
    before them (``embeddings`` False), all entries through the MLP as raw numbers."""

    def __init__(self, grounding_dim: int, d: int, embeddings: bool):
        super().__init__()
        self.embeddings = embeddings
        n_ids = len(GROUNDING_ID_SIZES) if embeddings else 0
        self.mlp = _mlp(grounding_dim - n_ids, d)
        if embeddings:
            self.ids = nn.ModuleList(nn.Embedding(size + 1, d) for size in GROUNDING_ID_SIZES)
        self._register_load_state_dict_pre_hook(_mlp_at_top_level)

    def forward(self, g: torch.Tensor) -> torch.Tensor:
        if not self.embeddings:
            return self.mlp(g)
        n = len(GROUNDING_ID_SIZES)
        out = self.mlp(g[:, :-n])
        for k, table in enumerate(self.ids):
            out = out + table((g[:, k - n].round().long() + 1).clamp(0, table.num_embeddings - 1))
        return out


def _mlp_at_top_level(state_dict: dict, prefix: str, *_) -> None:
    """Checkpoints from before :class:`GroundingEncoder` kept E_g's MLP at ``grounding.0...``."""
    for key in [k for k in state_dict if k.startswith(prefix) and k[len(prefix):][:1].isdigit()]:
        state_dict[prefix + "mlp." + key[len(prefix):]] = state_dict.pop(key)


def frame_tokens(visual: torch.Tensor, tokens: int) -> tuple[torch.Tensor, torch.Tensor | None]:
    """Visual features (B, H, C*D) -> one vector per frame (B, H, D), the columns' mean, and the newest
    frame's C column tokens (B, C, D) (None when C = 1)."""
    if tokens == 1:
        return visual, None
    b, h, _ = visual.shape
    cols = visual.view(b, h, tokens, -1)
    return cols.mean(2), cols[:, -1]


class PGTNav(nn.Module):
    def __init__(self, cfg: PolicyConfig, stats: IncrementStats):
        super().__init__()
        cfg.validate()
        self.cfg = cfg
        d = cfg.dim
        self.visual = _projection(cfg.visual_dim, d)
        if cfg.visual_tokens > 1:
            self.column = nn.Embedding(cfg.visual_tokens, d)
        self.motion = _mlp(cfg.motion_dim, d)
        self.text = _projection(cfg.text_dim, d)
        self.phase = nn.Embedding(cfg.phases, d)
        if cfg.use_phase and cfg.phase_age:
            self.phase_age = _mlp(1, d)
        self.grounding = GroundingEncoder(cfg.grounding_dim, d, cfg.grounding_id_embeddings)
        self.modality = nn.Embedding(6, d)  # readout, visual, motion, text, phase, grounding
        self.time = nn.Embedding(cfg.history, d)
        self.readout = nn.Parameter(torch.zeros(1, 1, d))
        self.encoder = _encoder(cfg)
        self.head = nn.Sequential(nn.LayerNorm(d), _mlp(d, cfg.horizon * 3, d))
        self.scaler = IncrementScaler(stats)

    def forward(self, x: PolicyInputs) -> torch.Tensor:
        cfg = self.cfg
        x = x.last(cfg.history)
        b, h = x.mask.shape
        dev = x.mask.device
        t = self.time(torch.arange(h, device=dev))[None]
        mod = self.modality.weight
        one = torch.ones(b, 1, dtype=torch.bool, device=dev)
        visual, columns = frame_tokens(x.visual, cfg.visual_tokens)
        motion_keep = _motion_keep(self, x)  # against the copycat: in training, often no motion history
        motion = self.motion(self.scaler.normalise(x.motion[..., :cfg.motion_dim], motion_keep))
        tokens = [self.readout.expand(b, -1, -1) + mod[0], self.visual(visual) + t + mod[1], motion + t + mod[2],
                  (self.text(x.text) + mod[3])[:, None]]
        keep = [one, x.mask, motion_keep, one]
        if columns is not None:
            col = self.column(torch.arange(cfg.visual_tokens, device=dev))[None]
            tokens.append(self.visual(columns) + col + t[:, -1:] + mod[1])
            keep.append(one.expand(b, cfg.visual_tokens))
        if cfg.use_phase:
            phase = self.phase(x.phase)
            if cfg.phase_age:
                age = torch.zeros(b, device=dev) if x.phase_age is None else x.phase_age.float()
                phase = phase + self.phase_age((age / PHASE_AGE_SCALE).clamp(0, AGE_CLIP)[:, None])
            tokens.append((phase + mod[4])[:, None])
            keep.append(one)
        if cfg.use_grounding:
            tokens.append((self.grounding(x.grounding) + mod[5])[:, None])
            keep.append(one)
        seq = torch.cat(tokens, 1)
        out = self.encoder(seq, src_key_padding_mask=~torch.cat(keep, 1))
        return self.scaler.denormalise(self.head(out[:, 0]).view(b, cfg.horizon, 3))


def _motion_keep(model: nn.Module, x: PolicyInputs) -> torch.Tensor:
    """The motion history's mask, with whole histories hidden at ``motion_dropout`` in training."""
    if model.training and model.cfg.motion_dropout > 0:
        return x.mask & (torch.rand(x.mask.shape[0], 1, device=x.mask.device) >= model.cfg.motion_dropout)
    return x.mask


class GNMStyle(nn.Module):
    """Early fusion; the newest frame's column features (its spatial layout) enter flattened."""

    def __init__(self, cfg: PolicyConfig, stats: IncrementStats):
        super().__init__()
        cfg.validate()
        self.cfg = cfg
        per_frame = 64
        self.frame = _projection(cfg.visual_dim + cfg.motion_dim, per_frame)
        self.goal = _projection(cfg.text_dim, per_frame)
        chunks = cfg.history + 1
        if cfg.visual_tokens > 1:
            self.layout = _projection(cfg.visual_dim * cfg.visual_tokens, per_frame)
            chunks += 1
        self.fuse = nn.Sequential(_mlp(per_frame * chunks, cfg.dim, 2 * cfg.dim, cfg.dropout), nn.GELU(),
                                  nn.Linear(cfg.dim, cfg.horizon * 3))
        self.scaler = IncrementScaler(stats)

    def forward(self, x: PolicyInputs) -> torch.Tensor:
        cfg = self.cfg
        keep = _motion_keep(self, x)
        motion = self.scaler.normalise(x.motion[..., :cfg.motion_dim], keep)
        visual, columns = frame_tokens(x.visual, cfg.visual_tokens)
        frames = self.frame(torch.cat([visual, motion], -1)) * x.mask[..., None]
        parts = [frames.flatten(1), self.goal(x.text)]
        if columns is not None:
            parts.append(self.layout(columns.flatten(1)))
        return self.scaler.denormalise(self.fuse(torch.cat(parts, 1)).view(-1, cfg.horizon, 3))


class ViNTStyle(nn.Module):
    """One token per frame and a goal token; the newest frame's columns as extra tokens."""

    def __init__(self, cfg: PolicyConfig, stats: IncrementStats):
        super().__init__()
        cfg.validate()
        self.cfg = cfg
        d = cfg.dim
        self.frame = _projection(cfg.visual_dim + cfg.motion_dim, d)
        self.goal = _projection(cfg.text_dim, d)
        self.position = nn.Parameter(torch.zeros(1, cfg.history + 1, d))
        if cfg.visual_tokens > 1:
            self.columns = _projection(cfg.visual_dim, d)
            self.column = nn.Parameter(torch.zeros(1, cfg.visual_tokens, d))
        self.encoder = _encoder(cfg)
        self.head = nn.Sequential(nn.LayerNorm(d), _mlp(d, cfg.horizon * 3, d))
        self.scaler = IncrementScaler(stats)

    def forward(self, x: PolicyInputs) -> torch.Tensor:
        cfg = self.cfg
        b = x.mask.shape[0]
        motion = self.scaler.normalise(x.motion[..., :cfg.motion_dim], _motion_keep(self, x))
        visual, columns = frame_tokens(x.visual, cfg.visual_tokens)
        seq = torch.cat([self.frame(torch.cat([visual, motion], -1)), self.goal(x.text)[:, None]], 1)
        seq = seq + self.position
        keep = torch.cat([x.mask, torch.ones(b, 1, dtype=torch.bool, device=x.mask.device)], 1)
        if columns is not None:
            seq = torch.cat([seq, self.columns(columns) + self.column], 1)
            keep = torch.cat([keep, torch.ones(b, cfg.visual_tokens, dtype=torch.bool, device=x.mask.device)], 1)
        out = self.encoder(seq, src_key_padding_mask=~keep)
        pooled = (out * keep[..., None]).sum(1) / keep.sum(1, keepdim=True)
        return self.scaler.denormalise(self.head(pooled).view(b, cfg.horizon, 3))


MODEL_CLASSES: dict[str, type[nn.Module]] = {"pgt-nav": PGTNav, "gnm-style": GNMStyle, "vint-style": ViNTStyle}


def build_policy(cfg: PolicyConfig, stats: IncrementStats) -> nn.Module:
    """The model of ``cfg.kind`` with the processor statistics ``stats`` (from the training data)."""
    return MODEL_CLASSES[cfg.kind](cfg, stats)
