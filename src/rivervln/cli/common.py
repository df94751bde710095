"""What every ``rivervln`` command shares."""

from __future__ import annotations

import functools
import shutil
from pathlib import Path

import click

from rivervln.errors import RiverVLNError


def friendly(fn):
    """Turn rivervln's named errors into a clean one-line CLI error (exit code 1)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except RiverVLNError as exc:
            raise click.ClickException(f"{type(exc).__name__}: {exc}") from exc

    return wrapper


def end_progress_bars() -> None:
    """Close every progress bar a failed or interrupted command left open, so that the message after it
    starts on a line of its own instead of on the bar's."""
    from tqdm import tqdm

    for bar in list(getattr(tqdm, "_instances", ())):
        bar.close()


def removes_empty_out(fn):
    """A command whose ``out`` folder it created is removed again when the command fails before writing
    any file into it (a failed train or closed-loop run leaves no empty folders behind; a folder that
    was there before, or holds results, is kept)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        out = kwargs.get("out")
        created = out is not None and not Path(out).exists()
        try:
            return fn(*args, **kwargs)
        except BaseException:
            if created and Path(out).is_dir() and not any(p.is_file() for p in Path(out).rglob("*")):
                shutil.rmtree(out)
            raise

    return wrapper
