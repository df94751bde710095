"""Every named error is one line at the command line (issue 34): a message that embeds another tool's
text (a YAML parser's, several lines long) is collapsed where the CLI prints it."""

import click
import pytest
from click.testing import CliRunner

from rivervln.cli import main
from rivervln.cli.common import friendly
from rivervln.errors import ConfigError, WorldFormatError


@pytest.mark.parametrize("message", ["first\nsecond", "a\r\nb\n\n  c", "tab\tand\x0bvt\x0cff\x85nel\u2028ls"])
def test_friendly_prints_any_named_error_on_one_line(message):
    @click.command()
    @friendly
    def cmd():
        raise ConfigError(message)

    res = CliRunner().invoke(cmd, [])
    assert res.exit_code == 1
    text = res.output.rstrip("\n")
    assert len(text.splitlines()) == 1, res.output
    assert text.startswith("Error: ConfigError: ")


def test_a_subclass_error_with_newlines_is_one_line_too():
    @click.command()
    @friendly
    def cmd():
        raise WorldFormatError("w.json:\n  line 3\n  column 1")

    res = CliRunner().invoke(cmd, [])
    assert res.output == "Error: WorldFormatError: w.json: line 3 column 1\n"


def test_import_bag_of_unparseable_metadata_is_one_line(tmp_path):
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "metadata.yaml").write_text("a: [\n  b: {\n")
    res = CliRunner().invoke(main, ["import-bag", str(bag), "--image-topic", "/c", "--odom-topic", "/o",
                                    "--instruction", "Stop.", "--out", str(tmp_path / "o")])
    assert res.exit_code == 1
    assert len(res.output.rstrip("\n").splitlines()) == 1, res.output
    assert res.output.startswith("Error: BagImportError: ")
    assert not (tmp_path / "o").exists()
