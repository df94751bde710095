"""Training: AdamW with gradient accumulation, best-Val checkpoints, resumable, seeded, logged.

    OUT/config.json        method, policy config, processor statistics (from the train split), train
                           config, data, backbone, the best epoch's metrics (navigation/checkpoint.py)
    OUT/model.pt           the best-Val weights (a plain state dict; load with ``weights_only=True``)
    OUT/last.pt            model + optimiser + epoch + best, to resume
    OUT/metrics.csv        one row per epoch: train loss, val loss, val teacher ADE (m)
"""

from __future__ import annotations

import csv
import json
import os
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import torch
from torch.utils.data import DataLoader, Subset
from tqdm import tqdm

from rivervln.config import from_dict
from rivervln.errors import ConfigError
from rivervln.geometry import accumulate_increments
from rivervln.navigation import checkpoint
from rivervln.navigation.feature_samples import FeatureSamples, collate
from rivervln.navigation.losses import trajectory_loss
from rivervln.navigation.policy_config import PolicyConfig
from rivervln.navigation.policy_models import PolicyInputs, build_policy
from rivervln.navigation.registry import method_of


@dataclass(frozen=True)
class TrainConfig:
    """``paper``: the paper's recipe. ``cpu``: fewer epochs for a 2-core machine (see docs/models.md)."""

    name: str = "paper"
    epochs: int = 200
    batch: int = 8
    grad_accum: int = 4
    lr: float = 1e-4
    weight_decay: float = 1e-4
    seed: int = 0
    grounding_noise: float = 1.0
    one_instruction_per_frame: bool = False  # per epoch, one of a frame's (four) instructions, seeded


    @classmethod
    def named(cls, name: str, **overrides) -> TrainConfig:
        presets = {"paper": {}, "cpu": {"name": "cpu", "epochs": 4, "batch": 32, "grad_accum": 1, "lr": 3e-4,
                                      "one_instruction_per_frame": True}}
        if name not in presets:
            raise ConfigError(f"unknown training config {name!r}; choose one of {list(presets)}")
        return replace(cls(), **(presets[name] | overrides))



def train(root: str | Path, out: str | Path, policy: PolicyConfig, cfg: TrainConfig, backbone: str,
          text_encoder, progress: bool = True) -> dict:
    """Train ``policy`` on DIR's train split, select on val; resume from OUT/last.pt if present."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    method = method_of(policy)
    if method is None:
        raise ConfigError(f"{policy} is no registered method's configuration; see rivervln.navigation.registry")
    data = {s: FeatureSamples(root, s, backbone, text_encoder, policy.history, cfg.grounding_noise, cfg.seed)
            for s in ("train", "val")}
    stats = data["train"].increment_stats()
    torch.manual_seed(cfg.seed)
    model = build_policy(policy, stats)
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    state = {"epoch": 0, "best_val": float("inf"), "best": None}
    if (out / "last.pt").exists():
        saved = torch.load(out / "last.pt", weights_only=True)
        model.load_state_dict(saved["model"])
        opt.load_state_dict(saved["optim"])
        state = {"epoch": int(saved["epoch"]), "best_val": float(saved["best_val"]),
                 "best": json.loads(saved["best"]) if saved["best"] else None}
    for epoch in range(state["epoch"] + 1, cfg.epochs + 1):
        start = time.perf_counter()
        torch.manual_seed(cfg.seed * 7919 + epoch)  # dropout draws per epoch: a resumed run matches an unbroken one
        epoch_data = data["train"]
        if cfg.one_instruction_per_frame:
            epoch_data = Subset(epoch_data, data["train"].one_instruction_per_frame(cfg.seed * 1000 + epoch))
        loader = DataLoader(epoch_data, batch_size=cfg.batch, shuffle=True, collate_fn=collate,
                            generator=torch.Generator().manual_seed(cfg.seed * 1000 + epoch))
        model.train()
        total, n = 0.0, 0
        opt.zero_grad()
        for step, b in enumerate(tqdm(loader, desc=f"epoch {epoch}", disable=not progress, leave=False)):
            pred = model(PolicyInputs.from_batch(b))
            loss = trajectory_loss(pred, b["targets"], b["phase"], b["target_visible"])["total"]
            (loss / cfg.grad_accum).backward()
            if (step + 1) % cfg.grad_accum == 0 or step + 1 == len(loader):
                opt.step()
                opt.zero_grad()
            total, n = total + loss.item() * len(b["phase"]), n + len(b["phase"])
        val = evaluate_teacher(model, data["val"], cfg.batch)
        row = {"epoch": epoch, "train_loss": total / max(n, 1), **val, "seconds": time.perf_counter() - start}
        _log(out / "metrics.csv", row)
        if val["val_loss"] < state["best_val"]:
            state["best_val"], state["best"] = val["val_loss"], row
            checkpoint.save(out, model, method, policy, stats, train=asdict(cfg), data=str(root), backbone=backbone,
                            best=row)
        torch.save({"model": model.state_dict(), "optim": opt.state_dict(), "epoch": epoch,
                    "best_val": state["best_val"], "best": json.dumps(state["best"])}, out / ".last.pt")
        os.replace(out / ".last.pt", out / "last.pt")
    return state["best"] or {}


@torch.no_grad()
def evaluate_teacher(model, data: FeatureSamples, batch: int = 32) -> dict:
    """Val loss and Teacher ADE (m): waypoints from the ground-truth anchor, mean over the six."""
    model.eval()
    loss = ade = 0.0
    n = 0
    for b in DataLoader(data, batch_size=batch, shuffle=False, collate_fn=collate):
        pred = model(PolicyInputs.from_batch(b))
        loss += trajectory_loss(pred, b["targets"], b["phase"], b["target_visible"])["total"].item() * len(pred)
        wp_p, wp_t = accumulate_increments(pred, torch), accumulate_increments(b["targets"], torch)
        ade += torch.linalg.norm(wp_p[..., :2] - wp_t[..., :2], dim=-1).mean(1).sum().item()
        n += len(pred)
    return {"val_loss": loss / max(n, 1), "val_teacher_ade": ade / max(n, 1)}


def load_policy(directory: str | Path):
    """(model, PolicyConfig) from a checkpoint directory, validated (see :mod:`.checkpoint`)."""
    ck = checkpoint.load(directory)
    from_dict(TrainConfig, ck.meta["train"], where="train config")
    return ck.model, ck.policy


def _log(path: Path, row: dict) -> None:
    new = not path.exists()
    with path.open("a", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(row))
        if new:
            w.writeheader()
        w.writerow({k: (f"{v:.6f}" if isinstance(v, float) else v) for k, v in row.items()})
