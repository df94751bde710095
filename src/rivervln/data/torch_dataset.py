"""A torch ``Dataset`` of the paper's samples X_t = (O_t, M_t, I, z_t, G_t) with H = 20, and the targets.

One sample per (frame, instruction): the 4 instructions of a route share its frames. History is
oldest first with the current frame last; missing history (the route's first frames) is zero with
its mask False. ``load_images=False`` skips the JPEGs and gives the frames' global indices instead,
for training on cached backbone features.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from rivervln.data.format import IMAGE_SIZE
from rivervln.data.loader import RiverVLNDataset
from rivervln.tasks.intent import HISTORY
from rivervln.tasks.plan import PHASES


class RiverVLNSamples(Dataset):
    def __init__(self, root: str | Path, split: str, history: int = HISTORY, load_images: bool = True):
        self.ds = RiverVLNDataset(root)
        self.episodes = self.ds.episodes(split)
        self.history = int(history)
        self.load_images = load_images
        self.index: list[tuple[int, int, int]] = []
        self.frame_base: list[int] = []
        base = 0
        for e, ep in enumerate(self.episodes):
            self.frame_base.append(base)
            base += ep.n_frames
            for k in range(ep.n_frames):
                for j in range(len(ep.plans)):
                    self.index.append((e, k, j))
        self.n_frames = base

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, i: int) -> dict:
        e, k, j = self.index[i]
        ep = self.episodes[e]
        f = ep.frames
        h = self.history
        ks = np.arange(k - h + 1, k + 1)
        mask = ks >= 0
        ks = np.where(mask, ks, 0)
        motion = np.stack([f["dx"][ks], f["dy"][ks], f["dyaw"][ks]], -1).astype(np.float32)
        motion[~mask] = 0.0
        t = f["t"]
        dt = np.where(ks > 0, t[ks] - t[np.maximum(ks - 1, 0)], 0.0).astype(np.float32)
        dt[~mask] = 0.0
        plan = ep.plans[j]
        phase_index = int(f["phase_index"][k])
        sample = {
            "motion": torch.from_numpy(motion),
            "dt": torch.from_numpy(dt),  # s since the previous frame (0 for a route's first frame)
            "mask": torch.from_numpy(mask),
            "instruction": plan.instruction,
            "phase": torch.tensor(PHASES.index(plan.phases[phase_index].phase)),
            "phase_index": torch.tensor(phase_index),
            "phase_age": torch.tensor(int(ep.phase_ages[k])),  # frames since the true phase began
            "grounding": torch.from_numpy(ep.active_boxes[k].copy()),  # parsed once per route, not per sample
            "targets": torch.from_numpy(ep.targets(k).astype(np.float32)),
            "frame_ids": torch.from_numpy(np.where(mask, self.frame_base[e] + ks, -1)),
        }
        if self.load_images:
            width, height = IMAGE_SIZE
            imgs = np.zeros((h, height, width, 3), np.uint8)
            for slot in np.nonzero(mask)[0]:
                imgs[slot] = ep.image(int(ks[slot]))
            sample["images"] = torch.from_numpy(imgs).permute(0, 3, 1, 2)
        return sample
