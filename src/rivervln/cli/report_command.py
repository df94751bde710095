"""``rivervln report RUN --out report.html``: an evaluation folder as one self-contained HTML page."""

from __future__ import annotations

from pathlib import Path

import click

from rivervln.cli.common import OutPath, friendly


@click.command("report")
@click.argument("run", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--out", "out", type=OutPath(dir_okay=False, path_type=Path), required=True,
              help="Where to write the HTML page (outside RUN, which is the command's input).")
@friendly
def report(run: Path, out: Path) -> None:
    """One self-contained HTML page of an `eval closed-loop` folder RUN: SR per task and method with Wilson
    95 % intervals, failure reasons per method, each episode's phase timeline and its map (docs/closed_loop.md)."""
    from rivervln.evaluation.report import write_report

    click.echo(write_report(run, out).line())


REPORT_COMMANDS = (report,)
