"""Small checkpoints and torch files the checkpoint tests build."""

import io
import zipfile
from dataclasses import asdict

import torch

from rivervln.policies import checkpoint
from rivervln.policies.modeling import build_policy
from rivervln.policies.processor import IncrementStats
from rivervln.policies.registry import config_of
from rivervln.policies.training import TrainConfig

STATS = IncrementStats((0.99, 0.001, -0.002), (0.05, 0.02, 0.03))


def save_tiny(directory, method: str = "pgt-nav", seed: int = 0):
    """A one-layer, 32-wide checkpoint of ``method`` (weights from ``seed``) read with the mean-colour stand-in
    backbone; returns ``directory``."""
    policy = config_of(method, dim=32, heads=4, layers=1)
    torch.manual_seed(seed)
    checkpoint.save(directory, build_policy(policy, STATS), method, policy, STATS, train=asdict(TrainConfig()),
                    data="none", backbone="mean-colour")
    return directory


def deflated(data: bytes) -> bytes:
    """A torch zip re-packed with every member deflated (a zip bomb, when it holds zeros)."""
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(data)) as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            dst.writestr(info.filename, src.read(info))
    return out.getvalue()
