"""GNM-style (Shah et al., GNM 2023) in plain torch: early fusion — the H stacked context features
(visual + motion) and the goal (here the instruction embedding) concatenated through an MLP, predicting
the horizon's body-frame increments (B, horizon, 3) = (dx m, dy m, dyaw rad)."""

from __future__ import annotations

import torch
from torch import nn

from rivervln.policies.configuration import PolicyConfig
from rivervln.policies.inputs import PolicyInputs
from rivervln.policies.layers import frame_tokens, mlp, motion_keep, projection
from rivervln.policies.processor import IncrementScaler, IncrementStats
from rivervln.policies.registry import register_model


@register_model("gnm-style")
class GNMStyle(nn.Module):
    """Early fusion; the newest frame's column features (its spatial layout) enter flattened."""

    def __init__(self, cfg: PolicyConfig, stats: IncrementStats):
        super().__init__()
        cfg.validate()
        self.cfg = cfg
        per_frame = 64
        self.frame = projection(cfg.visual_dim + cfg.motion_dim, per_frame)
        self.goal = projection(cfg.text_dim, per_frame)
        chunks = cfg.history + 1
        if cfg.visual_tokens > 1:
            self.layout = projection(cfg.visual_dim * cfg.visual_tokens, per_frame)
            chunks += 1
        self.fuse = nn.Sequential(mlp(per_frame * chunks, cfg.dim, 2 * cfg.dim, cfg.dropout), nn.GELU(),
                                  nn.Linear(cfg.dim, cfg.horizon * 3))
        self.scaler = IncrementScaler(stats)

    def forward(self, x: PolicyInputs) -> torch.Tensor:
        cfg = self.cfg
        keep = motion_keep(self, x)
        motion = self.scaler.normalise(x.motion[..., :cfg.motion_dim], keep)
        visual, columns = frame_tokens(x.visual, cfg.visual_tokens)
        frames = self.frame(torch.cat([visual, motion], -1)) * x.mask[..., None]
        parts = [frames.flatten(1), self.goal(x.text)]
        if columns is not None:
            parts.append(self.layout(columns.flatten(1)))
        return self.scaler.denormalise(self.fuse(torch.cat(parts, 1)).view(-1, cfg.horizon, 3))
