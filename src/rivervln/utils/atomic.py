"""The one atomic writer: a file appears whole or not at all.

``atomic_write(path, write)`` creates ``path``'s folder, lets ``write`` fill a temporary file beside it
(a hidden name in the same folder, so the rename never crosses file systems), makes it an ordinary
0644 file and renames it over ``path``. If ``write`` fails, or the process is interrupted, the
temporary file is removed and ``path`` keeps what it had.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path


def atomic_write(path: str | os.PathLike, write: Callable[[Path], object]) -> Path:
    """Write ``path`` atomically: ``write(tmp)`` writes the whole file at ``tmp``; returns ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        write(tmp)
        os.chmod(tmp, 0o644)  # mkstemp creates 0600; these are ordinary data files
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def write_json_atomic(path: str | os.PathLike, data, indent: int | None = 1, sort_keys: bool = True) -> Path:
    """``data`` as JSON at ``path``, atomically (UTF-8; by default indented by 1 with sorted keys)."""
    def write(tmp: Path) -> None:
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(data, fh, indent=indent, sort_keys=sort_keys)

    return atomic_write(path, write)
