"""What a command may replace in its output folder: what it wrote there itself, and nothing else.

A command that writes files of fixed names into a folder (``eval closed-loop``'s ``eval_info.json`` and
tables, ``demo``'s ``metrics.json``, ...) keeps a ledger there, ``OUT/.rivervln-outputs.json``: the
SHA-256 of each file it wrote, and the folders it fills from its workers (``media/<method>/``). A later
run may replace a file whose content is still one the ledger records, or any file in a folder the
ledger gives the command; a file of such a name that the ledger does not know, or whose content
changed since, is someone else's, and :meth:`OwnedOutputs.check` refuses it with
:class:`ForeignOutputError` before the command starts its work. Each file is written to a temporary
name, its hash recorded in the ledger (beside the one it replaces) and then renamed into place, so a
run killed between the two leaves a file the ledger still vouches for. A folder without a ledger that
holds the command's own mark (its resume state, its info file) is the command's: its files are adopted
once (:meth:`OwnedOutputs.adopt`). Call it while holding the folder's lock
(:func:`~rivervln.utils.folder_lock.exclusive_folder`): one writer keeps the ledger.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable
from pathlib import Path

from rivervln.errors import OutputError
from rivervln.utils.atomic import atomic_write, json_writer, temp_beside
from rivervln.utils.bounded_read import read_text_bounded
from rivervln.utils.checksums import sha256_file

LEDGER = ".rivervln-outputs.json"
LEDGER_FORMAT = "rivervln.outputs"


class ForeignOutputError(OutputError):
    """A file where a command writes one of its outputs was not written there by that command (or was
    changed since); it is not overwritten."""


def json_with_keys(path: Path, keys: Iterable[str]) -> bool:
    """Whether ``path`` is a JSON object with (at least) ``keys``: how a command recognises its own info
    file in a folder without a ledger."""
    try:
        data = json.loads(read_text_bounded(path, ForeignOutputError, "info file"))
    except (OSError, ValueError, RecursionError):
        return False
    return isinstance(data, dict) and set(keys) <= set(data)


class OwnedOutputs:
    """The ledger of the outputs ``command`` wrote into ``root`` (read on creation; a ledger file that is
    not one is a :class:`ForeignOutputError`)."""

    def __init__(self, root: str | os.PathLike, command: str):
        self.root, self.command = Path(root), command
        self.path = self.root / LEDGER
        self.files: dict[str, dict] = {}
        self.folders: dict[str, str] = {}
        self.new = not (self.path.exists() or self.path.is_symlink())
        self.created = False  # whether this object wrote the ledger first
        if not self.new:
            self._read()

    def _read(self) -> None:
        try:
            linked = self.path.is_symlink()
            data = None if linked else json.loads(read_text_bounded(self.path, ForeignOutputError, "ledger"))
        except (OSError, ValueError, RecursionError):
            data = None
        ok = isinstance(data, dict) and data.get("format") == LEDGER_FORMAT and isinstance(data.get("files"), dict) \
            and isinstance(data.get("folders"), dict) and all(isinstance(v, dict) for v in data["files"].values())
        if not ok:
            raise ForeignOutputError(f"{self.path} is not the ledger rivervln keeps of what it wrote here; move it "
                                     f"away, or choose another output folder for `rivervln {self.command}`")
        self.files, self.folders = data["files"], data["folders"]

    def vouches(self, name: str) -> bool:
        """Whether ``name`` (a path relative to the folder) may be written: nothing is there, or what is
        there is a file this ledger records (its content unchanged) or lies in a folder it gives a command."""
        path = self.root / name
        if not (path.exists() or path.is_symlink()):
            return True
        if path.is_symlink() or not path.is_file():
            return False
        if any(Path(name).is_relative_to(folder) for folder in self.folders):
            return True
        entry = self.files.get(name)
        return entry is not None and sha256_file(path) in (entry.get("sha256"), entry.get("previous"))

    def check(self, names: Iterable[str]) -> None:
        """Refuse (:class:`ForeignOutputError`, naming the first) when any of ``names`` holds something
        this ledger does not vouch for."""
        for name in names:
            if not self.vouches(name):
                raise ForeignOutputError(
                    f"{self.root / name} was not written by `rivervln {self.command}` (or was changed since; "
                    f"{LEDGER} there records what rivervln wrote), so it is not overwritten: move it away, or "
                    "choose another output folder (--out)")

    def adopt(self, names: Iterable[str], folders: Iterable[str] = ()) -> None:
        """Record the files of ``names`` that are there, and ``folders``, as this command's: for a folder
        without a ledger that the caller recognises as the command's by the command's own mark in it. Only
        where there is no ledger yet."""
        if not self.new:
            return
        for name in names:
            path = self.root / name
            if path.is_file() and not path.is_symlink():
                self.files[name] = {"sha256": sha256_file(path), "previous": None, "command": self.command}
        self.folders.update({folder: self.command for folder in folders})
        self._save()

    def recognise(self, names: Iterable[str]) -> None:
        """Record the files of ``names`` as this command's, with a ledger or without: files the caller knows
        by their content as ones the command writes (a record of its own format that the ledger does not
        list). Only where the ledger does not vouch for them yet."""
        added = [n for n in names
                 if not self.vouches(n) and (self.root / n).is_file() and not (self.root / n).is_symlink()]
        for name in added:
            self.files[name] = {"sha256": sha256_file(self.root / name), "previous": None, "command": self.command}
        if added:
            self._save()

    def claim(self, folders: Iterable[str]) -> None:
        """Give ``folders`` (relative paths) to this command: it may write any file in them (its workers
        do, without the ledger). Check the names it will write there first (:meth:`check`)."""
        added = {folder: self.command for folder in folders if folder not in self.folders}
        if added:
            self.folders.update(added)
            self._save()

    def write(self, name: str, write: Callable[[Path], object]) -> Path:
        """Write the output ``name`` (relative to the folder): ``write(tmp)`` fills a temporary file; its
        hash is recorded, then it replaces what was there (refused where :meth:`vouches` does not)."""
        self.check([name])
        path = self.root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = temp_beside(path)
        try:
            write(tmp)
            os.chmod(tmp, 0o644)
            before = sha256_file(path) if path.is_file() else None  # what it replaces: recorded, or its previous
            self.files[name] = {"sha256": sha256_file(tmp), "previous": before, "command": self.command}
            self._save()
            os.replace(tmp, path)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        return path

    def write_text(self, name: str, text: str) -> Path:
        return self.write(name, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))

    def write_json(self, name: str, data, indent: int | None = 1, sort_keys: bool = True) -> Path:
        return self.write(name, json_writer(data, indent, sort_keys))

    def release_if_unused(self) -> None:
        """Remove the ledger where this object made it and nothing it records is there (a run that failed
        before its first output leaves no ledger, and its folder can go)."""
        if not self.created:
            return
        files = [self.root / name for name in self.files]
        filled = [f for folder in self.folders for f in (self.root / folder).rglob("*") if f.is_file()] \
            if any((self.root / folder).is_dir() for folder in self.folders) else []
        if not any(f.exists() for f in files) and not filled:
            self.path.unlink(missing_ok=True)

    def _save(self) -> None:
        atomic_write(self.path, json_writer({"format": LEDGER_FORMAT, "version": 1, "files": self.files,
                                             "folders": self.folders}))
        self.created = self.created or self.new
        self.new = False
