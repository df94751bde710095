"""PGT-NAV (eq. 4–5) in plain torch: tokens [E_v(O_t) × H, E_m(M_t) × H, E_l(I), E_s(z_t), E_g(G_t)]
plus modality and time embeddings and a learned readout token → Transformer encoder → head, predicting
the horizon's body-frame increments (B, horizon, 3) = (dx m, dy m, dyaw rad), each ≈1 m of progress.

Every frame of the history enters as one token, the mean of its columns; with column features
(``visual_tokens`` = C > 1) the newest frame also enters as C column tokens (left to right, each with
a column embedding), keeping where banks, openings and the target lie across the view. The ablations
drop E_s or E_g, or use H = 1.
History is oldest first, the current observation last; ``mask`` is False for missing history, which
no token attends to.
"""

from __future__ import annotations

import torch
from torch import nn

from rivervln.perception.grounding import GROUNDING_ID_SIZES
from rivervln.policies.configuration import PolicyConfig
from rivervln.policies.inputs import PolicyInputs
from rivervln.policies.layers import frame_tokens, mlp, motion_keep, projection, transformer_encoder
from rivervln.policies.processor import IncrementScaler, IncrementStats
from rivervln.policies.registry import register_model

MODALITIES = ("readout", "visual", "motion", "text", "phase", "grounding")  # each token's type embedding
READOUT, VISUAL, MOTION, TEXT, PHASE, GROUNDING = range(len(MODALITIES))  # their rows
PHASE_AGE_SCALE = 20.0  # m: the phase age enters as age / scale, clipped at AGE_CLIP
AGE_CLIP = 5.0


class GroundingEncoder(nn.Module):
    """E_g(G_t): the box, visibility, confidence, last box and recency through an MLP; the category,
    colour and side ids (the vector's last entries, -1 for none) as embeddings, or, with ``embeddings``
    False (a config without ``grounding_id_embeddings`` is read so), all entries through the MLP as raw numbers."""

    def __init__(self, grounding_dim: int, d: int, embeddings: bool):
        super().__init__()
        self.embeddings = embeddings
        n_ids = len(GROUNDING_ID_SIZES) if embeddings else 0
        self.mlp = mlp(grounding_dim - n_ids, d)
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
    """A state dict that keeps E_g's MLP at ``grounding.0...`` (no ``mlp.`` level) is read with those keys at
    ``grounding.mlp.0...``."""
    for key in [k for k in state_dict if k.startswith(prefix) and k[len(prefix):][:1].isdigit()]:
        state_dict[prefix + "mlp." + key[len(prefix):]] = state_dict.pop(key)


@register_model("pgt-nav")
class PGTNav(nn.Module):
    def __init__(self, cfg: PolicyConfig, stats: IncrementStats):
        super().__init__()
        cfg.validate()
        self.cfg = cfg
        d = cfg.dim
        self.visual = projection(cfg.visual_dim, d)
        if cfg.visual_tokens > 1:
            self.column = nn.Embedding(cfg.visual_tokens, d)
        self.motion = mlp(cfg.motion_dim, d)
        self.text = projection(cfg.text_dim, d)
        self.phase = nn.Embedding(cfg.phases, d)
        if cfg.use_phase and cfg.phase_age:
            self.phase_age = mlp(1, d)
        self.grounding = GroundingEncoder(cfg.grounding_dim, d, cfg.grounding_id_embeddings)
        self.modality = nn.Embedding(len(MODALITIES), d)
        self.time = nn.Embedding(cfg.history, d)
        self.readout = nn.Parameter(torch.zeros(1, 1, d))
        self.encoder = transformer_encoder(cfg)
        self.head = nn.Sequential(nn.LayerNorm(d), mlp(d, cfg.horizon * 3, d))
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
        motion_mask = motion_keep(self, x)  # against the copycat: in training, often no motion history
        motion = self.motion(self.scaler.normalise(x.motion[..., :cfg.motion_dim], motion_mask))
        tokens = [self.readout.expand(b, -1, -1) + mod[READOUT], self.visual(visual) + t + mod[VISUAL],
                  motion + t + mod[MOTION], (self.text(x.text) + mod[TEXT])[:, None]]
        keep = [one, x.mask, motion_mask, one]
        if columns is not None:
            col = self.column(torch.arange(cfg.visual_tokens, device=dev))[None]
            tokens.append(self.visual(columns) + col + t[:, -1:] + mod[VISUAL])
            keep.append(one.expand(b, cfg.visual_tokens))
        if cfg.use_phase:
            phase = self.phase(x.phase)
            if cfg.phase_age:
                age = torch.zeros(b, device=dev) if x.phase_age is None else x.phase_age.float()
                phase = phase + self.phase_age((age / PHASE_AGE_SCALE).clamp(0, AGE_CLIP)[:, None])
            tokens.append((phase + mod[PHASE])[:, None])
            keep.append(one)
        if cfg.use_grounding:
            tokens.append((self.grounding(x.grounding) + mod[GROUNDING])[:, None])
            keep.append(one)
        seq = torch.cat(tokens, 1)
        out = self.encoder(seq, src_key_padding_mask=~torch.cat(keep, 1))
        return self.scaler.denormalise(self.head(out[:, 0]).view(b, cfg.horizon, 3))
