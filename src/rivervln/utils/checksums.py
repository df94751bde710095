"""SHA-256 checksums of files and bytes (the dataset's integrity records and the output ledger)."""

from __future__ import annotations

import errno
import hashlib
import os
import stat
from pathlib import Path


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def sha256_file(path: Path) -> str:
    """The hex SHA-256 of a regular file, read in 1 MiB blocks; anything else (a FIFO, a device: opening or
    reading one can block for ever) is an ``OSError`` (``EINVAL``), refused without reading it."""
    digest = hashlib.sha256()
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    with os.fdopen(fd, "rb") as fh:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise OSError(errno.EINVAL, "not a regular file", str(path))
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
