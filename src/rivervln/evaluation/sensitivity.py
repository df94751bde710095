"""Input sensitivity: does a policy use what it is given? (``rivervln eval sensitivity``)

For each method, on one instruction per frame of a split (teacher-forced, from the ground-truth
anchor): Teacher ADE (m, the mean distance of the six predicted waypoints from the true ones) and
the lateral W6 error (m, |y| of the sixth waypoint in the anchor's body frame, y left), with the
true inputs and with one input replaced at a time:

- visual features shuffled across the frames of a batch (batches are drawn across routes),
- the motion history (and its mask) of another sample,
- the instruction embedding of another sample (another route's, almost always),
- G_t zeroed (no target),

plus two rows that use no model: "repeat the last increment" and "straight 1 m". A model whose
numbers do not move when an input is replaced does not use that input; a model no better than the
"repeat" row copies its motion history (the copycat problem, Wen et al. 2020).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch
from torch.utils.data import DataLoader, Subset

from rivervln.errors import ConfigError
from rivervln.geometry import accumulate_increments
from rivervln.policies.feature_samples import FeatureSamples, collate
from rivervln.policies.inputs import PolicyInputs
from rivervln.policies.registry import METHODS

VARIANTS = ("true inputs", "visual shuffled", "motion from another sample", "instruction from another sample",
            "grounding zeroed")
NO_MODEL = ("repeat the last increment", "straight 1 m")


def _errors(pred: torch.Tensor, target: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    wp_p, wp_t = accumulate_increments(pred, torch), accumulate_increments(target, torch)
    ade = torch.linalg.norm(wp_p[..., :2] - wp_t[..., :2], dim=-1).mean(1)
    return ade, (wp_p[:, -1, 1] - wp_t[:, -1, 1]).abs()


def _variant(x: PolicyInputs, name: str, perm: torch.Tensor) -> PolicyInputs:
    if name == "visual shuffled":
        return replace(x, visual=x.visual[perm])
    if name == "motion from another sample":
        both = x.mask[perm] & x.mask  # history slots present in both samples
        return replace(x, motion=x.motion[perm] * both[..., None], mask=both)
    if name == "instruction from another sample":
        return replace(x, text=x.text[perm])
    if name == "grounding zeroed":
        return replace(x, grounding=torch.zeros_like(x.grounding))
    return x


@torch.no_grad()
def evaluate_sensitivity(models: dict[str, torch.nn.Module], data: FeatureSamples, batch: int = 256,
                         seed: int = 0) -> dict[str, dict[str, dict]]:
    """method (and the no-model rows) -> variant -> {"teacher_ade", "lateral_w6", "samples"} (m)."""
    for m in models.values():
        m.eval()
    subset = Subset(data, data.one_instruction_per_frame(seed))
    loader = DataLoader(subset, batch_size=batch, shuffle=True, collate_fn=collate,
                        generator=torch.Generator().manual_seed(seed))
    sums: dict[tuple[str, str], np.ndarray] = {}
    gen = torch.Generator().manual_seed(seed + 1)

    def add(key, pred, target):
        ade, lat = _errors(pred, target)
        sums[key] = sums.get(key, np.zeros(3)) + np.array([ade.sum().item(), lat.sum().item(), len(ade)])

    for b in loader:
        x, target = PolicyInputs.from_batch(b), b["targets"]
        n = len(target)
        if n < 2:  # nothing to swap with
            continue
        perm = (torch.arange(n) + torch.randint(1, n, (1,), generator=gen)) % n  # never the sample itself
        for method, model in models.items():
            xm = x.last(model.cfg.history) if hasattr(model, "cfg") else x  # each model's own history length
            for v in VARIANTS:
                add((method, v), model(_variant(xm, v, perm)), target)
        last = torch.where(x.mask[:, -1:, None], x.motion[:, -1:, :3], torch.tensor([1.0, 0.0, 0.0]))
        add(("no model", NO_MODEL[0]), last.expand(-1, target.shape[1], -1), target)
        add(("no model", NO_MODEL[1]), torch.tensor([1.0, 0.0, 0.0]).expand_as(target), target)
    out: dict[str, dict[str, dict]] = {}
    for (method, v), (ade, lat, count) in sums.items():
        out.setdefault(method, {})[v] = {"teacher_ade": ade / count, "lateral_w6": lat / count, "samples": int(count)}
    return out


def common_backbone(loaded: dict, runs) -> str:
    """The one backbone every checkpoint in ``runs`` (``checkpoint.load_runs``'s) was trained on: the
    sensitivity runs them all on one cache of features; checkpoints of several are a :class:`ConfigError`."""
    backbones = {m: ck.meta["backbone"] for m, ck in loaded.items()}
    if len(set(backbones.values())) != 1:
        by = ", ".join(f"{m}: {b}" for m, b in sorted(backbones.items()))
        raise ConfigError(f"the checkpoints in {runs} were trained on features of different backbones ({by}); "
                          "the sensitivity compares methods on one backbone's features: pass a --runs folder whose "
                          "checkpoints share one (`rivervln eval offline` scores each on its own)")
    return next(iter(backbones.values()))


def sensitivity_markdown(results: dict[str, dict[str, dict]], labels: dict[str, str] | None = None) -> str:
    """The table; methods are named by their registry labels unless ``labels`` says otherwise."""
    labels = {m.name: m.label for m in METHODS.values()} | (labels or {})
    lines = ["| Method | Inputs | Teacher ADE (m) | Δ vs true | Lateral W6 error (m) | Δ vs true |",
             "| --- | --- | ---: | ---: | ---: | ---: |"]
    for method, rows in results.items():
        base = rows.get("true inputs")
        for v, r in rows.items():
            d_ade = f"{r['teacher_ade'] - base['teacher_ade']:+.3f}" if base and v != "true inputs" else ""
            d_lat = f"{r['lateral_w6'] - base['lateral_w6']:+.3f}" if base and v != "true inputs" else ""
            lines.append(f"| {labels.get(method, method)} | {v} | {r['teacher_ade']:.3f} | {d_ade} | "
                         f"{r['lateral_w6']:.3f} | {d_lat} |")
    return "\n".join(lines)
