"""Regenerate the camera images in docs/images/ (python scripts/make_images.py).

Frames of one world per family, seen from the river upstream of a bridge, a light gate and a fork's
direction sign, with the grounding boxes drawn; plus the native 1280x720 view toward each bridge.
"""

from pathlib import Path

import numpy as np
from PIL import Image

from rivervln.sensors import CameraModel, Renderer
from rivervln.sensors.overlay import draw_boxes
from rivervln.world import sample_world

OUT = Path(__file__).resolve().parents[1] / "docs" / "images"
WORLDS = ((11, "urban"), (1, "rural"), (3, "industrial"))


def view_before(world, category, distance=22.0):
    objs = world.objects_of(category)
    if not objs:
        return None
    obj = objs[0]
    return world.branch(obj.branch).pose_at(max(1.0, obj.s - distance))


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    rows = []
    with Renderer(CameraModel.network()) as small, Renderer(CameraModel.native()) as big:
        for seed, family in WORLDS:
            world = sample_world(seed, family=family)
            tiles = []
            for renderer in (small, big):
                renderer.load_world(world)
                renderer.randomize(seed)
            for category in ("bridge", "light_gate", "direction_sign"):
                pose = view_before(world, category)
                frame = small.render(pose)
                tiles.append(np.asarray(draw_boxes(frame.rgb, frame.boxes, min_pixels=40)))
            rows.append(np.concatenate(tiles, 1))
            frame = big.render(view_before(world, "bridge", 30.0))
            draw_boxes(frame.rgb, frame.boxes, min_pixels=200).save(OUT / f"{family}_bridge_1280x720.png")
    Image.fromarray(np.concatenate(rows, 0)).save(OUT / "gallery_512x288.png")


if __name__ == "__main__":
    main()
