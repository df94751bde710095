"""``python -m rivervln`` is the ``rivervln`` command, and its --help's examples name real commands and options."""

import shlex
import subprocess
import sys

import click

from rivervln.cli import main
from rivervln.cli.common import MAIN_EPILOG


def test_python_dash_m_rivervln_runs_the_console_scripts_entry_point():
    proc = subprocess.run([sys.executable, "-m", "rivervln", "--help"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("Usage: python -m rivervln [OPTIONS] COMMAND [ARGS]...")
    listed = [line.split()[0] for line in proc.stdout.partition("Commands:")[2].partition("Examples:")[0].splitlines()
              if line.strip() and line.startswith("  ") and not line.startswith("   ")]
    assert listed == sorted(main.commands), "the same group's commands"
    assert "Examples:" in proc.stdout and "rivervln export-mcap" in proc.stdout
    proc = subprocess.run([sys.executable, "-m", "rivervln", "no-such-command"], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2 and "No such command" in proc.stderr


def _examples() -> list[list[str]]:
    lines, joined = [line.strip() for line in MAIN_EPILOG.splitlines()], []
    for line in lines:
        if joined and joined[-1].endswith("\\"):
            joined[-1] = joined[-1][:-1] + " " + line
        elif line.startswith("rivervln "):
            joined.append(line)
    return [shlex.split(line.split("  ")[0] if '"' not in line else line) for line in joined]


def test_the_help_examples_name_commands_and_options_that_exist():
    examples = _examples()
    assert len(examples) >= 6
    for words in examples:
        command, rest = main, words[1:]
        while isinstance(command, click.Group):
            assert rest and rest[0] in command.commands, f"{words}: no command {rest[:1]}"
            command, rest = command.commands[rest[0]], rest[1:]
        options = {o for p in command.params for o in p.opts}
        given = [w for w in rest if w.startswith("--")]
        assert set(given) <= options, f"{words}: {sorted(set(given) - options)} are not options"
        required = {p.opts[0] for p in command.params if p.required and isinstance(p, click.Option)}
        assert required <= set(given), f"{words} lacks {sorted(required - set(given))}"
