"""Detectors: image in, detections out. ``SimulatedDetector`` turns exact grounding boxes into
realistic detections with a documented, seeded noise model (docs/camera.md).

Noise model (all rates scale with ``DetectorConfig.noise``; ``noise=0`` returns the exact boxes):

- recall: p = recall_max · (1 − exp(−pixels / pixel_scale)) · exp(−max(0, range − range_free) / range_decay)
  (small and distant objects are missed more often); boxes under ``min_pixels`` are never detected.
- box jitter: each edge moves by N(0, (jitter · side length)²), clipped to the image.
- mask area: the detector is an instance-segmentation one; its mask's pixel count is the object's
  visible pixels (occluded parts excluded) scaled by the jittered box's area over the true box's (the
  mask's outline errs with the box's, no extra draw).
- class confusion: with probability ``class_confusion`` a detection takes a confusable category
  (buoy↔barrel, building↔house, tower↔lighthouse, dock↔moored_boat, light_gate↔lamp_post, ...).
- colour confusion: with probability ``color_confusion`` the colour becomes a neighbouring one
  (red↔orange, yellow↔orange/white, blue↔black, green↔yellow, white↔yellow, black↔blue).
- false positives: Poisson(false_positives) per frame, each a confusable category of a visible object,
  placed near it (shifted by about one box size) with a lower score.
Random draws come from ``numpy.random.default_rng([seed, frame_index])``: the same seed and frame
index always give the same detections.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Protocol

import numpy as np

from rivervln.config import check_ranges
from rivervln.sensors.boxes import GroundingBox
from rivervln.sensors.camera import NETWORK_SIZE

CONFUSABLE: dict[str, tuple[str, ...]] = {
    "buoy": ("barrel",), "barrel": ("buoy", "rock"), "rock": ("barrel",), "building": ("house", "tower"),
    "house": ("building",), "tower": ("lighthouse", "crane"), "lighthouse": ("tower",), "dock": ("moored_boat",),
    "moored_boat": ("dock",), "light_gate": ("lamp_post", "buoy"), "lamp_post": ("light_gate",),
    "crane": ("tower",), "tree": ("lamp_post",), "direction_sign": ("lamp_post",), "bridge": ("dock",),
}
CONFUSABLE_COLORS: dict[str, tuple[str, ...]] = {
    "red": ("orange",), "orange": ("red", "yellow"), "yellow": ("orange", "white"), "green": ("yellow", "blue"),
    "blue": ("black", "green"), "white": ("yellow",), "black": ("blue",),
}


@dataclass(frozen=True)
class Detection:
    """One detection: category, attributes as perceived, pixel box (x0, y0, x1, y1), score in (0, 1].

    ``object_id`` is the true object for a true positive (even when the class or colour is confused),
    None for a false positive. ``pixels`` is the instance mask's area (pixels) where the detector
    segments, None for a box-only detector.
    """

    category: str
    attributes: dict
    box: tuple[float, float, float, float]
    score: float
    object_id: int | None
    image_size: tuple[int, int]
    extra: dict = field(default_factory=dict)
    pixels: float | None = None

    @property
    def mask_fraction(self) -> float | None:
        """The mask's area as a fraction of the image (None without a mask)."""
        if self.pixels is None:
            return None
        w, h = self.image_size
        return self.pixels / (w * h)

    @property
    def box_norm(self) -> tuple[float, float, float, float]:
        w, h = self.image_size
        x0, y0, x1, y1 = self.box
        return (x0 / w, y0 / h, x1 / w, y1 / h)

    @property
    def area_norm(self) -> float:
        x0, y0, x1, y1 = self.box_norm
        return max(0.0, x1 - x0) * max(0.0, y1 - y0)

    @property
    def center_norm(self) -> tuple[float, float]:
        x0, y0, x1, y1 = self.box_norm
        return ((x0 + x1) / 2, (y0 + y1) / 2)


def public_detections(detections: list[Detection]) -> list[Detection]:
    """``detections`` as an agent may see them: without the true object id or the ground-truth extras."""
    return [replace(d, object_id=None, extra={}) for d in detections]


class Detector(Protocol):
    """Image in, detections out. ``boxes`` (ground truth) is offered too; a learned detector ignores it."""

    def detect(self, rgb: np.ndarray, boxes: list[GroundingBox] | None = None,
               frame_index: int = 0) -> list[Detection]: ...


@dataclass(frozen=True)
class DetectorConfig:
    """One home for the simulated detector's parameters (see the module docstring)."""

    noise: float = 1.0  # global scale of every error rate; 0 = exact boxes
    recall_max: float = 0.97
    pixel_scale: float = 60.0  # px
    min_pixels: int = 12
    range_free: float = 60.0  # m
    range_decay: float = 150.0  # m
    jitter: float = 0.06  # fraction of the box side, per edge (1 sigma)
    class_confusion: float = 0.03
    color_confusion: float = 0.04
    false_positives: float = 0.15  # expected per frame

    def __post_init__(self) -> None:
        check_ranges(self, DETECTOR_BOUNDS, integers=("min_pixels",), where="detector config")


DETECTOR_BOUNDS = {"noise": (0.0, 10.0), "recall_max": (0.0, 1.0), "pixel_scale": (1e-3, 1e4), "min_pixels": (0, 10**7),
                   "range_free": (0.0, 1e5), "range_decay": (1e-3, 1e5), "jitter": (0.0, 1.0),
                   "class_confusion": (0.0, 1.0), "color_confusion": (0.0, 1.0), "false_positives": (0.0, 100.0)}


class SimulatedDetector:
    """Detections from ground-truth boxes with the noise model above."""

    def __init__(self, config: DetectorConfig | None = None, seed: int = 0):
        self.config = config or DetectorConfig()
        self.seed = int(seed)

    def recall(self, box: GroundingBox) -> float:
        """The probability that ``box`` is detected (before the ``noise`` scaling)."""
        c = self.config
        if box.pixels < c.min_pixels:
            return 0.0
        size = 1.0 - math.exp(-box.pixels / c.pixel_scale)
        distance = math.exp(-max(0.0, box.range_m - c.range_free) / c.range_decay)
        return c.recall_max * size * distance

    def detect(self, rgb: np.ndarray | None, boxes: list[GroundingBox] | None = None,
               frame_index: int = 0) -> list[Detection]:
        if boxes is None:
            raise ValueError("SimulatedDetector needs the frame's ground-truth boxes (Frame.boxes)")
        c = self.config
        h, w = (rgb.shape[:2] if rgb is not None else NETWORK_SIZE[::-1])
        rng = np.random.default_rng([self.seed, int(frame_index)])
        out: list[Detection] = []
        for box in boxes:
            p_miss = 1.0 - self.recall(box)
            u = rng.random(5)
            if c.noise > 0 and (box.pixels < c.min_pixels or u[0] < p_miss * c.noise):
                continue
            category, attributes = box.category, dict(box.attributes)
            if u[1] < c.class_confusion * c.noise and CONFUSABLE.get(category):
                category = str(rng.choice(CONFUSABLE[category]))
            if "color" in attributes and u[2] < c.color_confusion * c.noise:
                attributes["color"] = str(rng.choice(CONFUSABLE_COLORS[attributes["color"]]))
            x0, y0, x1, y1 = (float(v) for v in box.box)
            true_area = max((x1 - x0) * (y1 - y0), 1.0)
            if c.noise > 0:
                sw, sh = (x1 - x0) * c.jitter * c.noise, (y1 - y0) * c.jitter * c.noise
                j = rng.normal(size=4)
                x0, x1 = sorted((x0 + j[0] * sw, x1 + j[2] * sw))
                y0, y1 = sorted((y0 + j[1] * sh, y1 + j[3] * sh))
                x0, x1 = max(0.0, x0), min(float(w), max(x1, x0 + 1.0))
                y0, y1 = max(0.0, y0), min(float(h), max(y1, y0 + 1.0))
            score = float(np.clip(0.55 + 0.45 * self.recall(box) - 0.1 * u[3] * c.noise, 0.05, 1.0))
            extra = {"parent": box.extra["parent"]} if "parent" in box.extra else {}
            pixels = box.pixels * (x1 - x0) * (y1 - y0) / true_area
            out.append(Detection(category, attributes, (x0, y0, x1, y1), score, box.object_id, (w, h), extra,
                                 pixels))
        n_fp = int(rng.poisson(c.false_positives * c.noise)) if c.noise > 0 and boxes else 0
        for _ in range(n_fp):
            out.append(self._false_positive(boxes[int(rng.integers(len(boxes)))], rng, (w, h)))
        return out

    def _false_positive(self, near: GroundingBox, rng: np.random.Generator, size: tuple[int, int]) -> Detection:
        w, h = size
        x0, y0, x1, y1 = (float(v) for v in near.box)
        bw, bh = max(4.0, x1 - x0), max(4.0, y1 - y0)
        dx, dy = rng.normal(0, bw), rng.normal(0, bh * 0.3)
        box = (max(0.0, x0 + dx), max(0.0, y0 + dy), min(float(w), x1 + dx), min(float(h), y1 + dy))
        if box[2] <= box[0] or box[3] <= box[1]:
            box = (x0, y0, x1, y1)
        category = str(rng.choice(CONFUSABLE.get(near.category, (near.category,))))
        attributes = dict(near.attributes)
        if "color" in attributes:
            attributes["color"] = str(rng.choice(list(CONFUSABLE_COLORS)))
        pixels = near.pixels * (box[2] - box[0]) * (box[3] - box[1]) / max((x1 - x0) * (y1 - y0), 1.0)
        return Detection(category, attributes, box, float(rng.uniform(0.2, 0.5)), None, size, {"false_positive": True},
                         pixels)

