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
