"""World JSON files: versioned, validated on load, written atomically.

The format is documented in docs/worlds.md ("The JSON format"); the checks are in world/validation.py.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from rivervln.errors import WorldFormatError
from rivervln.utils.atomic import atomic_write
from rivervln.utils.bounded_read import read_text_bounded
from rivervln.world.branch import Branch
from rivervln.world.categories import CATEGORIES
from rivervln.world.model import SCHEMA_NAME, SCHEMA_VERSION, World
from rivervln.world.objects import WorldObject
from rivervln.world.validation import validate_world_dict

_TOP_KEYS = {"schema", "version", "seed", "family", "options", "start_pose", "branches", "objects"}


def world_bytes(world: World) -> bytes:
    """The bytes of ``world``'s file (the same world, the same bytes)."""
    return json.dumps(world.to_dict()).encode("utf-8")


def save_world(world: World, path: str | os.PathLike) -> Path:
    """Write ``world`` as JSON to ``path`` (via a temporary file and a rename)."""
    data = world_bytes(world)
    return atomic_write(path, lambda tmp: Path(tmp).write_bytes(data))


def load_world(path: str | os.PathLike) -> World:
    """Read a world JSON file; raises :class:`WorldFormatError` saying what is wrong."""
    path = Path(path)
    try:
        text = read_text_bounded(path, WorldFormatError, "world file")
    except FileNotFoundError:
        raise WorldFormatError(f"{path}: no such world file") from None
    except UnicodeDecodeError:
        raise WorldFormatError(f"{path}: not a text (UTF-8 JSON) file; a world file is written by "
                               "`rivervln world sample`") from None
    except OSError as exc:
        raise WorldFormatError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    try:
        data = json.loads(text)
    except ValueError as exc:  # JSONDecodeError, or a number of thousands of digits
        raise WorldFormatError(f"{path}: not valid JSON ({exc}); was it written by `rivervln world sample`?") \
            from None
    except RecursionError:
        raise WorldFormatError(f"{path}: nested too deeply to read; it is no world file `rivervln world sample` "
                               "wrote") from None
    return world_from_dict(data, source=str(path))


def world_from_dict(data: dict, source: str = "world") -> World:
    """Validate and build a :class:`World` from its dict form."""
    if not isinstance(data, dict):
        raise WorldFormatError(f"{source}: expected a JSON object at the top level")
    if data.get("schema") != SCHEMA_NAME:
        raise WorldFormatError(f"{source}: schema is {data.get('schema')!r}, expected {SCHEMA_NAME!r}")
    if data.get("version") != SCHEMA_VERSION:
        raise WorldFormatError(
            f"{source}: world format version {data.get('version')!r}; this rivervln reads version "
            f"{SCHEMA_VERSION}. Regenerate the world with `rivervln world sample`."
        )
    missing = sorted(_TOP_KEYS - set(data))
    if missing:
        raise WorldFormatError(f"{source}: missing key(s) {missing}")
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise WorldFormatError(f"{source}: unknown key(s) {unknown}")
    validate_world_dict(data, source)
    try:
        branches = tuple(Branch.from_dict(b) for b in data["branches"])
    except (KeyError, TypeError, ValueError) as exc:
        raise WorldFormatError(f"{source}: a branch is malformed ({exc})") from None
    if not branches:
        raise WorldFormatError(f"{source}: a world needs at least one branch")
    objects = []
    for i, o in enumerate(data["objects"]):
        if not isinstance(o, dict) or o.get("category") not in CATEGORIES:
            got = o.get("category") if isinstance(o, dict) else o
            raise WorldFormatError(f"{source}: object #{i} has unknown category {got!r}")
        try:
            objects.append(WorldObject.from_dict(o))
        except (KeyError, TypeError, ValueError) as exc:
            raise WorldFormatError(f"{source}: object #{i} is malformed ({exc})") from None
    ids = [o.id for o in objects]
    if len(set(ids)) != len(ids):
        raise WorldFormatError(f"{source}: object ids are not unique")
    start = data["start_pose"]
    if not (isinstance(start, list) and len(start) == 3):
        raise WorldFormatError(f"{source}: start_pose must be [x, y, yaw]")
    return World(int(data["seed"]), str(data["family"]), branches, tuple(objects),
                 tuple(float(v) for v in start), dict(data["options"]))
