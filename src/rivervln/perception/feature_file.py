"""One cached feature file (``features/<backbone>/<route id>.npy``), checked by its header before it is read.

Inside its dataset's folder, as the dataset's own files are (a link, of the file or of a folder above
it, that leads out of the dataset is refused, unfollowed: an image or a route's table linked out is
refused so too), a regular file (a FIFO there blocked ``eval offline`` for ever; a device would be read without end),
a ``.npy`` array (an ``.npz`` or any other file under the name is named, not a traceback), of version
1.0 or 2.0, its header at most ``MAX_HEADER_BYTES``, floats (16, 32 or 64 bits, no fields, no objects:
nothing is ever unpickled) in C order, of shape frames x the backbone's width, and exactly as long as
its header says: so a header that claims a huge shape is refused before anything is allocated, and
what is read is bounded by the file's real size. Then every number must be finite.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

import numpy as np
from numpy.lib import format as npy

from rivervln.data import DatasetFormatError
from rivervln.utils.bounded_read import file_kind

MAX_HEADER_BYTES = 10_000  # numpy's own default bound (a feature file's header is about 128 bytes)
FLOAT_SIZES = (2, 4, 8)  # float16 (what the cache writes), float32, float64


def recache_hint(root, backbone_name: str) -> str:
    """What to do about a feature file that is missing or damaged."""
    return f"run `rivervln features {root} --backbone {backbone_name}` to cache it again"


def leaves_dataset(path: Path, dataset: Path) -> str | None:
    """Why ``path`` (a file of the dataset ``dataset``'s feature cache) is not read: it, or a folder
    above it, is a link that leads out of the dataset's folder (or no path at all: a NUL, a loop of
    links); None where it stays inside."""
    try:
        base, real = Path(dataset).resolve(), Path(path).resolve()
    except (ValueError, RuntimeError, OSError) as exc:  # a NUL in the name; a loop of links (RuntimeError)
        return f"the feature file is no usable path ({exc})"
    if real.is_relative_to(base):
        return None
    link = "a link to" if Path(path).is_symlink() else "in a linked folder, at"
    return (f"the feature file is {link} {real}, out of the dataset folder {base}: cached features are read only "
            "from inside the dataset (never through a link out of it)")


def read_feature_file(path: Path, rows: int | None, width: int | None, backbone_name: str, fix: str,
                      dataset: Path | None = None) -> np.ndarray:
    """The (rows, width) features in ``path`` (``rows`` or ``width`` None: not checked), validated by their
    header before the data is read; anything else is a :class:`DatasetFormatError` naming ``path``, what
    is wrong with it and ``fix`` (what to do). With ``dataset`` (its dataset's folder), a file that leads
    out of it (:func:`leaves_dataset`) is refused before it is looked at."""
    def bad(problem: str) -> DatasetFormatError:
        return DatasetFormatError(f"{path}: {problem}; {fix}")

    outside = leaves_dataset(path, dataset) if dataset is not None else None
    if outside:
        raise bad(outside)
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise DatasetFormatError(f"{path}: no cached features of backbone {backbone_name}; {fix}") from None
    except OSError as exc:
        raise bad(f"the feature file cannot be read ({exc.strerror or exc})") from None
    if not stat.S_ISREG(mode):  # refused before it is opened: opening a FIFO blocks
        raise bad(f"the feature file is {file_kind(mode)}, not a regular file")
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise bad(f"the feature file cannot be read ({exc.strerror or exc})") from None
    with os.fdopen(fd, "rb") as fh:
        st = os.fstat(fd)  # what was opened (the path may have changed since the stat)
        if not stat.S_ISREG(st.st_mode):
            raise bad(f"the feature file is {file_kind(st.st_mode)}, not a regular file")
        shape, fortran, dtype = _header(fh, bad)
        _check_header(shape, fortran, dtype, rows, width, backbone_name, bad)
        nbytes = int(shape[0]) * int(shape[1]) * dtype.itemsize  # Python ints: no overflow
        if fh.tell() + nbytes != st.st_size:
            raise bad(f"corrupt feature file: its header says {shape[0]} x {shape[1]} {dtype} ({nbytes:,} bytes of "
                      f"data), but {st.st_size - fh.tell():,} bytes follow it (truncated, or damaged)")
        buf = bytearray(nbytes)  # at most the file's size: checked above
        if fh.readinto(buf) != nbytes:
            raise bad("corrupt feature file: shorter than its header says (it changed while read)")
    feats = np.frombuffer(buf, dtype).reshape(shape)
    if not np.isfinite(feats).all():
        raise bad("the cached features are not finite floats (NaN or inf)")
    return feats


def _header(fh, bad) -> tuple[tuple, bool, np.dtype]:
    """The (shape, fortran order, dtype) of a .npy header, read with numpy's own parser (a literal, never
    unpickled), at most ``MAX_HEADER_BYTES``."""
    try:
        version = npy.read_magic(fh)
        if version == (1, 0):
            return npy.read_array_header_1_0(fh, max_header_size=MAX_HEADER_BYTES)
        if version == (2, 0):
            return npy.read_array_header_2_0(fh, max_header_size=MAX_HEADER_BYTES)
        raise ValueError(f".npy format version {version[0]}.{version[1]}, not 1.0 or 2.0")
    except (ValueError, SyntaxError, TypeError, EOFError, RecursionError, OverflowError, UnicodeDecodeError) as exc:
        kind = "a zip archive (an .npz?)" if _starts_with(fh, b"PK\x03\x04") else "no .npy array"
        raise bad(f"corrupt feature file: {kind}, not the .npy array `rivervln features` writes "
                  f"({type(exc).__name__}: {str(exc)[:120]})") from None


def _starts_with(fh, magic: bytes) -> bool:
    fh.seek(0)
    return fh.read(len(magic)) == magic


def _check_header(shape, fortran: bool, dtype: np.dtype, rows: int | None, width: int | None, backbone_name: str,
                  bad) -> None:
    if dtype.kind != "f" or dtype.itemsize not in FLOAT_SIZES or dtype.fields is not None or dtype.subdtype:
        raise bad(f"the cached features are not finite floats (their type is {str(dtype)[:60]})")
    if fortran:
        raise bad("corrupt feature file: stored in Fortran order, which `rivervln features` never writes")
    if len(shape) != 2 or min(shape) < 0:
        raise bad(f"features of shape {shape!r:.80}, not frames x numbers per frame (damaged, or another file)")
    if rows is not None and shape[0] != rows:
        raise bad(f"{shape[0]} feature rows for {rows} frames (the route's frames changed, or the file is damaged)")
    if width is not None and shape[1] != width:
        raise bad(f"features of shape {shape}, but backbone {backbone_name} gives {width} numbers per frame "
                  "(another backbone's, or damaged)")
