"""Training samples on cached features: the policy's inputs for every (frame, instruction) of a split.

Visual features come from the feature cache, instruction embeddings from the text encoder (once per
instruction), the phase is the true phase (training only), and G_t is the annotated target box with
the simulated detector's kind of noise (jitter, occasional misses), seeded per sample so an epoch is
reproducible.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from rivervln.data.torch_dataset import RiverVLNSamples
from rivervln.navigation.feature_cache import load_features
from rivervln.navigation.grounding import Grounding, step_ids
from rivervln.navigation.policy_inputs import collate, policy_sample
from rivervln.navigation.processor import IncrementStats
from rivervln.tasks.plan import PHASES

__all__ = ["FeatureSamples", "collate"]

GROUNDING_MISS = 0.08  # probability the (visible) target is reported missing, at noise 1
GROUNDING_JITTER = 0.06  # box edge jitter, fraction of the box side, at noise 1


class FeatureSamples(Dataset):
    def __init__(self, root: str | Path, split: str, backbone: str, text_encoder, history: int = 20,
                 noise: float = 1.0, seed: int = 0):
        self.samples = RiverVLNSamples(root, split, history=history, load_images=False)
        per_route = [load_features(root, backbone, ep.route_id, ep.n_frames) for ep in self.samples.episodes]
        self.features = torch.from_numpy(np.concatenate(per_route).astype(np.float32))
        texts = sorted({p.instruction for ep in self.samples.episodes for p in ep.plans})
        self.text = dict(zip(texts, text_encoder.encode(texts), strict=True))
        self.noise, self.seed = float(noise), int(seed)

    def __len__(self) -> int:
        return len(self.samples)

    def increment_stats(self) -> IncrementStats:
        """The processor's statistics: per-metre increments of every frame but each route's first."""
        inc = [np.stack([ep.frames["dx"][1:], ep.frames["dy"][1:], ep.frames["dyaw"][1:]], -1)
               for ep in self.samples.episodes]
        return IncrementStats.from_increments(np.concatenate(inc))

    def one_instruction_per_frame(self, seed: int) -> list[int]:
        """Sample indices with one seeded instruction per (route, frame), in index order."""
        keys = np.array([e * 1_000_000 + k for e, k, _ in self.samples.index], dtype=np.int64)
        perm = np.random.default_rng(seed).permutation(len(keys))
        _, first = np.unique(keys[perm], return_index=True)
        return sorted(perm[first].tolist())

    def __getitem__(self, i: int) -> dict:
        s = self.samples[i]
        e, k, j = self.samples.index[i]
        ep = self.samples.episodes[e]
        valid = s["mask"]
        step = ep.plans[j].phases[int(s["phase_index"])]
        item = policy_sample(self.features[s["frame_ids"][valid]], s["motion"][valid], self.text[s["instruction"]],
                             PHASES[int(s["phase"])], self._grounding(s["grounding"], step, i), self.samples.history)
        return item | {"targets": s["targets"], "target_visible": s["grounding"][4]}

    def _grounding(self, annotated: torch.Tensor, step, i: int) -> Grounding:
        rng = np.random.default_rng([self.seed, i])
        box, visible = annotated[:4].numpy().astype(float), bool(annotated[4] > 0.5)
        if visible and rng.random() < GROUNDING_MISS * self.noise:
            visible = False
        if visible:
            w, h = box[2] - box[0], box[3] - box[1]
            box = np.clip(box + rng.normal(0, GROUNDING_JITTER * self.noise, 4) * np.array([w, h, w, h]), 0, 1)
            return Grounding(True, tuple(box), float(rng.uniform(0.6, 1.0)), **step_ids(step))
        return Grounding(False, **step_ids(step))
