"""The architecture's rules that a linter does not check: small files, and one home for each name, size
and setting (a literal elsewhere fails). (The layer contract is `lint-imports` against pyproject.toml,
run by scripts/test.sh; docs/architecture.md.)"""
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
    "evaluation/failure_reasons.py": {"collision"},  # the report's failure reason: any contact (Coll)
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


def _bindings(tree):
    """(name, value node) of every name a value is bound to: assignments, dataclass fields, keyword
    arguments and parameter defaults."""
    import ast

    for n in ast.walk(tree):
        if isinstance(n, ast.Assign):
            yield from ((t.id, n.value) for t in n.targets if isinstance(t, ast.Name))
        elif isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name) and n.value is not None:
            yield n.target.id, n.value
        elif isinstance(n, ast.keyword) and n.arg:
            yield n.arg, n.value
        elif isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)):
            a = n.args
            positional = a.posonlyargs + a.args
            yield from ((p.arg, d) for p, d in zip(positional[len(positional) - len(a.defaults):], a.defaults,
                                                           strict=True))
            yield from ((p.arg, d) for p, d in zip(a.kwonlyargs, a.kw_defaults, strict=True) if d is not None)


def _number(node):
    import ast

    if isinstance(node, ast.Constant) and type(node.value) in (int, float):
        return node.value
    return None


# The policy's output length and input history, one constant each: in the lowest layer that needs them.
SEQUENCE_OWNERS = {"HORIZON": "tasks/intent.py", "HISTORY": "tasks/intent.py"}
# Where a bare 6 or 20 would be the horizon or the history: the policies and the agents and env around them.
SEQUENCE_LAYERS = ("policies/", "closed_loop/agent.py", "closed_loop/env.py", "closed_loop/policy_agent.py")
NOT_A_SEQUENCE: dict[tuple[str, int], str] = {}  # (file, value) -> why it is neither


def test_horizon_and_history_are_spelled_only_by_their_owners():
    import ast

    found = []
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC).as_posix()
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for name, value in _bindings(tree):
            if type(_number(value)) is not int:
                continue
            if name in ("horizon", "history"):
                found.append(f"{rel}:{value.lineno} {name}={value.value} (use {name.upper()})")
            elif name in SEQUENCE_OWNERS and rel != SEQUENCE_OWNERS[name]:
                found.append(f"{rel}:{value.lineno} {name} = {value.value} (import it from {SEQUENCE_OWNERS[name]})")
        if rel.startswith(SEQUENCE_LAYERS):
            found += [f"{rel}:{line} {v} (HORIZON or HISTORY)" for v, line in _int_literals(path)
                      if v in (6, 20) and (rel, v) not in NOT_A_SEQUENCE]
    assert not found, f"the horizon and the history have one home each: {found}"


# Split names: the same spellings where they mean something else, each with its reason.
NOT_A_SPLIT = {
    "policies/run_inputs.py": {"train"},  # the run inputs' key of the training config
    "policies/checkpoint.py": {"train"},  # the checkpoint meta's key of the training config
    "policies/training.py": {"train"},  # that key, and the name of the operation holding OUT's lock
    "evaluation/dagger.py": {"train"},  # the DAgger inputs' key of the training config
    "cli/learning.py": {"train"},  # the `rivervln train` command
}
SCALE_OWNER = "data/builder.py"
NOT_A_SCALE = {
    "policies/training.py": {"paper"},  # TrainConfig's "paper" recipe
    "cli/learning.py": {"paper"},  # --config's choice of that recipe
    "evaluation/closed_loop_tables.py": {"paper"},  # the paper's reported numbers beside ours
    "language/tagging.py": {"small"},  # an English adjective of instructions
}


def test_split_and_scale_names_are_spelled_only_by_their_owners():
    from rivervln.data.builder import SCALES
    from rivervln.tasks.splits import SPLITS

    owners = {"tasks/splits.py": set(SPLITS), SCALE_OWNER: set(SCALES)}
    found = {}
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC).as_posix()
        strings = _string_literals(path)
        stray = ((strings & set(SPLITS)) - owners.get(rel, set()) - NOT_A_SPLIT.get(rel, set())) | (
            (strings & set(SCALES)) - owners.get(rel, set()) - NOT_A_SCALE.get(rel, set()))
        if stray:
            found[rel] = sorted(stray)
    assert not found, f"use tasks.splits' TRAIN / VAL / TEST_UNSEEN and data.builder's *_SCALE: {found}"


# Speeds (m/s) and decelerations (m/s^2) with one home each; a number bound to a name of their kind
# anywhere else (or twice in its home) restates one of them.
SPEED_HOMES = {2.0: {"vessel/control.py"},  # EXPERT_SPEED, the controller's default cap
               1.5: {"closed_loop/runner.py"}}  # CLOSED_LOOP_SPEED
DECEL_HOMES = {0.3: {"vessel/control.py",  # EXPERT_DECEL, the controller's default
                     "planning/shield.py"},  # REACH_DECEL, the shield's reach bound (another quantity)
               0.5: {"planning/executor.py"}}  # STOP_DECEL, the closed loop's planned deceleration


def test_speeds_and_decelerations_are_spelled_only_by_their_homes():
    import ast
    import re

    found, seen = [], {}
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC).as_posix()
        for name, value in _bindings(ast.parse(path.read_text(encoding="utf-8"))):
            number = _number(value)
            if re.search(r"speed|cruise", name, re.I):
                kind, homes = "speed", SPEED_HOMES.get(number)
            elif re.search(r"decel", name, re.I) or name == "brake":
                kind, homes = "deceleration", DECEL_HOMES.get(number)
            else:
                continue
            if homes is None:
                continue
            where = f"{rel}:{value.lineno} {name} = {number}"
            if rel not in homes:
                found.append(f"{where} (its home: {sorted(homes)})")
            elif seen.setdefault((rel, kind, number), where) != where:
                found.append(f"{where} (restates {seen[(rel, kind, number)]})")
    assert not found, f"import these speeds and decelerations from their homes: {found}"


def test_the_setting_owners_hold_the_settings():
    """The homes the tests above name really hold these values, and the configs take them from there."""
    import inspect
    import math

    from rivervln.closed_loop import runner
    from rivervln.closed_loop.env import RiverVLNEnv
    from rivervln.data.builder import PAPER_SCALE, SCALES, SMALL_SCALE, TINY_SCALE
    from rivervln.data.format import SPLITS as FORMAT_SPLITS
    from rivervln.data.torch_dataset import RiverVLNSamples
    from rivervln.perception.phase_manager import PhaseManagerConfig
    from rivervln.perception.ranging import CAMERA, FY_PER_HEIGHT
    from rivervln.planning.executor import STOP_DECEL, Executor
    from rivervln.planning.shield import REACH_DECEL, ShieldConfig
    from rivervln.policies.configuration import PolicyConfig
    from rivervln.policies.feature_samples import FeatureSamples
    from rivervln.policies.processor import SPEED_SCALE
    from rivervln.tasks import expert, oracle
    from rivervln.tasks.intent import HISTORY, HORIZON, ReferenceIntent
    from rivervln.tasks.lexicon import LEXICONS
    from rivervln.tasks.splits import SPLITS, TEST_UNSEEN, TRAIN, VAL
    from rivervln.vessel.control import EXPERT_DECEL, EXPERT_SPEED, ControllerConfig

    def default(fn, name):
        return inspect.signature(fn).parameters[name].default

    cfg = PolicyConfig()
    assert (cfg.horizon, cfg.history) == (HORIZON, HISTORY) == (6, 20)
    assert default(ReferenceIntent, "horizon") == HORIZON
    assert default(RiverVLNSamples, "history") == default(FeatureSamples, "history") == HISTORY
    assert (default(RiverVLNEnv, "split"), default(RiverVLNEnv, "scale")) == (VAL, PAPER_SCALE)
    assert SPLITS == FORMAT_SPLITS == (TRAIN, VAL, TEST_UNSEEN) == ("train", "val", "test-unseen")
    assert set(LEXICONS) == {TRAIN, TEST_UNSEEN}
    assert (TINY_SCALE, SMALL_SCALE, PAPER_SCALE) == tuple(SCALES) == ("tiny", "small", "paper")
    assert ControllerConfig().max_speed == EXPERT_SPEED == expert.EXPERT_SPEED == SPEED_SCALE == 2.0
    assert ControllerConfig().decel == EXPERT_DECEL == 0.3
    assert runner.ClosedLoopConfig().max_speed == runner.CLOSED_LOOP_SPEED == 1.5
    assert default(Executor, "decel") == runner.STOP_DECEL == STOP_DECEL == 0.5
    assert ShieldConfig().brake == REACH_DECEL == 0.3
    manager = PhaseManagerConfig()
    assert (manager.search_area, manager.stop_near_ahead) == (oracle.VISIBLE_FRACTION, oracle.STOP_ZONE)
    assert FY_PER_HEIGHT == 0.5 / math.tan(math.radians(30.0)) and CAMERA.vfov_deg == 60.0
