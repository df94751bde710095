"""Building blocks the policy families share, in plain torch: MLPs, the projection of frozen features,
the pre-norm Transformer encoder, column tokens and the motion-history mask."""

from __future__ import annotations

import torch
from torch import nn

from rivervln.policies.configuration import PolicyConfig
from rivervln.policies.inputs import PolicyInputs


def mlp(d_in: int, d_out: int, hidden: int | None = None, dropout: float = 0.0) -> nn.Sequential:
    hidden = hidden or d_out
    return nn.Sequential(nn.Linear(d_in, hidden), nn.GELU(), nn.Dropout(dropout), nn.Linear(hidden, d_out))


def projection(d_in: int, d_out: int) -> nn.Sequential:
    """LayerNorm then Linear: how frozen features (visual, text) enter a model."""
    return nn.Sequential(nn.LayerNorm(d_in), nn.Linear(d_in, d_out))


def transformer_encoder(cfg: PolicyConfig) -> nn.TransformerEncoder:
    layer = nn.TransformerEncoderLayer(cfg.dim, cfg.heads, cfg.dim * cfg.ff_mult, cfg.dropout, activation="gelu",
                                       batch_first=True, norm_first=True)
    return nn.TransformerEncoder(layer, cfg.layers, enable_nested_tensor=False)


def frame_tokens(visual: torch.Tensor, tokens: int) -> tuple[torch.Tensor, torch.Tensor | None]:
    """Visual features (B, H, C*D) -> one vector per frame (B, H, D), the columns' mean, and the newest
    frame's C column tokens (B, C, D) (None when C = 1)."""
    if tokens == 1:
        return visual, None
    b, h, _ = visual.shape
    cols = visual.view(b, h, tokens, -1)
    return cols.mean(2), cols[:, -1]


def motion_keep(model: nn.Module, x: PolicyInputs) -> torch.Tensor:
    """The motion history's mask, with whole histories hidden at ``motion_dropout`` in training."""
    if model.training and model.cfg.motion_dropout > 0:
        return x.mask & (torch.rand(x.mask.shape[0], 1, device=x.mask.device) >= model.cfg.motion_dropout)
    return x.mask
