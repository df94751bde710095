"""Grounding boxes from an instance-id image: one box per visible object.

Pixel ids are object id + 1 (0 = ground, water, sky). Boxes are ``(x0, y0, x1, y1)`` in pixels with
x1, y1 exclusive (a one-pixel object at column 5 has x0 = 5, x1 = 6), origin top-left, v down;
``box_norm`` divides by the image size.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rivervln.sensors.camera import CameraModel
from rivervln.world import World


@dataclass(frozen=True)
class GroundingBox:
    object_id: int
    category: str
    attributes: dict
    box: tuple[int, int, int, int]  # pixels, (x0, y0, x1, y1), x1/y1 exclusive
    box_norm: tuple[float, float, float, float]
    pixels: int  # visible pixel count
    truncated: bool  # the box touches the image border
    range_m: float  # horizontal distance from the camera to the object's reference point
    bearing: float  # rad, + left of the optical axis
    extra: dict = field(default_factory=dict)

    @property
    def area_norm(self) -> float:
        x0, y0, x1, y1 = self.box_norm
        return (x1 - x0) * (y1 - y0)

    @property
    def center_norm(self) -> tuple[float, float]:
        x0, y0, x1, y1 = self.box_norm
        return ((x0 + x1) / 2, (y0 + y1) / 2)

    def to_dict(self) -> dict:
        return {"object_id": self.object_id, "category": self.category, "attributes": dict(self.attributes),
                "box": list(self.box), "box_norm": [round(v, 6) for v in self.box_norm], "pixels": self.pixels,
                "truncated": self.truncated, "range_m": round(self.range_m, 3), "bearing": round(self.bearing, 5)}


def box_from_dict(d: dict) -> GroundingBox:
    """The inverse of :meth:`GroundingBox.to_dict` (as stored in the dataset's frames)."""
    return GroundingBox(d["object_id"], d["category"], d["attributes"], tuple(d["box"]), tuple(d["box_norm"]),
                        d["pixels"], d["truncated"], d["range_m"], d["bearing"])


def id_boxes(ids: np.ndarray, n_ids: int) -> tuple[np.ndarray, np.ndarray]:
    """Boxes and pixel counts of every id in an (H, W) int image.

    Returns ``boxes`` (n_ids, 4) int (x0, y0, x1, y1; zeros where absent) and ``counts`` (n_ids,);
    id 0 (background) is not counted. Vectorised over the image's horizontal runs of equal id (a
    frame has a few thousand), with no Python loop over pixels or objects.
    """
    h, w = ids.shape
    flat = ids.ravel()
    change = np.empty(flat.shape, bool)
    change[0] = True
    np.not_equal(flat[1:], flat[:-1], out=change[1:])
    change[::w] = True  # runs never cross a row
    starts = np.flatnonzero(change)
    ends = np.empty_like(starts)
    ends[:-1], ends[-1] = starts[1:], flat.size
    vals = flat[starts]
    keep = vals > 0
    starts, ends, vals = starts[keep], ends[keep], vals[keep]
    rows = starts // w
    x0, x1 = starts - rows * w, ends - rows * w
    counts = np.bincount(vals, weights=ends - starts, minlength=n_ids)[:n_ids].astype(np.int64)
    boxes = np.zeros((n_ids, 4), np.int64)
    if len(vals):
        big = np.iinfo(np.int64).max
        lo = np.full((2, n_ids), big, np.int64)
        hi = np.full((2, n_ids), -1, np.int64)
        np.minimum.at(lo[0], vals, x0)
        np.minimum.at(lo[1], vals, rows)
        np.maximum.at(hi[0], vals, x1)
        np.maximum.at(hi[1], vals, rows + 1)
        present = counts > 0
        boxes[present] = np.stack([lo[0], lo[1], hi[0], hi[1]], 1)[present]
    return boxes, counts


def grounding_boxes(world: World, camera: CameraModel, pose_world, ids: np.ndarray, apertures: np.ndarray,
                    min_pixels: int = 1) -> list[GroundingBox]:
    """Boxes of all visible objects (from ``ids``) and bridge openings (from ``apertures``)."""
    n_ids = len(world.objects) + 1
    h, w = ids.shape
    out: list[GroundingBox] = []
    for image in (ids, apertures):
        if not image.any():  # nothing of this kind in view (no bridge ahead: no opening drawn)
            continue
        boxes, counts = id_boxes(image, n_ids)
        visible = np.nonzero(counts[1:] >= min_pixels)[0] + 1
        if len(visible) == 0:
            continue
        objs = [world.objects[i - 1] for i in visible]
        ref = np.array([[o.pose[0], o.pose[1], _reference_height(o)] for o in objs])
        bearing, rng = camera.bearing_range(pose_world, ref)
        for k, (pid, obj) in enumerate(zip(visible, objs, strict=True)):
            x0, y0, x1, y1 = (int(v) for v in boxes[pid])
            out.append(GroundingBox(
                object_id=obj.id, category=obj.category, attributes=dict(obj.attributes), box=(x0, y0, x1, y1),
                box_norm=(x0 / w, y0 / h, x1 / w, y1 / h), pixels=int(counts[pid]),
                truncated=bool(x0 == 0 or y0 == 0 or x1 == w or y1 == h), range_m=float(rng[k]),
                bearing=float(bearing[k]), extra={"parent": obj.parent} if obj.parent is not None else {},
            ))
    return out


def _reference_height(obj) -> float:
    return obj.size[2] / 2 if obj.category == "bridge_opening" else 1.0
