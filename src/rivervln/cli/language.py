"""``rivervln decompose``, ``eval language`` and ``eval instructions``: the language commands."""

from __future__ import annotations

from pathlib import Path

import click

from rivervln.cli.common import SEED, FiniteRange, friendly
from rivervln.tasks.splits import SPLITS, TEST_UNSEEN, VAL


@click.command("decompose")
@click.argument("instruction")
@click.option("--backend", type=click.Choice(["rules", "llm"]), default="rules", show_default=True,
              help="rules: deterministic; llm: an OpenAI-compatible endpoint (RIVERVLN_LLM_*), else the rules.")
@friendly
def decompose_cmd(instruction: str, backend: str) -> None:
    """Print an instruction's phase plan as JSON (docs/architecture.md, Contracts)."""
    import warnings

    from rivervln.language import decompose
    from rivervln.language.llm import LLMConfig

    llm = LLMConfig.from_env() if backend == "llm" else None  # the environment, read once here (ConfigError)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            plan = decompose(instruction, backend=backend, llm=llm)  # UnreadableInstruction: one line
        finally:
            for w in caught:
                click.echo(f"warning: {w.message}", err=True)
    click.echo(plan.to_json(indent=1))


@click.command("language")
@click.argument("root", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--split", "splits", multiple=True, type=click.Choice(SPLITS),
              default=(VAL, TEST_UNSEEN), show_default=True, help="Split(s) to evaluate.")
@click.option("--noise", type=FiniteRange(0.0, 10.0), default=1.0, show_default=True,
              help="Simulated detector noise scale.")
@click.option("--seed", type=SEED, default=0, show_default=True)
@click.option("--diagnostics/--no-diagnostics", default=False, show_default=True,
              help="Also print, per split, the confusion of true and managed phases and each transition's lag.")
@friendly
def eval_language(root: Path, splits: tuple[str, ...], noise: float, seed: int, diagnostics: bool) -> None:
    """Decomposition exact-match, phase-manager P-Acc and grounding G-Acc, as a Markdown table."""
    from rivervln.evaluation.language_eval import evaluate_language, language_markdown
    from rivervln.evaluation.phase_diagnostics import confusion_markdown, lag_markdown
    from rivervln.sensors import DetectorConfig

    results = [evaluate_language(root, s, DetectorConfig(noise=noise), seed=seed) for s in splits]
    click.echo(language_markdown(results))
    if diagnostics:
        for r in results:
            click.echo(f"\n{r['split']}: frames by true phase (rows) and the manager's (columns)\n")
            click.echo(confusion_markdown(r))
            click.echo(f"\n{r['split']}: lag of each transition (frames of ~1 m; negative: early)\n")
            click.echo(lag_markdown(r))
    for r in results:
        if r["unreadable"]:
            click.echo(f"{r['split']}: {len(r['unreadable'])} unreadable, e.g. {r['unreadable'][0]!r}")


@click.command("instructions")
@click.argument("path", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--misses/--no-misses", default=False, show_default=True, help="Also print every line read wrong.")
@friendly
def eval_instructions(path: Path, misses: bool) -> None:
    """Exact-match of the rule decomposer on a JSON Lines file of instructions with expected goals
    (tests/language/data/handwritten_*.jsonl; the format is in evaluation/instruction_set_eval.py)."""
    from rivervln.evaluation.instruction_set_eval import (
        evaluate_instruction_set,
        instruction_set_markdown,
        instruction_set_misses,
    )

    result = evaluate_instruction_set(path)
    click.echo(instruction_set_markdown(result))
    if misses:
        for text in instruction_set_misses(result):  # each quoted short (a long instruction: its start)
            click.echo(text)


LANGUAGE_COMMANDS = (decompose_cmd,)
EVAL_LANGUAGE_COMMANDS = (eval_language, eval_instructions)
