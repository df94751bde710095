"""What every ``rivervln`` command shares."""

from __future__ import annotations

import functools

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
