"""PGT-NAV's registered configurations: the full model and the paper's three ablations (Table III).

The presets are overrides of :class:`~rivervln.policies.configuration.PolicyConfig`, whose defaults
are PGT-NAV's (H = 20, 3-layer Transformer, 256-d, 4 heads): an ablation switches off one token of
the same model (E_s(z_t), E_g(G_t)) or its temporal context (H = 1).
"""

from rivervln.policies.registry import register_method


@register_method("no-phase", "w/o Phase", row=2)
def no_phase() -> dict:
    return {"use_phase": False}


@register_method("no-temporal", "w/o Temporal", row=3, phase_aware=True)
def no_temporal() -> dict:
    return {"history": 1}


@register_method("no-grounding", "w/o Grounding", row=4, phase_aware=True)
def no_grounding() -> dict:
    return {"use_grounding": False}


@register_method("pgt-nav", "PGT-NAV", row=5, phase_aware=True)
def pgt_nav() -> dict:
    return {}
