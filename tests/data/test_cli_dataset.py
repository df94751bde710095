from click.testing import CliRunner

from rivervln.cli import main


def test_dataset_stats_and_show(tiny, tmp_path):
    runner = CliRunner()
    res = runner.invoke(main, ["dataset", "stats", str(tiny)])
    assert res.exit_code == 0, res.output
    assert "| Total | 5 |" in res.output and "Grounding boxes" in res.output
    out = tmp_path / "route.png"
    res = runner.invoke(main, ["dataset", "show", str(tiny), "train_0001", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert out.read_bytes()[:4] == b"\x89PNG" and out.stat().st_size > 50_000
    res = runner.invoke(main, ["dataset", "show", str(tiny), "nope_0000", "--out", str(out)])
    assert res.exit_code != 0 and "no route" in res.output
    res = runner.invoke(main, ["dataset", "stats", str(tmp_path)])
    assert res.exit_code == 1 and "DatasetFormatError" in res.output


def test_eval_language_table(tiny):
    res = CliRunner().invoke(main, ["eval", "language", str(tiny), "--split", "val"])
    assert res.exit_code == 0, res.output
    assert "| val (4 instr." in res.output and "G-Acc" in res.output
    row = [line for line in res.output.splitlines() if line.startswith("| val")][0]
    assert row.split("|")[2].strip() == "1.000", "the grammar's own instructions decompose exactly"
    res = CliRunner().invoke(main, ["eval", "language", str(tiny), "--split", "val", "--diagnostics"])
    assert res.exit_code == 0, res.output
    assert "| true \\ manager |" in res.output and "| transition / target | n | median lag |" in res.output
