"""The one builder of a policy's inputs X_t = (O_t, M_t, I, z_t, G_t), for training and online alike.

:func:`policy_sample` takes one decision's raw pieces: the latest n <= H visual features and motion
increments (oldest first, the current observation last; increments body-frame dx m, dy m, dyaw rad),
the instruction embedding, the phase name and G_t, and lays them out as the model reads them: padded
to H at the front with the mask False there, the phase as its index, G_t in the policy's form
(:meth:`Grounding.for_policy`). Training samples (``feature_samples``) and a family's processor
(``processor_*.py``, what a closed-loop ``PolicyAgent`` decides with) both call it, so what a model
learns from and what it is fed online cannot drift.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import torch

from rivervln.perception.grounding import Grounding
from rivervln.tasks.plan import PHASES


@dataclass
class PolicyInputs:
    """A batch: visual (B, H, Dv), motion (B, H, 4) (dx m, dy m, dyaw rad, speed m/s; a model reads its
    ``motion_dim`` first columns), mask (B, H) bool, text (B, Dt), phase (B,) long, grounding (B, Dg),
    phase_age (B,) m travelled since the phase began (None: 0)."""

    visual: torch.Tensor
    motion: torch.Tensor
    mask: torch.Tensor
    text: torch.Tensor
    phase: torch.Tensor
    grounding: torch.Tensor
    phase_age: torch.Tensor | None = None

    @classmethod
    def from_batch(cls, b: dict) -> PolicyInputs:
        """From a collated batch of :class:`~rivervln.policies.feature_samples.FeatureSamples`."""
        return cls(b["visual"], b["motion"], b["mask"], b["text"], b["phase"], b["grounding"], b.get("phase_age"))

    def last(self, h: int) -> PolicyInputs:
        """Only the latest ``h`` observations (for H = 1, the ablation without temporal context)."""
        return replace(self, visual=self.visual[:, -h:], motion=self.motion[:, -h:], mask=self.mask[:, -h:])


def motion_tokens(increments, dt) -> torch.Tensor:
    """(n, 4) motion observations: the body-frame increments (dx m, dy m, dyaw rad) since the previous
    observation and the speed over it (m/s; 0 where ``dt`` (s) is 0, a route's first observation).
    Observations are one per metre of travel, so the speed is what says how fast the vessel goes."""
    inc, dt = _f32(increments), _f32(dt)
    speed = torch.where(dt > 0, torch.hypot(inc[:, 0], inc[:, 1]) / dt.clamp(min=1e-6), torch.zeros_like(dt))
    return torch.cat([inc, speed[:, None]], 1)


def policy_sample(visual, motion, text, phase: str, grounding: Grounding | np.ndarray, history: int,
                  dt=None, phase_age: float = 0.0, grounding_memory: bool = False) -> dict[str, torch.Tensor]:
    """One sample's tensors: visual (H, Dv), motion (H, 4) (:func:`motion_tokens`; ``motion`` (n, 3)
    increments and ``dt`` (n,) s, default all 0), mask (H,), text (Dt,), phase (), grounding (Dg,)
    (from a :class:`Grounding`: with ``grounding_memory`` its full vector, last sighting included, else
    ``for_policy()``'s; or that vector already made),
    phase_age () m travelled since the phase began (in training the true phase's frames, one per metre;
    online the phase manager's distance)."""
    visual, text = _f32(visual), _f32(text)
    motion = motion_tokens(motion, np.zeros(len(motion)) if dt is None else dt)
    n = len(visual)
    if n == 0 or n > history or len(motion) != n:
        raise ValueError(f"need 1..{history} visual features and as many motion increments; got {n} and {len(motion)}")
    padded_v = torch.zeros((history, visual.shape[1]), dtype=torch.float32)
    padded_m = torch.zeros((history, 4), dtype=torch.float32)
    mask = torch.zeros(history, dtype=torch.bool)
    padded_v[history - n:], padded_m[history - n:], mask[history - n:] = visual, motion, True
    return {"visual": padded_v, "motion": padded_m, "mask": mask, "text": text,
            "phase": torch.tensor(PHASES.index(phase)),
            "grounding": torch.from_numpy(_grounding_vector(grounding, grounding_memory)),
            "phase_age": torch.tensor(float(phase_age))}


def _grounding_vector(g: Grounding | np.ndarray, grounding_memory: bool) -> np.ndarray:
    return g.policy_vector(grounding_memory) if isinstance(g, Grounding) else np.asarray(g, np.float32)


def _f32(x) -> torch.Tensor:
    return x.float() if torch.is_tensor(x) else torch.from_numpy(np.asarray(x, np.float32))


def collate(items: list[dict]) -> dict:
    """Stack samples (dicts of equal-shaped tensors) into a batch."""
    return {k: torch.stack([it[k] for it in items]) for k in items[0]}


def batch_of_one(sample: dict[str, torch.Tensor]) -> PolicyInputs:
    return PolicyInputs.from_batch(collate([sample]))
