"""The one atomic writer: a file appears whole or not at all.

``atomic_write(path, write)`` creates ``path``'s folder, lets ``write`` fill a temporary file beside it
(a hidden name in the same folder, so the rename never crosses file systems), makes it an ordinary
0644 file and renames it over ``path``. If ``write`` fails, or the process is interrupted, the
temporary file is removed and ``path`` keeps what it had.
"""

from __future__ import annotations

import json
import os
import stat
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

from rivervln.errors import OutputError
from rivervln.utils.bounded_read import file_kind


def atomic_write(path: str | os.PathLike, write: Callable[[Path], object], managed: bool = False) -> Path:
    """Write ``path`` atomically: ``write(tmp)`` writes the whole file at ``tmp``; returns ``path``.
    ``managed``: ``path`` is a file of a folder the command manages (a feature cache), where whatever stands
    at its name is replaced, a FIFO included; elsewhere a FIFO, a device or a socket is refused."""
    path = Path(path)
    if not managed:
        check_replaceable(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_beside(path)
    try:
        write(tmp)
        os.chmod(tmp, 0o644)  # mkstemp creates 0600; these are ordinary data files
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def json_writer(data, indent: int | None = 1, sort_keys: bool = True) -> Callable[[Path], None]:
    """The ``write`` of :func:`atomic_write` that writes ``data`` as JSON (UTF-8)."""
    def write(tmp: Path) -> None:
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(data, fh, indent=indent, sort_keys=sort_keys)

    return write


def write_json_atomic(path: str | os.PathLike, data, indent: int | None = 1, sort_keys: bool = True) -> Path:
    """``data`` as JSON at ``path``, atomically (UTF-8; by default indented by 1 with sorted keys)."""
    return atomic_write(path, json_writer(data, indent, sort_keys))


def atomic_write_all(writes: Sequence[tuple[str | os.PathLike, Callable[[Path], object]]]) -> list[Path]:
    """Several files that appear together or not at all: each ``(path, write)`` is written to its temporary
    name first, and only when every one is whole are they renamed into place. A failure before (a folder
    that cannot be made, a full disk, a write that raises) leaves every path as it was and removes the
    folders it made; a rename that fails after others removes the files that were new."""
    temps: list[tuple[Path, Path]] = []
    folders: list[Path] = []  # made here, outermost first
    made: list[Path] = []  # files that were not there before
    for path, _ in writes:
        check_replaceable(Path(path))
    try:
        for path, write in writes:
            path = Path(path)
            _make_parents(path.parent, folders)
            tmp = temp_beside(path)
            temps.append((path, tmp))
            write(tmp)
            os.chmod(tmp, 0o644)
        for path, tmp in temps:
            new = not (path.exists() or path.is_symlink())
            os.replace(tmp, path)
            if new:
                made.append(path)
    except BaseException:
        for path in [tmp for _, tmp in temps] + made:
            path.unlink(missing_ok=True)
        for folder in reversed(folders):
            try:
                folder.rmdir()
            except OSError:
                pass
        raise
    return [path for path, _ in temps]


def check_replaceable(path: Path) -> None:
    """:class:`OutputError` unless ``path`` is free, a regular file or a link (which the rename replaces,
    never writing through it): a FIFO, a device or a socket there is no file to replace (``--out /dev/full``
    replaced the device with a JSON file)."""
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return
    except OSError:
        return  # the write itself names what is wrong with the path (a file where a folder should be, ...)
    if not (stat.S_ISREG(mode) or stat.S_ISLNK(mode) or stat.S_ISDIR(mode)):
        raise OutputError(f"{path} is {file_kind(mode)}, not a file rivervln may replace; write to another path")


def _make_parents(folder: Path, made: list[Path]) -> None:
    """Make ``folder`` and its missing parents, adding each to ``made`` as it is made."""
    missing = []
    while not (folder.exists() or folder.is_symlink()) and folder != folder.parent:
        missing.append(folder)
        folder = folder.parent
    for f in reversed(missing):
        f.mkdir()
        made.append(f)


def temp_beside(path: Path) -> Path:
    """A new empty temporary file in ``path``'s folder (a hidden name); an error names ``path``."""
    try:
        fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise type(exc)(exc.errno, exc.strerror, str(path)) from None
    os.close(fd)
    return Path(name)
