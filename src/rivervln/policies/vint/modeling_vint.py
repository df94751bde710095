"""ViNT-style (Shah et al., ViNT 2023) in plain torch: one token per frame (visual + motion) plus a goal
token (the instruction embedding) through a Transformer, pooled readout, predicting the horizon's
body-frame increments (B, horizon, 3) = (dx m, dy m, dyaw rad)."""

from __future__ import annotations

import torch
from torch import nn

from rivervln.policies.configuration import PolicyConfig
from rivervln.policies.inputs import PolicyInputs
from rivervln.policies.layers import frame_tokens, mlp, motion_keep, projection, transformer_encoder
from rivervln.policies.processor import IncrementScaler, IncrementStats
from rivervln.policies.registry import register_model


@register_model("vint-style")
class ViNTStyle(nn.Module):
    """One token per frame and a goal token; the newest frame's columns as extra tokens."""

    def __init__(self, cfg: PolicyConfig, stats: IncrementStats):
        super().__init__()
        cfg.validate()
        self.cfg = cfg
        d = cfg.dim
        self.frame = projection(cfg.visual_dim + cfg.motion_dim, d)
        self.goal = projection(cfg.text_dim, d)
        self.position = nn.Parameter(torch.zeros(1, cfg.history + 1, d))
        if cfg.visual_tokens > 1:
            self.columns = projection(cfg.visual_dim, d)
            self.column = nn.Parameter(torch.zeros(1, cfg.visual_tokens, d))
        self.encoder = transformer_encoder(cfg)
        self.head = nn.Sequential(nn.LayerNorm(d), mlp(d, cfg.horizon * 3, d))
        self.scaler = IncrementScaler(stats)

    def forward(self, x: PolicyInputs) -> torch.Tensor:
        cfg = self.cfg
        b = x.mask.shape[0]
        motion = self.scaler.normalise(x.motion[..., :cfg.motion_dim], motion_keep(self, x))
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
