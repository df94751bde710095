"""scripts/ship_checkpoints.py ships, per method, the best/ of its ledger run with the highest selection SR
(ties: the lower seed), byte for byte, and writes the model card from the runs' logs."""
import importlib.util
import json
from pathlib import Path

import pytest
from checkpoint_helpers import save_tiny

from rivervln.evaluation.offline import PAPER_TABLE_I
from rivervln.policies import checkpoint

ROOT = Path(__file__).resolve().parents[2]


def _script():
    spec = importlib.util.spec_from_file_location("ship_checkpoints", ROOT / "scripts" / "ship_checkpoints.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _run(root: Path, name: str, method: str, seed: int, srs: tuple[float, float]) -> Path:
    """A finished DAgger folder: dagger.json with rounds 0 and 1 of selection SR ``srs``, best/ a tiny model."""
    folder = root / name
    best = folder / "best"
    save_tiny(best, method, seed)
    (best / "metrics.csv").write_text("epoch,train_loss\n1,1.0\n")
    rounds = [{"round": 0, "beta": None, "best_epoch": 2, "val_sr": srs[0], "seconds": 60.0,
               "data": [str(root.parent / "paper"), "/elsewhere/ds"]},
              {"round": 1, "beta": 0.5, "routes": 3, "frames": 1200, "success": 0.5, "best_epoch": 1,
               "val_sr": srs[1], "seconds": 120.0}]
    (folder / "dagger.json").write_text(json.dumps({"inputs": {"method": method, "seed": seed}, "rounds": rounds}))
    return folder


def _ship(monkeypatch, dg: Path, out: Path, *extra: str, commit: str = "abcdef0123"):
    monkeypatch.setattr("sys.argv", ["ship", "--dagger", str(dg), "--out", str(out), "--commit", commit, *extra])
    _script().main()


def test_each_method_ships_its_best_run_byte_for_byte_and_the_card_says_so(tmp_path, monkeypatch):
    dg, out = tmp_path / "dg", tmp_path / "shipped"
    for m in PAPER_TABLE_I:
        if m != "pgt-nav":
            _run(dg, m, m, 0, (0.2, 0.3))
    _run(dg, "pgt-nav-s0", "pgt-nav", 0, (0.5, 0.7))
    picked = _run(dg, "pgt-nav-s1", "pgt-nav", 1, (0.8, 0.6))
    _ship(monkeypatch, dg, out)
    table = tmp_path / "t1.json"
    table.write_text(json.dumps({"pgt-nav": {"teacher_ade": 0.1, "anchor_yaw_err": 1.0, "rec_ade": 5.0,
                                             "rec_fde": 9.0, "exec_yaw_err": 3.0}}))
    _ship(monkeypatch, dg, out, "--table1", str(table))
    for name in ("config.json", "metrics.csv", checkpoint.WEIGHTS_FILE):
        assert (out / "pgt-nav" / name).read_bytes() == (picked / "best" / name).read_bytes()
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == sorted(PAPER_TABLE_I)
    card = (out / "README.md").read_text()
    assert "| pgt-nav-s1 | abcdef0 | 0 | – | – | 2 | 0.800 **shipped** | 1.0 min |" in card
    assert "| pgt-nav-s0 | abcdef0 | 1 | 0.5 | 3 (1,200, 0.50) | 1 | 0.700 | 2.0 min |" in card
    assert "| PGT-NAV | 0.100 / 0.086 |" in card and "bash scripts/retrain_all.sh WORK" in card
    assert "| GNM-style | – / 0.070 |" in card, "a row only for the weights it measured"
    assert "Not yet retrained" not in card


def test_the_recipe_may_run_a_few_methods_at_a_time(tmp_path, monkeypatch):
    out = tmp_path / "shipped"
    older = save_tiny(out / "vint-style", "vint-style", 7)
    before = (older / checkpoint.WEIGHTS_FILE).read_bytes()
    first = _run(tmp_path / "dg1", "pgt-nav-s1", "pgt-nav", 1, (0.5, 0.8))
    _run(tmp_path / "dg1", "gnm-style", "gnm-style", 0, (0.1, 0.2))
    _ship(monkeypatch, tmp_path / "dg1", out)
    card = (out / "README.md").read_text()
    assert "Not yet retrained with the recipe: ViNT-style, w/o Phase" in card
    assert (older / checkpoint.WEIGHTS_FILE).read_bytes() == before, "a method without a run keeps its model"
    _run(tmp_path / "dg2", "pgt-nav-s0", "pgt-nav", 0, (0.6, 0.7))  # a later session: s1 is gone, s0 is worse
    _ship(monkeypatch, tmp_path / "dg2", out)
    shipped = (out / "pgt-nav" / checkpoint.WEIGHTS_FILE).read_bytes()
    assert shipped == (first / "best" / checkpoint.WEIGHTS_FILE).read_bytes()
    card = (out / "README.md").read_text()
    assert "| pgt-nav-s1 | abcdef0 | 1 | 0.5 | 3 (1,200, 0.50) | 1 | 0.800 **shipped** |" in card
    assert "| pgt-nav-s0 | abcdef0 | 1 | 0.5 | 3 (1,200, 0.50) | 1 | 0.700 | 2.0 min |" in card
    ledger = json.loads((out / "recipe_runs.json").read_text())
    assert set(ledger["runs"]) == {"pgt-nav-s0", "pgt-nav-s1", "gnm-style"}
    assert ledger["runs"]["gnm-style"]["rounds"][0]["data"] == ["paper", "ds"], "no absolute path is shipped"
    better = _run(tmp_path / "dg3", "pgt-nav-s0", "pgt-nav", 0, (0.6, 0.9))
    _ship(monkeypatch, tmp_path / "dg3", out)
    assert (out / "pgt-nav" / checkpoint.WEIGHTS_FILE).read_bytes() == (better / "best" / checkpoint.WEIGHTS_FILE
                                                                         ).read_bytes()


def test_a_run_shipped_again_from_a_later_checkout_keeps_the_commit_it_was_made_from(tmp_path, monkeypatch):
    out, dg = tmp_path / "shipped", tmp_path / "dg"
    first = _run(dg, "pgt-nav-s1", "pgt-nav", 1, (0.5, 0.8))
    _ship(monkeypatch, dg, out, commit="abcdef0123")
    _run(dg, "vint-style", "vint-style", 0, (0.1, 0.2))  # the next session: s1 still in WORK/dg beside the new run
    _ship(monkeypatch, dg, out, commit="1234567890")
    runs = json.loads((out / "recipe_runs.json").read_text())["runs"]
    assert runs["pgt-nav-s1"]["commit"] == "abcdef0123" and runs["vint-style"]["commit"] == "1234567890"
    save_tiny(first / "best", "pgt-nav", 5)  # the run made again: other weights, so the new commit is its
    _ship(monkeypatch, dg, out, commit="fedcba9876")
    runs = json.loads((out / "recipe_runs.json").read_text())["runs"]
    assert runs["pgt-nav-s1"]["commit"] == "fedcba9876" and runs["vint-style"]["commit"] == "1234567890"


def test_a_pick_whose_weights_are_nowhere_or_a_misnamed_run_is_refused_before_anything_is_shipped(
        tmp_path, monkeypatch):
    out = tmp_path / "shipped"
    _run(tmp_path / "dg1", "pgt-nav", "pgt-nav", 0, (0.5, 0.8))
    _ship(monkeypatch, tmp_path / "dg1", out)
    save_tiny(out / "pgt-nav", "pgt-nav", 9)  # the shipped folder replaced by other weights
    _run(tmp_path / "dg2", "gnm-style", "gnm-style", 0, (0.1, 0.2))
    with pytest.raises(SystemExit, match="its pick pgt-nav .*does not hold its weights"):
        _ship(monkeypatch, tmp_path / "dg2", out)
    assert not (out / "gnm-style").exists(), "nothing is shipped when a pick cannot be"
    dg = tmp_path / "dg3"
    _run(dg, "gnm-style", "gnm-style", 0, (0.1, 0.2))
    _run(dg, "ablation", "no-phase", 0, (0.1, 0.2))
    with pytest.raises(SystemExit, match="must be named no-phase"):
        _ship(monkeypatch, dg, tmp_path / "o")
    assert not (tmp_path / "o").exists(), "nothing is shipped when a run is misnamed"
