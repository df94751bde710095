"""One bounded reader for every file rivervln reads whole (its JSON: worlds, manifests, episode files,
records, configs, ledgers, instruction sets): a regular file of at most a size cap, refused otherwise with
the caller's named error before it is read (``/dev/zero`` would be read until memory runs out; a FIFO
blocks for ever). A missing file, a folder or one without permission raise their ordinary ``OSError``,
which each caller names."""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

MiB = 1 << 20
MAX_JSON_BYTES = 64 * MiB  # a JSON file rivervln reads (the largest it writes, a world or a record, is a few MB)
MAX_DATA_FILE_BYTES = 256 * MiB  # a dataset's frame table or image (a tiny route's table is ~100 kB)


def file_kind(mode: int) -> str:
    """What a file of ``st_mode`` ``mode`` is, in words ("a FIFO", "a character device", "a link", ...)."""
    for test, kind in ((stat.S_ISREG, "a regular file"), (stat.S_ISDIR, "a folder"), (stat.S_ISLNK, "a link"),
                       (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return kind
    return "a special file"


def regular_file(path: str | os.PathLike, error: type[Exception], what: str) -> os.stat_result:
    """``os.stat(path)`` of a regular file; a FIFO, a device or a socket is ``error`` saying which (a folder:
    the ``IsADirectoryError`` reading it gives; a missing file: ``FileNotFoundError``)."""
    st = os.stat(path)
    _check_kind(st, path, error, what)
    return st


def not_regular(path, mode: int, what: str) -> str:
    """The message for ``path`` (the ``what``), of ``st_mode`` ``mode``, that is no regular file."""
    return (f"{path}: the {what} is {file_kind(mode)}, not a regular file; rivervln reads only plain files "
            "there (replace it with the file itself)")


def _check_kind(st: os.stat_result, path, error: type[Exception], what: str) -> None:
    if stat.S_ISDIR(st.st_mode):
        raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), str(path))
    if not stat.S_ISREG(st.st_mode):
        raise error(not_regular(path, st.st_mode, what))


def _too_large(path, error: type[Exception], what: str, size: str, limit: int) -> Exception:
    return error(f"{path}: the {what} is {size} bytes, more than the {limit:,} ({limit / MiB:g} MiB) rivervln "
                 "reads; it is no file rivervln wrote")


def read_bounded(path: str | os.PathLike, error: type[Exception], what: str, limit: int = MAX_JSON_BYTES) -> bytes:
    """The bytes of the regular file ``path`` (``what`` names it), at most ``limit`` of them; else ``error``."""
    path = Path(path)
    regular_file(path, error, what)  # refused before it is opened: opening a FIFO can block
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    try:
        st = os.fstat(fd)  # what was opened (the path may have changed since the stat)
        _check_kind(st, path, error, what)
        if st.st_size > limit:
            raise _too_large(path, error, what, f"{st.st_size:,}", limit)
        chunks, total = [], 0
        while total <= limit:
            chunk = os.read(fd, min(limit + 1 - total, 4 * MiB))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
        if total > limit:  # it grew while read
            raise _too_large(path, error, what, f"over {limit:,}", limit)
        return b"".join(chunks)
    finally:
        os.close(fd)


def read_text_bounded(path: str | os.PathLike, error: type[Exception], what: str,
                      limit: int = MAX_JSON_BYTES) -> str:
    """:func:`read_bounded` decoded as UTF-8 (``UnicodeDecodeError``, a ``ValueError``, otherwise)."""
    return read_bounded(path, error, what, limit).decode("utf-8")
