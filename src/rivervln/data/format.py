"""The RiverVLN dataset format, version 1 (documented in docs/dataset.md).

    DIR/dataset.json                       manifest: format, version, scale, seed, splits -> route ids
    DIR/worlds/world_<seed>.json           the worlds (rivervln.world format v1)
    DIR/routes/<route_id>/episode.json     route, world reference, instructions + phase plans, expert info
    DIR/routes/<route_id>/frames.parquet   one row per frame (~1 m of travel), see FRAME_COLUMNS
    DIR/routes/<route_id>/images/<frame:05d>.jpg   RGB 512x288, JPEG quality 92

A route directory appears only when complete (built under DIR/.partial/, then renamed).
"""

from __future__ import annotations

import json
from pathlib import Path

from rivervln.errors import RiverVLNError
from rivervln.sensors.camera import NETWORK_SIZE
from rivervln.tasks.splits import SPLITS as SPLITS  # the manifest's splits (their names' home is tasks/)
from rivervln.utils.bounded_read import MAX_JSON_BYTES, read_bounded

FORMAT_NAME = "rivervln.dataset"
EPISODE_FORMAT = "rivervln.episode"
FORMAT_VERSION = 1
JPEG_QUALITY = 92
IMAGE_SIZE = NETWORK_SIZE  # (width, height) px of the stored frames
MAX_IMAGE_PIXELS = 4096 * 3072  # a 12.6-megapixel camera (4K, 4000x3000); larger is refused undecoded
MAX_TIME = 1e7  # s from a run's start (115 days): no recording lasts longer; bags stamp ns in 63 bits

# column -> (pyarrow type name, description)
FRAME_COLUMNS: dict[str, tuple[str, str]] = {
    "frame": ("int32", "frame index within the route, from 0"),
    "t": ("float64", "time since the route's start (s)"),
    "travel": ("float64", "distance travelled since the start (m)"),
    "x": ("float64", "world x (m)"), "y": ("float64", "world y (m)"), "yaw": ("float64", "world yaw (rad)"),
    "u": ("float64", "surge speed (m/s)"), "v": ("float64", "sway speed (m/s)"), "r": ("float64", "yaw rate (rad/s)"),
    "dx": ("float64", "body-frame increment since the previous frame, x (m)"),
    "dy": ("float64", "... y (m)"), "dyaw": ("float64", "... yaw (rad)"),
    "phase_index": ("int32", "index of the true phase in the route's plans"),
    "phase": ("string", "name of the true phase"),
    "target_id": ("int32", "object id of the active target, -1 if none"),
    "boxes": ("string", "JSON list of grounding boxes, the active target flagged with \"active\": true"),
    "image": ("string", "image file name under images/"),
}


class DatasetFormatError(RiverVLNError, ValueError):
    """A dataset directory or one of its files is missing, corrupt, or of another format version."""


def read_bytes(path: Path, what: str, limit: int = MAX_JSON_BYTES) -> bytes:
    """The bytes of the dataset file ``path`` (``what`` names it in the error): a regular file (a FIFO or
    a device is refused before it is opened) of at most ``limit`` bytes (``MAX_JSON_BYTES`` for JSON,
    ``MAX_DATA_FILE_BYTES`` for frame tables and images), else :class:`DatasetFormatError`."""
    try:
        return read_bounded(path, DatasetFormatError, what, limit)
    except FileNotFoundError:
        raise DatasetFormatError(f"{path}: missing {what}") from None
    except OSError as exc:  # a folder, no permission, an I/O error
        raise DatasetFormatError(f"{path}: cannot read the {what} ({exc.strerror or exc})") from None


def read_json(path: Path, what: str, data: bytes | None = None):
    """The JSON of ``path``, or of its bytes ``data`` already read."""
    raw = read_bytes(path, what) if data is None else data
    try:
        return json.loads(raw.decode("utf-8"))
    except ValueError as exc:  # JSONDecodeError, bad UTF-8, a number of thousands of digits
        raise DatasetFormatError(f"{path}: corrupt {what} ({exc})") from None
    except RecursionError:
        raise DatasetFormatError(f"{path}: the {what} is nested too deeply to be one rivervln wrote") from None


def check_image_size(w: int, h: int, where: str, error: type[Exception] = DatasetFormatError) -> None:
    """Refuse (``error`` naming ``where`` and the limit) an image of more than ``MAX_IMAGE_PIXELS``, from
    its header, before it is decoded (a header claiming 60000x60000 would take gigabytes)."""
    if w * h > MAX_IMAGE_PIXELS:
        raise error(f"{where}: an image of {w}x{h} has {w * h:,} pixels, more than the {MAX_IMAGE_PIXELS:,} "
                    "(4096x3072) rivervln reads")


def jpeg_bytes(rgb, quality: int = JPEG_QUALITY) -> bytes:
    """``rgb`` (H, W, 3) uint8 encoded as the dataset stores its frames (JPEG at ``quality``)."""
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, format="JPEG", quality=quality)
    return buf.getvalue()


def jpeg_roundtrip(rgb, quality: int = JPEG_QUALITY):
    """``rgb`` (H, W, 3) uint8 as the dataset stores it (JPEG at ``quality``) and reads it back: the
    closed loop feeds the backbone the same camera pipeline as training (the frozen backbone reacts to
    JPEG's removal of the renderer's un-anti-aliased high frequencies)."""
    import io

    import numpy as np
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(jpeg_bytes(rgb, quality))).convert("RGB"))


def inside(root: Path, relative, what: str) -> Path:
    """``root / relative`` for a relative path that stays under ``root`` (no absolute path, no ``..``
    out of it, no NUL, no loop of symlinks); else :class:`DatasetFormatError` naming ``what``."""
    if not isinstance(relative, str) or not relative:
        raise DatasetFormatError(f"{what} must be a path relative to the dataset, got {relative!r}")
    path = Path(relative)
    try:
        base = root.resolve()
        outside = path.is_absolute() or not (base / path).resolve().is_relative_to(base)
    except (ValueError, RuntimeError, OSError) as exc:  # a NUL in the name; a loop of symlinks (RuntimeError)
        raise DatasetFormatError(f"{what} {relative!r:.80} is no usable path ({exc})") from None
    if outside:
        raise DatasetFormatError(f"{what} {relative!r} leaves the dataset folder {root}")
    return root / path
