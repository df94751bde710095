"""Draw one route per task family of a built dataset into docs/images/route_<task>.png.

Run: python scripts/make_dataset_images.py DATASET_DIR   (e.g. after `rivervln dataset build --scale paper`)
"""

import sys
from pathlib import Path

from rivervln.data import RiverVLNDataset
from rivervln.data.show import save_route_figure
from rivervln.tasks import TASK_FAMILIES
from rivervln.tasks.splits import TRAIN

OUT = Path(__file__).resolve().parents[1] / "docs" / "images"


def main(root: str) -> None:
    ds = RiverVLNDataset(root)
    for task in TASK_FAMILIES:
        ep = next(e for e in ds.episodes(TRAIN) if e.meta["spec"]["task"] == task)
        save_route_figure(ep, OUT / f"route_{task}.png")
        print(f"{task}: {ep.route_id} -> {OUT / f'route_{task}.png'}")


if __name__ == "__main__":
    main(sys.argv[1])
