"""GNM-style's registered configuration: early fusion of the context and the goal, which gets neither
the phase nor grounding (paper §IV-B); history, decision interval and six-increment output as PGT-NAV."""

from rivervln.policies.configuration import CONTEXT_ONLY
from rivervln.policies.registry import register_method


@register_method("gnm-style", "GNM-style", row=0)
def gnm_style() -> dict:
    return {"kind": "gnm-style", **CONTEXT_ONLY}
