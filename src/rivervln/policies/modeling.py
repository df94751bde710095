"""The torch side of the registry: every family's model and processor registered, and the two
builders the rest of rivervln calls (:func:`build_policy`, :func:`make_processor`).

All models take the same batch (:class:`~rivervln.policies.inputs.PolicyInputs`) and predict the
horizon's body-frame increments (B, horizon, 3) = (dx m, dy m, dyaw rad), each ≈1 m of progress.
"""

from __future__ import annotations

from torch import nn

from rivervln.policies.configuration import PolicyConfig
from rivervln.policies.gnm import modeling_gnm, processor_gnm  # noqa: F401  (register GNM-style)
from rivervln.policies.pgt_nav import modeling_pgt_nav, processor_pgt_nav  # noqa: F401  (register PGT-NAV)
from rivervln.policies.processor import IncrementStats, PolicyProcessor
from rivervln.policies.registry import model_class, processor_class
from rivervln.policies.vint import modeling_vint, processor_vint  # noqa: F401  (register ViNT-style)


def build_policy(cfg: PolicyConfig, stats: IncrementStats) -> nn.Module:
    """The model of ``cfg.kind`` with the processor statistics ``stats`` (from the training data)."""
    return model_class(cfg.kind)(cfg, stats)


def make_processor(cfg: PolicyConfig) -> PolicyProcessor:
    """The processor of ``cfg.kind``: an agent's perception -> the model's inputs for one decision."""
    return processor_class(cfg.kind)(cfg)
