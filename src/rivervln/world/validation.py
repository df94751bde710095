"""Checks on a world's dict form before anything is built from it: every number finite and in a sane
range, every kind known, every reference resolvable. A bad field raises :class:`WorldFormatError`
naming it (``objects[3].size[1]``), so a world with a point at 1e300, a NaN branch point, a negative
width or an unknown block type is refused on load instead of hanging or crashing a renderer later.

Limits are generous for any river we generate (worlds span ~1 km, objects ~60 m) and keep every
later computation bounded: coordinates within 100 km of the origin, widths and object sizes up to
1 km, at most 100,000 points per branch and 10,000 objects.
"""

from __future__ import annotations

import dataclasses
import math

from rivervln.errors import WorldFormatError
from rivervln.world.blocks import BLOCKS, FORK_BLOCK
from rivervln.world.categories import CATEGORIES, FAMILIES
from rivervln.world.generator import MAX_CHANNEL, MAX_FORKS, MIN_CHANNEL, WorldOptions

COORD_LIMIT = 100_000.0  # m from the world origin
LENGTH_LIMIT = 1_000.0  # m: a channel's width, an object's side, a bridge's span
MAX_POINTS = 100_000  # per branch centreline
MAX_OBJECTS = 10_000
BLOCK_TYPES = frozenset(BLOCKS) | {FORK_BLOCK}  # the registry's reach types and the lead-in to a fork
BRANCH_KEYS = {"id", "parent", "side", "points", "widths", "blocks"}
OBJECT_KEYS = {"id", "category", "pose", "size", "shape", "attributes", "parent", "branch", "s", "d", "geometry"}
BLOCK_KEYS = {"type", "s_start", "s_end", "params"}
OPTION_KEYS = tuple(f.name for f in dataclasses.fields(WorldOptions))
MAX_ATTRIBUTES = 32  # per object; the generator gives at most three
MAX_ATTRIBUTE_INT = 1_000  # an opening's index, a bridge's count of openings
MAX_ATTRIBUTE_TEXT = 100  # characters of a name or a value (a colour, a side)
# Shape parameters the renderer and the footprints read, per category: (kind, required).
GEOMETRY: dict[str, dict[str, tuple[str, bool]]] = {
    "bridge": {"clearance": ("length", True), "span": ("length", True), "piers": ("piers", True)},
    "light_gate": {"posts": ("offsets", True), "post_radius": ("length", False), "light_height": ("length", False)},
    "direction_sign": {"post_height": ("length", False), "board_height": ("length", False)},
    "crane": {"boom_length": ("length", False)},
    "rock": {"radii": ("lengths", False)},
}


def validate_world_dict(data: dict, source: str) -> None:
    """Raise :class:`WorldFormatError` on the first field of ``data`` (a world's JSON object, top-level
    keys already checked) that is not finite, out of range, of an unknown kind or dangling."""
    family = data["family"]
    if family not in FAMILIES:
        _fail(source, "family", f"must be one of {list(FAMILIES)}", family)
    if _integer(source, "seed", data["seed"]) < 0:
        _fail(source, "seed", "must be a non-negative integer (a world's seed)", data["seed"])
    _options(source, data["options"])
    _pose(source, "start_pose", data["start_pose"])
    branches = data["branches"]
    if not isinstance(branches, list) or not branches:
        _fail(source, "branches", "must be a non-empty list", type(branches).__name__)
    branch_ids = [_branch(source, f"branches[{i}]", b) for i, b in enumerate(branches)]
    if len(set(branch_ids)) != len(branch_ids):
        _fail(source, "branches", "ids must be unique", branch_ids)
    for i, b in enumerate(branches):
        if b["parent"] is not None and b["parent"] not in branch_ids:
            _fail(source, f"branches[{i}].parent", "must be the id of another branch or null", b["parent"])
    objects = data["objects"]
    if not isinstance(objects, list) or len(objects) > MAX_OBJECTS:
        _fail(source, "objects", f"must be a list of at most {MAX_OBJECTS}", type(objects).__name__)
    object_ids = [_object(source, f"objects[{i}]", o, branch_ids) for i, o in enumerate(objects)]
    for i, o in enumerate(objects):
        if o.get("parent") is not None and o["parent"] not in object_ids:
            _fail(source, f"objects[{i}].parent", "must be the id of another object or null", o["parent"])


def _options(source: str, options) -> None:
    """The options the world was generated with (:class:`~rivervln.world.generator.WorldOptions`, as the
    generator records them: the family drawn, the target length reached): each known, of its type and
    in its range; any may be absent (a world built by hand records none)."""
    _keys(source, "options", options, set(OPTION_KEYS), set())
    if "family" in options and options["family"] is not None and options["family"] not in FAMILIES:
        _fail(source, "options.family", f"must be one of {list(FAMILIES)} or null", options["family"])
    if "forks" in options and _integer(source, "options.forks", options["forks"]) not in range(MAX_FORKS + 1):
        _fail(source, "options.forks", f"must be 0 to {MAX_FORKS}", options["forks"])
    if options.get("length") is not None:
        _number(source, "options.length", options["length"], MIN_CHANNEL, MAX_CHANNEL)
    if "require_bridge" in options and not isinstance(options["require_bridge"], bool):
        _fail(source, "options.require_bridge", "must be true or false", options["require_bridge"])


def _attributes(source: str, where: str, attributes) -> None:
    """An object's attributes: at most MAX_ATTRIBUTES, each a short string or a small non-negative
    integer (a colour, a side, an opening's index, a bridge's count of openings)."""
    if not isinstance(attributes, dict) or len(attributes) > MAX_ATTRIBUTES:
        _fail(source, where, f"must be an object of at most {MAX_ATTRIBUTES} strings and integers", attributes)
    for key, value in attributes.items():
        at = f"{where}.{key}"
        if isinstance(value, str):
            if len(key) > MAX_ATTRIBUTE_TEXT or len(value) > MAX_ATTRIBUTE_TEXT:
                _fail(source, at, f"must be a string of at most {MAX_ATTRIBUTE_TEXT} characters", value)
        elif _integer(source, at, value) < 0 or value > MAX_ATTRIBUTE_INT:
            _fail(source, at, f"must be an integer in [0, {MAX_ATTRIBUTE_INT}]", value)


def _branch(source: str, where: str, b) -> int:
    _keys(source, where, b, BRANCH_KEYS, BRANCH_KEYS - {"blocks"})
    bid = _integer(source, f"{where}.id", b["id"])
    if b["parent"] is not None:
        _integer(source, f"{where}.parent", b["parent"])
    if b["side"] not in (None, "left", "right"):
        _fail(source, f"{where}.side", "must be 'left', 'right' or null", b["side"])
    points, widths = b["points"], b["widths"]
    if not isinstance(points, list) or not 2 <= len(points) <= MAX_POINTS:
        _fail(source, f"{where}.points", f"must be a list of 2 to {MAX_POINTS} [x, y] points",
              f"{type(points).__name__} of {len(points) if isinstance(points, list) else '?'}")
    for k, p in enumerate(points):
        if not isinstance(p, list) or len(p) != 2:
            _fail(source, f"{where}.points[{k}]", "must be [x, y]", p)
        for j, v in enumerate(p):
            _number(source, f"{where}.points[{k}][{j}]", v, -COORD_LIMIT, COORD_LIMIT)
    if not isinstance(widths, list) or len(widths) != len(points):
        _fail(source, f"{where}.widths", f"must be a list of {len(points)} widths, one per point",
              f"{type(widths).__name__} of {len(widths) if isinstance(widths, list) else '?'}")
    for k, v in enumerate(widths):
        _number(source, f"{where}.widths[{k}]", v, 0.0, LENGTH_LIMIT, open_low=True)
    blocks = b.get("blocks", [])
    if not isinstance(blocks, list):
        _fail(source, f"{where}.blocks", "must be a list", type(blocks).__name__)
    for k, blk in enumerate(blocks):
        at = f"{where}.blocks[{k}]"
        _keys(source, at, blk, BLOCK_KEYS, BLOCK_KEYS - {"params"})
        if not isinstance(blk["type"], str) or blk["type"] not in BLOCK_TYPES:
            _fail(source, f"{at}.type", f"must be one of {sorted(BLOCK_TYPES)}", blk["type"])
        for key in ("s_start", "s_end"):
            _number(source, f"{at}.{key}", blk[key], -COORD_LIMIT, COORD_LIMIT)
        if not isinstance(blk.get("params", {}), dict):
            _fail(source, f"{at}.params", "must be an object", blk["params"])
    return bid


def _object(source: str, where: str, o, branch_ids: list[int]) -> int:
    _keys(source, where, o, OBJECT_KEYS, {"id", "category", "pose", "size"})
    oid = _integer(source, f"{where}.id", o["id"])
    category = o["category"]
    if category not in CATEGORIES:
        _fail(source, f"{where}.category", f"must be one of {list(CATEGORIES)}", category)
    _pose(source, f"{where}.pose", o["pose"])
    size = o["size"]
    if not isinstance(size, list) or len(size) != 3:
        _fail(source, f"{where}.size", "must be [length, width, height] (m)", size)
    for j, v in enumerate(size):
        _number(source, f"{where}.size[{j}]", v, 0.0, LENGTH_LIMIT, open_low=True)
    if not isinstance(o.get("shape", "default"), str):
        _fail(source, f"{where}.shape", "must be a string", o["shape"])
    _attributes(source, f"{where}.attributes", o.get("attributes", {}))
    if o.get("parent") is not None:
        _integer(source, f"{where}.parent", o["parent"])
    if "branch" in o and _integer(source, f"{where}.branch", o["branch"]) not in branch_ids:
        _fail(source, f"{where}.branch", "must be the id of a branch", o["branch"])
    for key in ("s", "d"):
        if key in o:
            _number(source, f"{where}.{key}", o[key], -COORD_LIMIT, COORD_LIMIT)
    _geometry(source, f"{where}.geometry", category, o.get("geometry", {}))
    return oid


def _geometry(source: str, where: str, category: str, geometry) -> None:
    if not isinstance(geometry, dict):
        _fail(source, where, "must be an object", geometry)
    schema = GEOMETRY.get(category, {})
    unknown = sorted(set(geometry) - set(schema))
    if unknown:
        _fail(source, where, f"has unknown key(s) {unknown} for a {category} (known: {sorted(schema)})", geometry)
    for key, (kind, required) in schema.items():
        at = f"{where}.{key}"
        if key not in geometry:
            if required:
                _fail(source, at, f"is required for a {category}", "missing")
            continue
        value = geometry[key]
        if kind == "length":
            _number(source, at, value, 0.0, LENGTH_LIMIT, open_low=True)
            continue
        if not isinstance(value, list) or len(value) > 1000:
            _fail(source, at, "must be a list (at most 1000 entries)", type(value).__name__)
        for k, item in enumerate(value):
            if kind == "piers":  # [lateral offset m, width m]
                if not isinstance(item, list) or len(item) != 2:
                    _fail(source, f"{at}[{k}]", "must be [offset, width] (m)", item)
                _number(source, f"{at}[{k}][0]", item[0], -LENGTH_LIMIT, LENGTH_LIMIT)
                _number(source, f"{at}[{k}][1]", item[1], 0.0, LENGTH_LIMIT, open_low=True)
            elif kind == "offsets":
                _number(source, f"{at}[{k}]", item, -LENGTH_LIMIT, LENGTH_LIMIT)
            else:
                _number(source, f"{at}[{k}]", item, 0.0, LENGTH_LIMIT, open_low=True)


def _keys(source: str, where: str, d, known: set[str], required: set[str]) -> None:
    if not isinstance(d, dict):
        _fail(source, where, "must be an object", type(d).__name__)
    missing, unknown = sorted(required - set(d)), sorted(set(d) - known)
    if missing:
        _fail(source, where, f"lacks key(s) {missing}", sorted(d))
    if unknown:
        _fail(source, where, f"has unknown key(s) {unknown}", sorted(d))


def _pose(source: str, where: str, pose) -> None:
    if not isinstance(pose, list) or len(pose) != 3:
        _fail(source, where, "must be [x, y, yaw] (m, m, rad)", pose)
    for j, v in enumerate(pose[:2]):
        _number(source, f"{where}[{j}]", v, -COORD_LIMIT, COORD_LIMIT)
    _number(source, f"{where}[2]", pose[2], -1e3, 1e3)


def _integer(source: str, where: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        _fail(source, where, "must be an integer", value)
    return value


def _number(source: str, where: str, value, low: float, high: float, open_low: bool = False) -> float:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) \
        and (value > low if open_low else value >= low) and value <= high
    if not ok:
        bracket = "(" if open_low else "["
        _fail(source, where, f"must be a finite number in {bracket}{low:g}, {high:g}]", value)
    return float(value)


def _fail(source: str, where: str, what: str, got) -> None:
    text = repr(got)
    raise WorldFormatError(f"{source}: {where} {what}; got {text[:80] + '…' if len(text) > 80 else text}")
