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
    "policies/losses.py": {"stop"},  # the name of the stop loss term, L_stop
    "planning/executor.py": {"stop"},  # the decision record's flag: the vessel comes to rest
    "closed_loop/metrics.py": {"collision"},  # the metrics row's Coll
    "evaluation/closed_loop_metrics.py": {"collision"},  # the metrics row's Coll
}


def test_phase_and_outcome_names_are_spelled_only_by_their_owners():
    from rivervln.closed_loop.record import Outcome
    from rivervln.tasks.plan import Phase

    owners = {"tasks/plan.py": {p.value for p in Phase}, "closed_loop/record.py": {o.value for o in Outcome}}
    names = set().union(*owners.values())
    found = {}
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC).as_posix()
        stray = (_string_literals(path) & names) - owners.get(rel, set()) - NOT_A_PHASE_OR_OUTCOME.get(rel, set())
        if stray:
            found[rel] = sorted(stray)
    assert not found, f"use Phase / Outcome instead of these literals: {found}"


def _int_literals(path):
    import ast

    return [(n.value, n.lineno) for n in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
            if isinstance(n, ast.Constant) and type(n.value) is int]


# Sizes with one home each: the backbone's channels, the text embedding, the network's image size.
SIZE_OWNERS = {1280: {"perception/backbone_spec.py"}, 384: {"language/minilm_shape.py"},
               512: {"sensors/camera.py"}, 288: {"sensors/camera.py"}}
NOT_A_SIZE = {
    ("sensors/camera.py", 1280): "the paper's native camera width (NATIVE_SIZE), not the backbone's channels",
    ("language/minilm_shape.py", 512): "MiniLM's position embeddings, not an image width",
}
# Model and record sizes that are small numbers elsewhere (font sizes, mesh segments): no literal in the
# layers that build policies, read their inputs or write the episode record.
MODEL_SIZES = {7: "len(PHASES) or the record's TRACK_COLUMNS", 14: "GROUNDING_DIM"}
MODEL_LAYERS = ("perception/", "policies/", "closed_loop/", "data/torch_dataset.py")


def test_sizes_are_spelled_only_by_their_owners():
    found = []
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC).as_posix()
        for value, line in _int_literals(path):
            if value in SIZE_OWNERS and rel not in SIZE_OWNERS[value] and (rel, value) not in NOT_A_SIZE:
                found.append(f"{rel}:{line} {value} (owner: {sorted(SIZE_OWNERS[value])[0]})")
            if value in MODEL_SIZES and rel.startswith(MODEL_LAYERS):
                found.append(f"{rel}:{line} {value} (use {MODEL_SIZES[value]})")
    assert not found, f"derive these sizes from their owners: {found}"


def test_the_size_owners_hold_the_sizes():
    """The owners the test above names really hold these values (a moved constant moves the test)."""
    from rivervln.language.minilm_shape import TEXT_DIM
    from rivervln.perception.backbone_spec import CHANNELS
    from rivervln.perception.grounding import GROUNDING_DIM
    from rivervln.policies.configuration import PolicyConfig
    from rivervln.sensors.camera import NETWORK_SIZE
    from rivervln.tasks.plan import PHASES

    cfg = PolicyConfig()
    assert (CHANNELS, TEXT_DIM, NETWORK_SIZE, GROUNDING_DIM, len(PHASES)) == (1280, 384, (512, 288), 14, 7)
    assert (cfg.visual_dim, cfg.text_dim, cfg.grounding_dim, cfg.phases) == (CHANNELS, TEXT_DIM, GROUNDING_DIM,
                                                                             len(PHASES))


def test_the_environment_is_read_only_by_the_configs_that_own_it():
    """Settings come in as arguments; os.environ is read by LLMConfig.from_env alone (the CLI calls it)."""
    import ast

    readers = []
    for path in sorted(SRC.rglob("*.py")):
        for n in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(n, ast.Attribute) and n.attr in ("environ", "getenv", "putenv"):
                readers.append(f"{path.relative_to(SRC).as_posix()}:{n.lineno}")
    assert readers and all(r.startswith("language/llm.py:") for r in readers), readers
