"""The architecture's rules that a linter does not check: small files. (The layer contract is
`lint-imports` against pyproject.toml, run by scripts/test.sh; docs/architecture.md.)"""
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "rivervln"
MAX_LINES = 400


def test_source_files_stay_small():
    long = {str(p.relative_to(SRC)): n for p in sorted(SRC.rglob("*.py"))
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > MAX_LINES}
    assert not long, f"files over {MAX_LINES} lines (split them): {long}"


def test_the_layer_contract_names_every_top_level_module():
    import tomllib

    contract = tomllib.loads((SRC.parents[1] / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"][0]
    named = {m.split(".")[1] for m in contract["layers"]}
    present = {p.stem if p.is_file() else p.name for p in SRC.iterdir()
               if (p.suffix == ".py" and p.stem not in ("__init__", "__main__")) or (p / "__init__.py").exists()}
    assert present <= named, f"modules outside the layer contract: {sorted(present - named)}"


def _string_literals(path):
    import ast

    return {n.value for n in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
            if isinstance(n, ast.Constant) and isinstance(n.value, str)}


# The same spellings where they mean something else, each with its reason.
NOT_A_PHASE_OR_OUTCOME = {
    "language/vocabulary.py": {"approach", "pass", "stop", "stopped"},  # English words of instructions
    "tasks/lexicon.py": {"stop"},  # an English word of the instruction grammar
    "navigation/losses.py": {"stop"},  # the name of the stop loss term, L_stop
    "planning/executor.py": {"stop"},  # the decision record's flag: the vessel comes to rest
    "evaluation/closed_loop_metrics.py": {"collision"},  # the metrics row's Coll
}


def test_phase_and_outcome_names_are_spelled_only_by_their_owners():
    from rivervln.closed_loop.metrics import Outcome
    from rivervln.tasks.plan import Phase

    owners = {"tasks/plan.py": {p.value for p in Phase}, "closed_loop/metrics.py": {o.value for o in Outcome}}
    names = set().union(*owners.values())
    found = {}
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC).as_posix()
        stray = (_string_literals(path) & names) - owners.get(rel, set()) - NOT_A_PHASE_OR_OUTCOME.get(rel, set())
        if stray:
            found[rel] = sorted(stray)
    assert not found, f"use Phase / Outcome instead of these literals: {found}"
