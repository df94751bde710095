"""One writer per output folder: a command holds the folder's lock while it writes there.

``exclusive_folder(root, command)`` creates ``root`` if needed and takes an exclusive, non-blocking
lock on ``root/.rivervln.lock`` (``fcntl.flock``: the kernel drops it when the process ends, so a
killed command never leaves a stale lock). A second writer is refused at once with
:class:`FolderBusyError`, which names the command and process that hold the folder. The lock file
says who holds it and is removed on release (after checking it is still the file that was locked, so
a writer that raced for it retries on the new one instead of sharing it).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import stat
from collections.abc import Iterator
from pathlib import Path

from rivervln.errors import ConfigError, RiverVLNError
from rivervln.utils.bounded_read import file_kind

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: fall back to an exclusive create
    fcntl = None

LOCK_NAME = ".rivervln.lock"


class FolderBusyError(RiverVLNError, RuntimeError):
    """Another command is writing into the same output folder."""


@contextlib.contextmanager
def exclusive_folder(root: str | os.PathLike, command: str) -> Iterator[Path]:
    """Hold ``root``'s writer lock while the ``with`` body writes there (``command`` names the holder in
    the message a second writer gets); yields ``root`` as a Path."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    path = root / LOCK_NAME
    fd = _acquire(path, command)
    try:
        yield root
    finally:
        with contextlib.suppress(OSError):
            if os.fstat(fd).st_ino == os.stat(path).st_ino:
                path.unlink()
        os.close(fd)


def _check_lock_file(path: Path) -> None:
    """Refuse (:class:`ConfigError`) a lock path that holds something other than a regular file (a FIFO, a
    device, a link, a folder): rivervln would lock, truncate or read through it."""
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return
    if not stat.S_ISREG(mode):
        raise ConfigError(f"{path} is {file_kind(mode)}, not the lock file rivervln keeps there (a regular file); "
                          "remove it, or choose another output folder")


def _acquire(path: Path, command: str) -> int:
    while True:
        _check_lock_file(path)
        if fcntl is None:  # pragma: no cover
            try:
                fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                raise FolderBusyError(_busy(path)) from None
        else:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                raise FolderBusyError(_busy(path)) from None
            try:
                same = os.fstat(fd).st_ino == os.stat(path).st_ino
            except FileNotFoundError:
                same = False
            if not same:  # the holder released and removed it between our open and our lock: retry
                os.close(fd)
                continue
        if not stat.S_ISREG(os.fstat(fd).st_mode):  # replaced between the check and the open
            os.close(fd)
            _check_lock_file(path)
            continue
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()} {command}\n".encode())
        return fd


def _busy(path: Path) -> str:
    try:
        holder = path.read_text(encoding="utf-8", errors="replace").strip() or "another process"
    except OSError:
        holder = "another process"
    pid, _, command = holder.partition(" ")
    who = f"`rivervln {command}` (process {pid})" if command else holder
    return (f"{path.parent} is being written by {who}; wait for it to finish, or choose another output "
            "folder (two writers into one folder would mix their files)")


PARTIAL_MARK = ".rivervln-partial"  # inside OUT.partial: a folder a rivervln command is building


@contextlib.contextmanager
def build_then_rename(out: str | os.PathLike, command: str) -> Iterator[Path]:
    """Build ``out`` under ``out.partial`` (yielded) and rename it to ``out`` when the ``with`` body
    succeeds; on failure remove it. One writer at a time holds ``out.partial`` (:func:`exclusive_folder`);
    an ``out.partial`` that no rivervln command made (no mark in it) is never deleted: it is refused
    with :class:`FolderBusyError`. A mark left by an interrupted run of ours is cleared and rebuilt. An
    ``out`` or ``out.partial`` that is a link is a :class:`ConfigError`, never followed nor deleted
    through (following a linked ``out.partial`` with a mark in it would delete and write its target's files)."""
    out = Path(out)
    work = out.with_name(out.name + ".partial")
    _refuse_links(out, work, command)
    ours = work.is_dir() and ((work / PARTIAL_MARK).exists() or not any(work.iterdir()))  # ours, or empty
    if work.exists() and not ours:
        raise FolderBusyError(f"{work} exists and was not made by rivervln (no {PARTIAL_MARK} in it); move it "
                              f"away or choose another output path: `rivervln {command}` builds its output there")
    try:
        with exclusive_folder(work, command):
            _refuse_links(out, work, command)  # swapped for a link since the first look: still never followed
            for p in work.iterdir():  # an interrupted run's leftovers (never the lock we hold)
                if p.name != LOCK_NAME:
                    shutil.rmtree(p) if p.is_dir() and not p.is_symlink() else p.unlink()
            (work / PARTIAL_MARK).write_text(f"{os.getpid()} {command}\n", encoding="utf-8")
            yield work
            (work / PARTIAL_MARK).unlink()
        work.rename(out)
    except FolderBusyError:
        raise  # another writer's folder: not ours to remove
    except BaseException:
        if not work.is_symlink():  # a link put there meanwhile: neither followed nor removed
            shutil.rmtree(work, ignore_errors=True)
        raise


def _refuse_links(out: Path, work: Path, command: str) -> None:
    for path in (out, work):
        if path.is_symlink():
            raise ConfigError(f"{path} is a link (to {os.readlink(path)}); `rivervln {command}` writes its output "
                              "only into a folder of its own, never through a link: remove the link or choose "
                              "another output path")
