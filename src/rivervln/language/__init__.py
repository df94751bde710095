"""Language: instruction → phase plan (rules by default, an LLM when configured), and the text encoder."""

from __future__ import annotations

from typing import TYPE_CHECKING

from rivervln.language.rules import IgnoredWords, UnreadableInstruction, read_plan
from rivervln.tasks.plan import PhasePlan

if TYPE_CHECKING:
    from rivervln.language.llm import LLMConfig


def decompose(text: str, backend: str = "rules", llm: LLMConfig | None = None, **options) -> PhasePlan:
    """Decompose an instruction into its phase plan (docs/architecture.md, Contracts).

    ``backend="rules"`` is the deterministic rule decomposer; ``backend="llm"`` asks an
    OpenAI-compatible chat endpoint (see :mod:`rivervln.language.llm`) and falls back to the rules.
    ``llm`` is its :class:`~rivervln.language.llm.LLMConfig` (the CLI reads it from the environment
    once); without one, ``LLMConfig.from_env()`` reads the ``RIVERVLN_LLM_*`` variables. ``options``
    override the config's fields (``timeout_s=...``).
    """
    if backend == "rules":
        return read_plan(text)
    if backend == "llm":
        from dataclasses import replace

        from rivervln.language.llm import LLMConfig, LLMDecomposer

        config = LLMConfig.from_env(**options) if llm is None else replace(llm, **options)
        return LLMDecomposer(config).decompose(text)
    raise ValueError(f"unknown decomposer backend {backend!r}; choose 'rules' or 'llm'")


__all__ = ["IgnoredWords", "PhasePlan", "UnreadableInstruction", "decompose", "read_plan"]
