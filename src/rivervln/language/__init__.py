"""Language: instruction → phase plan (rules by default, an LLM when configured), and the text encoder."""

from __future__ import annotations

from typing import TYPE_CHECKING

from rivervln.errors import ConfigError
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
    override the config's fields (``timeout_s=...``). A setting that is unknown, of another type or out
    of range (an API key with a line break in it, a backend of another name) is a
    :class:`~rivervln.errors.ConfigError`, before any request.
    """
    if backend == "rules":
        return read_plan(text)
    if backend == "llm":
        from rivervln.language.llm import LLMConfig, LLMDecomposer

        if llm is not None and not isinstance(llm, LLMConfig):
            raise ConfigError(f"llm must be an LLMConfig, got {type(llm).__name__}")
        config = LLMConfig.from_env(**options) if llm is None else llm.with_options(**options)
        return LLMDecomposer(config).decompose(text)
    raise ConfigError(f"unknown decomposer backend {str(backend)[:40]!r}; choose 'rules' or 'llm'")


__all__ = ["IgnoredWords", "PhasePlan", "UnreadableInstruction", "decompose", "read_plan"]
