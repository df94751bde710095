"""No command writes two of its outputs to one path, or an output over (or into) one of its inputs.

A command's outputs are its :class:`~rivervln.cli.common.OutPath` options (``--out``, ``render``'s
``--json``); its inputs are every other path it is given (arguments, ``--data``, ``--extra-data``,
``--init``, ``--checkpoint``, ...). Two of them that are one path, however spelled (``./x``, through a
link to its folder, a hard link to the same file), are a :class:`~rivervln.errors.ConfigError` naming
both, before the command runs: ``render --out X --json X`` wrote the boxes over the frame it had just
written, ``render W.json --out W.json`` replaced the world with its picture, and ``train --data D --out
D`` wrote a run into the dataset.
"""

from __future__ import annotations

import os
from pathlib import Path

import click

from rivervln.errors import ConfigError


def _same(a: Path, b: Path) -> bool:
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)  # a hard link (both exist)
    except OSError:
        return False


def _label(param: click.Parameter) -> str:
    return param.opts[0] if isinstance(param, click.Option) else param.human_readable_name


def check_distinct_paths(ctx: click.Context | None, values: dict, output_type: type) -> None:
    """Refuse (:class:`ConfigError`) two outputs of the command of ``ctx`` that are one path, and an output
    that is one of its inputs; ``values`` are the command's parameters by name, ``output_type`` the
    parameter type of its outputs."""
    if ctx is None:
        return
    outputs, inputs = [], []
    for param in ctx.command.params:
        value = values.get(param.name)
        paths = value if isinstance(value, (tuple, list)) else (value,)
        for path in paths:
            if isinstance(path, Path):
                (outputs if isinstance(param.type, output_type) else inputs).append((_label(param), path))
    for i, (label, out) in enumerate(outputs):
        for other, path in outputs[i + 1:]:
            if _same(out, path):
                raise ConfigError(f"{label} and {other} both name {path}: one output would replace the other; give "
                                  "each its own path")
        for other, path in inputs:
            if _same(out, path):
                what = "write into its input folder" if path.is_dir() else "write over its input"
                raise ConfigError(f"{other} and {label} both name {path}: the command would {what}; write the "
                                  f"output somewhere else")
