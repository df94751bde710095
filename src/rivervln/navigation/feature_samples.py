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
        ids = s["frame_ids"]
        visual = torch.where((ids >= 0)[:, None], self.features[ids.clamp(min=0)], torch.zeros(()))
        step = ep.plans[j].phases[int(s["phase_index"])]
        return {"visual": visual, "motion": s["motion"], "mask": s["mask"], "text": self.text[s["instruction"]],
                "phase": s["phase"], "grounding": self._grounding(s["grounding"], step, i), "targets": s["targets"],
                "target_visible": s["grounding"][4]}

    def _grounding(self, annotated: torch.Tensor, step, i: int) -> torch.Tensor:
        rng = np.random.default_rng([self.seed, i])
        box, visible = annotated[:4].numpy().astype(float), bool(annotated[4] > 0.5)
        if visible and rng.random() < GROUNDING_MISS * self.noise:
            visible = False
        if visible:
            w, h = box[2] - box[0], box[3] - box[1]
            box = np.clip(box + rng.normal(0, GROUNDING_JITTER * self.noise, 4) * np.array([w, h, w, h]), 0, 1)
            g = Grounding(True, tuple(box), float(rng.uniform(0.6, 1.0)), **step_ids(step))
        else:
            g = Grounding(False, **step_ids(step))
        return torch.from_numpy(g.for_policy().vector())  # the policy's form of G_t, one home


def collate(items: list[dict]) -> dict:
    return {k: torch.stack([it[k] for it in items]) for k in items[0]}
