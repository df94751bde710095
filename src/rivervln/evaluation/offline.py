"""Offline evaluation, the paper's protocol (§IV-B, Table I):

- **Teacher ADE** (m): from the ground-truth anchor at every frame, the mean distance between the six
  predicted and true waypoints. **Anchor Yaw Err** (°): the heading error at W3.
- **Recursive rollout**: the first anchor is the ground-truth start; each next decision is anchored at
  the previous decision's predicted W3 (≈3 m later, i.e. 3 frames on), while the inputs (features,
  motion history, grounding) stay on the recorded trajectory. **Rec. ADE / Rec. FDE** (m): mean and
  final distance of the anchors from the recorded poses; **Exec. Yaw Err** (°): their mean heading error.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch.utils.data import DataLoader

from rivervln.data.format import DatasetFormatError
from rivervln.geometry import accumulate_increments, compose, wrap_angle
from rivervln.policies.feature_samples import FeatureSamples, collate
from rivervln.policies.inputs import PolicyInputs
from rivervln.policies.registry import METHODS

EXEC_INDEX = 2  # W3
STRIDE = 3  # frames (≈ m) between decisions in the rollout
PAPER_TABLE_I = {  # Teacher ADE, Anchor Yaw Err, Rec. ADE, Rec. FDE, Exec. Yaw Err
    "gnm-style": (0.0696, 7.8054, 6.2387, 6.5177, 8.0644),
    "vint-style": (0.0476, 11.2238, 9.8883, 10.2982, 11.7040),
    "no-phase": (0.1247, 13.9324, 13.3150, 13.8202, 14.4716),
    "no-temporal": (0.1269, 13.9265, 13.7390, 14.2165, 14.4441),
    "no-grounding": (0.0557, 9.1439, 6.7696, 7.0825, 9.5724),
    "pgt-nav": (0.0858, 3.2770, 2.8171, 2.9080, 3.4283),
}
NAMES = {m.name: m.label for m in METHODS.values()}



def checkpoint_samples(root, split: str, checkpoint, directory, text_encoder, history: int | None = None):
    """The samples of ``split`` of the dataset ``root`` that the loaded ``checkpoint`` (from ``directory``)
    reads: its backbone's cached features, its history (or ``history``) and its G_t (with the target fix
    where it was trained with one); a :class:`DatasetFormatError` saying which backbone it needs where the
    cached features are not of the width its model takes."""
    data = FeatureSamples(root, split, checkpoint.meta["backbone"], text_encoder,
                          history=history or checkpoint.policy.history, target_fix=bool(checkpoint.policy.target_fix))
    check_feature_width(data, checkpoint, directory, root)
    return data


def check_feature_width(data: FeatureSamples, checkpoint, directory, root) -> None:
    """The cached features of ``data`` are as wide as ``checkpoint``'s model reads (visual_dim x
    visual_tokens); :class:`DatasetFormatError` naming the backbone it needs otherwise (its model would
    fail on them with a shape error)."""
    policy, backbone = checkpoint.policy, checkpoint.meta["backbone"]
    width, expected = int(data.features.shape[1]), policy.visual_dim * policy.visual_tokens
    if width != expected:
        raise DatasetFormatError(f"{root}: the cached features are {width} wide per frame, but {directory} "
                                 f"({checkpoint.method}) reads {expected}: it needs features of backbone {backbone}; "
                                 f"run `rivervln features {root} --backbone {backbone}` (delete "
                                 f"{root}/features/{backbone} first if it holds another backbone's)")


def score_runs(root, split: str, runs=None, echo=print) -> dict:
    """Table I's rows (:func:`evaluate_offline`) of every method's checkpoint in ``runs`` (default: the
    shipped ones) on ``split`` of the dataset ``root``, caching first the features of each backbone a
    checkpoint reads where ``root`` lacks them (``echo`` says so: a bring-your-own run's dataset has
    only what ``rivervln features`` made)."""
    from pathlib import Path

    from rivervln.language.text_encoder import TextEncoder
    from rivervln.perception.feature_cache import cache_features_of
    from rivervln.policies import checkpoint
    from rivervln.policies.factory import SHIPPED_CHECKPOINTS
    from rivervln.utils.parallel import free_cores

    runs = Path(runs) if runs is not None else SHIPPED_CHECKPOINTS
    loaded = checkpoint.load_runs(runs)
    for backbone in dict.fromkeys(ck.meta["backbone"] for ck in loaded.values()):
        n = cache_features_of(root, backbone, split=split, workers=free_cores(), redo_damaged=False)  # the reader
        # names a damaged file (and the command that caches it again), never replaces it behind the user's back
        if n:
            echo(f"cached {n} frames of {root} with {backbone}, the backbone of "
                 f"{', '.join(m for m, ck in loaded.items() if ck.meta['backbone'] == backbone)}")
    text = TextEncoder()
    return {m: evaluate_offline(ck.model, checkpoint_samples(root, split, ck, runs / m, text))
            for m, ck in loaded.items()}


@torch.no_grad()
def evaluate_offline(model, data: FeatureSamples, batch: int = 64) -> dict:
    model.eval()
    preds, trues = [], []
    for b in DataLoader(data, batch_size=batch, shuffle=False, collate_fn=collate):
        preds.append(model(PolicyInputs.from_batch(b)))
        trues.append(b["targets"])
    pred, true = torch.cat(preds), torch.cat(trues)
    _check_finite(pred, true, data)
    wp_p, wp_t = accumulate_increments(pred, torch), accumulate_increments(true, torch)
    teacher = torch.linalg.norm(wp_p[..., :2] - wp_t[..., :2], dim=-1).mean().item()
    yaw = wrap_angle(wp_p[:, EXEC_INDEX, 2].numpy() - wp_t[:, EXEC_INDEX, 2].numpy())
    rec = _recursive(pred.numpy(), data)
    return {"teacher_ade": teacher, "anchor_yaw_err": float(np.degrees(np.abs(yaw)).mean()), **rec}


def _check_finite(pred: torch.Tensor, true: torch.Tensor, data: FeatureSamples) -> None:
    """A table of NaN is no result: name the first sample whose prediction or target is not finite."""
    for name, values in (("target", true), ("prediction", pred)):
        bad = ~torch.isfinite(values.reshape(len(values), -1)).all(dim=1)
        if bad.any():
            e, k, j = data.index[int(torch.nonzero(bad)[0])]
            route = data.episodes[e].route_id
            hint = ("its frame table's poses" if name == "target" else
                    "its cached features, frame table or the checkpoint's weights")
            raise DatasetFormatError(f"route {route}, frame {k}, instruction {j}: the {name} is not finite (NaN or "
                                     f"inf); {int(bad.sum())} of {len(values)} samples are so. Check {hint}.")


def _recursive(pred: np.ndarray, data: FeatureSamples) -> dict:
    """Roll each (route, instruction) out from its ground-truth start with the per-frame predictions."""
    by_key = {key: i for i, key in enumerate(data.index)}
    ade, fde, yaw_err = [], [], []
    for e, ep in enumerate(data.episodes):
        poses = ep.poses
        for j in range(len(ep.plans)):
            anchor = poses[0].copy()
            errs, yaws = [], []
            for k in range(0, ep.n_frames - STRIDE, STRIDE):
                w3 = accumulate_increments(pred[by_key[(e, k, j)]][None], np)[0, EXEC_INDEX]
                anchor = compose(anchor, w3)
                truth = poses[k + STRIDE]
                errs.append(math.dist(anchor[:2], truth[:2]))
                yaws.append(abs(wrap_angle(float(anchor[2] - truth[2]))))
            if errs:
                ade.append(np.mean(errs))
                fde.append(errs[-1])
                yaw_err.append(np.degrees(np.mean(yaws)))
    return {"rec_ade": float(np.mean(ade)), "rec_fde": float(np.mean(fde)), "exec_yaw_err": float(np.mean(yaw_err))}


def table_markdown(results: dict[str, dict], with_paper: bool = True) -> str:
    head = "| Method | Teacher ADE (m) | Anchor Yaw Err. (°) | Rec. ADE (m) | Rec. FDE (m) | Exec. Yaw Err. (°) |"
    lines = [head + (" Paper (same columns) |" if with_paper else ""),
             "| --- | ---: | ---: | ---: | ---: | ---: |" + (" --- |" if with_paper else "")]
    for method in PAPER_TABLE_I:
        if method not in results:
            continue
        r = results[method]
        row = (f"| {NAMES[method]} | {r['teacher_ade']:.4f} | {r['anchor_yaw_err']:.2f} | {r['rec_ade']:.2f} | "
               f"{r['rec_fde']:.2f} | {r['exec_yaw_err']:.2f} |")
        if with_paper:
            row += " " + " / ".join(f"{v:g}" for v in PAPER_TABLE_I[method]) + " |"
        lines.append(row)
    return "\n".join(lines)
