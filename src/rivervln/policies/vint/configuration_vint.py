"""ViNT-style's registered configuration: a Transformer over frame tokens and a goal token, which gets
neither the phase nor grounding (paper §IV-B); history, decision interval and output as PGT-NAV."""

from rivervln.policies.configuration import CONTEXT_ONLY
from rivervln.policies.registry import register_method


@register_method("vint-style", "ViNT-style", row=1)
def vint_style() -> dict:
    return {"kind": "vint-style", **CONTEXT_ONLY}
