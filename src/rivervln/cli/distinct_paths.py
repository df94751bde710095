"""No command writes two of its outputs to one path, or an output over (or into) one of its inputs.

A command's outputs are its :class:`~rivervln.cli.common.OutPath` options (``--out``, ``render``'s
``--json``); its inputs are every other path it is given (arguments, ``--data``, ``--extra-data``,
``--init``, ``--checkpoint``, ...). Two of them that are one path, however spelled (``./x``, through a
link to its folder, a hard link to the same file), are a :class:`~rivervln.errors.ConfigError` naming
both, before the command runs: otherwise ``render --out X --json X`` would write the boxes over the frame
it has just written, ``render W.json --out W.json`` would replace the world with its picture, and ``train
--data D --out D`` would write a run into the dataset.

An input folder's contents are its inputs too (a dataset, a checkpoint, a bag): an output inside one, or a
hard link to one of its files, is refused the same way (``dataset show D val_0000 --out
D/routes/val_0000/frames.parquet`` would replace the route's frame table with a PNG). ``--runs``, a folder of
checkpoint folders, holds its inputs one level down: an output beside them is allowed, one inside one of
them is not. What a command writes into its input by design (``features D`` into ``D/features/``) is no
output option, so it is not touched by this check.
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


PARENT_INPUTS = {"runs"}  # folders of input folders: their subfolders' contents are the inputs


def _inside(out: Path, folder: Path, parent: bool) -> Path | None:
    """The input folder (``folder``, or with ``parent`` one of its subfolders) that ``out`` lies inside,
    however spelled (a link, a hard link to one of its files); None where it lies in none."""
    if not folder.is_dir():
        return None
    real_out, real_folder = Path(os.path.realpath(out)), Path(os.path.realpath(folder))
    if real_out.is_relative_to(real_folder) and real_out != real_folder:
        if not parent:
            return folder
        sub = real_folder / real_out.relative_to(real_folder).parts[0]
        if sub != real_out and sub.is_dir():
            return folder / sub.name
    try:
        st = os.stat(out)
    except OSError:
        return None
    if st.st_nlink > 1 and not os.path.isdir(out):  # a hard link: look for its other names in the folder
        for dirpath, _, names in os.walk(real_folder):
            for name in names:
                try:
                    other = os.stat(os.path.join(dirpath, name), follow_symlinks=False)
                except OSError:
                    continue
                if (other.st_dev, other.st_ino) == (st.st_dev, st.st_ino):
                    here = Path(dirpath, name)
                    if parent and here.parent == real_folder:
                        continue
                    return here
    return None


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
            within = None if _same(out, path) else _inside(out, path, other.lstrip("-") in PARENT_INPUTS)
            if within is not None:
                raise ConfigError(f"{label} {out} lies inside {other}'s {within}: the command would write into its "
                                  f"input folder's contents; write the output somewhere else")
            if _same(out, path):
                what = "write into its input folder" if path.is_dir() else "write over its input"
                raise ConfigError(f"{other} and {label} both name {path}: the command would {what}; write the "
                                  f"output somewhere else")
