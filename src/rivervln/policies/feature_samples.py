"""Training samples on cached features: the policy's inputs for every (frame, instruction) of a split.

Visual features come from the feature cache, instruction embeddings from the text encoder (once per
instruction), the phase is the true phase (training only), and G_t is the annotated target box with
the simulated detector's kind of noise (jitter, occasional misses), seeded per sample so an epoch is
reproducible. With ``phases="online"`` the phase, its age and G_t are instead what the online phase
manager makes of the frames' simulated detections (:mod:`rivervln.perception.online_phases`), the
closed loop's inputs, while the loss still weights by the true phase; ``grounding_memory`` keeps G_t's
last sighting of a target that left the view, as the manager's grounder remembers it. ``target_fix``
adds the target triangulated from its bearings (:mod:`rivervln.perception.target_fix`): the manager's
online, else the annotated target's over the simulated detector's boxes (``oracle_fixes``). With
``phase_age_jitter`` j > 0 the phase age (m since the phase began) is shifted by U(-j/2, j), the online
phase manager's
kind of timing error (it enters a phase up to ~30 m early or ~10 m late against the oracle in
closed-loop Val episodes).
"""

from __future__ import annotations

import bisect
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset
from tqdm import tqdm

from rivervln.data.torch_dataset import RiverVLNSamples
from rivervln.perception.feature_cache import load_features
from rivervln.perception.grounding import Grounding, step_ids
from rivervln.perception.online_phases import OnlinePhases, online_phases, oracle_fixes
from rivervln.perception.target_fix import with_fix
from rivervln.policies.inputs import collate, policy_sample
from rivervln.policies.processor import IncrementStats
from rivervln.tasks.intent import HISTORY
from rivervln.tasks.plan import PHASES

__all__ = ["FeatureSamples", "collate"]

GROUNDING_MISS = 0.08  # probability the (visible) target is reported missing, at grounding_noise 1
GROUNDING_JITTER = 0.06  # box edge jitter, fraction of the box side, at grounding_noise 1
PHASE_SOURCES = ("oracle", "online")  # where a sample's phase, phase age and G_t come from


class FeatureSamples(Dataset):
    """The samples of ``split`` of one dataset ``root``, or of several (a list: a dataset and its DAgger
    rounds, aggregated), on their cached ``backbone`` features."""

    def __init__(self, root: str | Path | list, split: str, backbone: str, text_encoder, *, history: int = HISTORY,
                 grounding_noise: float = 1.0, seed: int = 0, phase_age_jitter: float = 0.0, phases: str = "oracle",
                 grounding_memory: bool = False, progress: bool = False, target_fix: bool = False):
        if phases not in PHASE_SOURCES:
            raise ValueError(f"phases must be one of {PHASE_SOURCES}; got {phases!r}")
        if grounding_memory and phases != "online":
            raise ValueError("G_t with a memory exists only with phases='online' (the oracle's G_t has none)")
        roots = list(root) if isinstance(root, (list, tuple)) else [root]
        self.parts = [RiverVLNSamples(r, split, history=history, load_images=False) for r in roots]
        self.history = int(history)
        feats, self.starts, self.offsets, self.episodes, self.index = [], [0], [], [], []
        for r, part in zip(roots, self.parts, strict=True):
            self.offsets.append(sum(len(f) for f in feats))  # the part's first row in self.features
            feats += [load_features(r, backbone, ep.route_id, ep.n_frames) for ep in part.episodes]
            self.index += [(e + len(self.episodes), k, j) for e, k, j in part.index]  # episode ids across parts
            self.episodes += part.episodes
            self.starts.append(len(self.index))
        self.features = torch.from_numpy(np.concatenate(feats).astype(np.float16))  # float32 per sample
        texts = sorted({p.instruction for ep in self.episodes for p in ep.plans})
        self.text = dict(zip(texts, text_encoder.encode(texts), strict=True))
        self.grounding_noise, self.seed = float(grounding_noise), int(seed)
        self.phase_age_jitter = float(phase_age_jitter)
        self.online: list[list[OnlinePhases]] | None = None  # per episode, per instruction
        self.fixes: list[np.ndarray] | None = None  # per episode (n_frames, 3): the oracle G_t's target fix
        if phases == "online":
            self.online = [online_phases(ep, self.seed, self.grounding_noise, grounding_memory, target_fix=target_fix)
                           for ep in tqdm(self.episodes, desc=f"{split}: online phases", disable=not progress,
                                          leave=False)]
        elif target_fix:
            self.fixes = [oracle_fixes(ep, self.seed, self.grounding_noise)
                          for ep in tqdm(self.episodes, desc=f"{split}: target fixes", disable=not progress,
                                         leave=False)]

    def __len__(self) -> int:
        return self.starts[-1]

    def increment_stats(self) -> IncrementStats:
        """The processor's statistics: per-metre increments of every frame but each route's first (the
        inputs), and every frame's six targets (the outputs)."""
        inc = [np.stack([ep.frames["dx"][1:], ep.frames["dy"][1:], ep.frames["dyaw"][1:]], -1)
               for ep in self.episodes]
        return IncrementStats.from_increments(np.concatenate(inc),
                                              np.concatenate([ep.intent_targets for ep in self.episodes]))

    def one_instruction_per_frame(self, seed: int) -> list[int]:
        """Sample indices with one seeded instruction per (route, frame), in index order."""
        keys = np.array([e * 1_000_000 + k for e, k, _ in self.index], dtype=np.int64)
        perm = np.random.default_rng(seed).permutation(len(keys))
        _, first = np.unique(keys[perm], return_index=True)
        return sorted(perm[first].tolist())

    def __getitem__(self, i: int) -> dict:
        p = bisect.bisect_right(self.starts, i) - 1
        part = self.parts[p]
        s = part[i - self.starts[p]]
        e, k, j = part.index[i - self.starts[p]]
        ep = part.episodes[e]
        valid = s["mask"]
        if self.online is None:
            step = ep.plans[j].phases[int(s["phase_index"])]
            phase, grounding, age = PHASES[int(s["phase"])], self._grounding(s["grounding"], step, i), s["phase_age"]
            if self.fixes is not None:
                grounding = with_fix(grounding.policy_vector(), self.fixes[self.index[i][0]][k])
        else:
            o = self.online[self.index[i][0]][j]  # self.index holds the episode id across parts
            phase, age, grounding = PHASES[int(o.phase[k])], o.age[k], o.grounding[k]
        item = policy_sample(self.features[s["frame_ids"][valid] + self.offsets[p]], s["motion"][valid],
                             self.text[s["instruction"]], phase, grounding, self.history, s["dt"][valid],
                             self._phase_age(float(age), i))
        return item | {"targets": s["targets"], "target_visible": s["grounding"][4], "loss_phase": s["phase"]}

    def _phase_age(self, age: float, i: int) -> float:
        if self.phase_age_jitter <= 0:
            return float(age)
        shift = np.random.default_rng([self.seed, i, 1]).uniform(-0.5 * self.phase_age_jitter, self.phase_age_jitter)
        return max(0.0, age + float(shift))

    def _grounding(self, annotated: torch.Tensor, step, i: int) -> Grounding:
        rng = np.random.default_rng([self.seed, i])
        box, visible = annotated[:4].numpy().astype(float), bool(annotated[4] > 0.5)
        if visible and rng.random() < GROUNDING_MISS * self.grounding_noise:
            visible = False
        if visible:
            w, h = box[2] - box[0], box[3] - box[1]
            jitter = rng.normal(0, GROUNDING_JITTER * self.grounding_noise, 4)
            box = np.clip(box + jitter * np.array([w, h, w, h]), 0, 1)
            return Grounding(True, tuple(box), float(rng.uniform(0.6, 1.0)), **step_ids(step))
        return Grounding(False, **step_ids(step))
