"""Draw grounding boxes or detections onto a frame (Pillow), for people to look at."""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from rivervln.sensors.camera import NETWORK_SIZE

CATEGORY_COLORS = {
    "bridge": (255, 170, 40), "bridge_opening": (255, 235, 0), "light_gate": (0, 255, 140),
    "direction_sign": (0, 220, 255), "buoy": (255, 90, 200),
}


def label_of(category: str, attributes: dict) -> str:
    parts = [attributes[k] for k in ("color", "side", "direction") if k in attributes]
    return " ".join([*map(str, parts), category.replace("bridge_opening", "opening")])


def draw_boxes(rgb: np.ndarray, boxes, min_pixels: int = 20) -> Image.Image:
    """A copy of ``rgb`` (H, W, 3) with each box (GroundingBox or Detection) outlined and labelled."""
    img = Image.fromarray(np.ascontiguousarray(rgb))
    draw = ImageDraw.Draw(img)
    scale = max(1, img.width // NETWORK_SIZE[0])  # line widths and type grow with the image
    font = overlay_font(10 * scale)
    for b in sorted(boxes, key=lambda b: b.category == "bridge_opening"):
        if getattr(b, "pixels", min_pixels) < min_pixels:
            continue
        color = CATEGORY_COLORS.get(b.category, (255, 70, 70))
        x0, y0, x1, y1 = b.box
        draw.rectangle((x0, y0, max(x0, x1 - 1), max(y0, y1 - 1)), outline=color, width=scale)
        text = label_of(b.category, b.attributes)
        th = 11 * scale
        ty = y0 - th if y0 >= th else y0 + 1
        tw = draw.textlength(text, font=font)
        draw.rectangle((x0, ty, x0 + tw + 2, ty + th), fill=(0, 0, 0))
        draw.text((x0 + 1, ty), text, fill=color, font=font)
    return img


def overlay_font(size: int):
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1 has one bitmap size only
        return ImageFont.load_default()
