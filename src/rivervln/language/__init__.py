"""Language: instruction → phase plan (rules by default, an LLM when configured), and the text encoder."""

from rivervln.language.rules import IgnoredWords, UnreadableInstruction, read_plan
from rivervln.tasks.plan import PhasePlan


def decompose(text: str, backend: str = "rules", **options) -> PhasePlan:
    """Decompose an instruction into its phase plan (docs/architecture.md, Contracts).

    ``backend="rules"`` is the deterministic rule decomposer; ``backend="llm"`` asks an
    OpenAI-compatible chat endpoint (see :mod:`rivervln.language.llm`) and falls back to the rules.
    """
    if backend == "rules":
        return read_plan(text)
    if backend == "llm":
        from rivervln.language.llm import LLMDecomposer

        return LLMDecomposer.from_env(**options).decompose(text)
    raise ValueError(f"unknown decomposer backend {backend!r}; choose 'rules' or 'llm'")


__all__ = ["IgnoredWords", "PhasePlan", "UnreadableInstruction", "decompose", "read_plan"]
