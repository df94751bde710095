"""Training: AdamW with gradient accumulation, best-Val checkpoints, resumable, seeded, logged.

    OUT/config.json        } the best-Val checkpoint (policies/checkpoint.py): method, policy config, processor
    OUT/model.safetensors  } statistics (from the train split), train config, the datasets (by name and
                           content), backbone, the best epoch's metrics; the weights in safetensors
    OUT/last.pt            model + optimiser + epoch + best + the run's inputs, to resume (policies/run_inputs.py);
                           a torch file of plain tensors and strings, read with ``weights_only=True``
    OUT/metrics.csv        one row per epoch: train loss, val loss, val teacher ADE (m)
"""

from __future__ import annotations

import csv
import json
import math
import time
from collections.abc import Callable
from copy import deepcopy
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import torch
from torch.utils.data import DataLoader, Subset
from tqdm import tqdm

from rivervln.config import check_ranges, from_dict, quoted
from rivervln.errors import CheckpointError, ConfigError, TrainingDiverged
from rivervln.geometry import accumulate_increments
from rivervln.policies import checkpoint
from rivervln.policies.configuration import PolicyConfig
from rivervln.policies.feature_samples import PHASE_SOURCES, FeatureSamples, collate
from rivervln.policies.inputs import PolicyInputs
from rivervln.policies.losses import trajectory_loss
from rivervln.policies.modeling import build_policy
from rivervln.policies.processor import IncrementStats
from rivervln.policies.registry import method_of
from rivervln.policies.run_inputs import differences, distinct_datasets, extra_datasets_hold_train, training_inputs
from rivervln.policies.weight_checks import MAX_ELEMENT_BYTES, TORCH_FILE_SLACK, tensor_problem, zip_problem
from rivervln.tasks.splits import TRAIN, VAL
from rivervln.utils.atomic import atomic_write
from rivervln.utils.bounded_read import regular_file
from rivervln.utils.folder_lock import exclusive_folder

# Each training setting's range: outside it a run would never end, never step, or compute nothing meaningful.
TRAIN_BOUNDS = {"epochs": (1, 100_000), "batch": (1, 65_536), "grad_accum": (1, 4_096), "lr": (1e-9, 1.0),
                "weight_decay": (0.0, 1.0), "seed": (0, 2**32 - 1), "grounding_noise": (0.0, 100.0),
                "phase_age_jitter": (0.0, 1_000.0)}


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
    phase_age_jitter: float = 0.0  # m; > 0: the phase ages shift by U(-j/2, j), as the online phase manager's
    # do (j = 20 is worse in closed loop: bare stops overshoot; docs/history.md)
    one_instruction_per_frame: bool = False  # per epoch, one of a frame's (four) instructions, seeded
    phases: str = "oracle"  # a sample's phase, phase age and G_t: the true ones, or the online phase manager's
    # on the frames' simulated detections (perception/online_phases.py)

    def __post_init__(self) -> None:
        check_ranges(self, TRAIN_BOUNDS, flags=("one_instruction_per_frame",),
                     integers=("epochs", "batch", "grad_accum", "seed"), where="training config")
        if self.phases not in PHASE_SOURCES:
            raise ConfigError(f"training config: phases must be one of {list(PHASE_SOURCES)}; got {self.phases!r:.40}")

    @classmethod
    def named(cls, name: str, **overrides) -> TrainConfig:
        presets = {"paper": {}, "cpu": {"name": "cpu", "epochs": 4, "batch": 32, "grad_accum": 1, "lr": 3e-4,
                                      "one_instruction_per_frame": True}}
        if name not in presets:
            raise ConfigError(f"unknown training config {name!r}; choose one of {list(presets)}")
        return replace(cls(), **(presets[name] | overrides))


Selector = Callable[[Path, int], float]


def train(root: str | Path | list, out: str | Path, policy: PolicyConfig, cfg: TrainConfig, backbone: str,
          text_encoder, progress: bool = True, init: str | Path | None = None,
          selector: Selector | None = None) -> dict:
    """Train ``policy`` on the train split of DIR (or of several: a list, a dataset first and then its
    DAgger rounds), validate on the first's val split; resume from OUT/last.pt if present.

    ``init``: a checkpoint of the same method to start from (its weights and processor statistics).
    ``selector``: the model selection. Called after each epoch with a candidate checkpoint directory
    and the epoch, it returns a score, higher better (closed-loop Val SR); the best score (ties: the
    lower val loss) is kept. Without it the lowest val loss is kept. One writer at a time holds OUT
    (:func:`~rivervln.utils.folder_lock.exclusive_folder`)."""
    roots = list(root) if isinstance(root, (list, tuple)) else [root]
    distinct_datasets(roots)  # before OUT is made
    extra_datasets_hold_train(roots)
    with exclusive_folder(out, "train"):
        return _train(roots, Path(out), policy, cfg, backbone, text_encoder, progress, init, selector)


def _train(roots: list, out: Path, policy: PolicyConfig, cfg: TrainConfig, backbone: str, text_encoder, progress: bool,
           init, selector) -> dict:
    if policy.grounding_memory and cfg.phases != "online":
        raise ConfigError("a policy with grounding_memory learns from the online phase manager's G_t: train it "
                          "with phases 'online' (`rivervln train --phases online`)")
    out = Path(out)
    method = method_of(policy)
    if method is None:
        raise ConfigError(f"{policy} is no registered method's configuration; see rivervln.policies.registry")
    inputs = training_inputs(roots, method, policy, cfg, backbone, init,
                             None if selector is None else getattr(selector, "describes", "custom"))
    saved = _check_resumable(out, inputs, cfg, selected=selector is not None, limit=resume_limit(policy))
    out.mkdir(parents=True, exist_ok=True)
    data = {split: FeatureSamples(roots if split == TRAIN else roots[0], split, backbone, text_encoder,
                                  history=policy.history, grounding_noise=cfg.grounding_noise, seed=cfg.seed,
                                  phase_age_jitter=cfg.phase_age_jitter, phases=cfg.phases,
                                  grounding_memory=policy.grounding_memory, progress=progress,
                                  target_fix=policy.target_fix)
            for split in (TRAIN, VAL)}
    torch.manual_seed(cfg.seed)
    if init is not None:
        start = checkpoint.load(init, backbone=backbone)
        if start.method != method:
            raise ConfigError(f"--init {init} is a {start.method} checkpoint; this run trains {method}")
        stats, model = start.stats, start.model
    else:
        stats = data[TRAIN].increment_stats()
        model = build_policy(policy, stats)
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    state = {"epoch": 0, "best": None}
    key = (lambda row: (-row["val_sr"], row["val_loss"])) if selector else (lambda row: (row["val_loss"],))
    if saved is not None:
        try:
            model.load_state_dict(saved["model"])
        except RuntimeError:
            raise ConfigError(f"{out / 'last.pt'} holds another model's weights, so this run cannot resume it; "
                              f"train into a new OUT or delete {out}") from None
        try:
            opt.load_state_dict(saved["optim"])
        except (ValueError, KeyError, TypeError, RuntimeError) as exc:
            raise CheckpointError(f"{out / 'last.pt'}: its optimiser state does not fit this model "
                                  f"({type(exc).__name__}); delete it to start over, or train into a new OUT") from None
        state = {"epoch": saved["epoch"], "best": saved["best"]}
        _keep_rows_up_to(out / "metrics.csv", state["epoch"])
    # a fresh run's resume state of epoch 0, written before its first epoch's outputs (below), so that a run
    # stopped inside that epoch (its candidate or selection episodes written, no last.pt yet) resumes as itself
    start = None if saved is not None else _resume_payload(model, opt, 0, None, inputs, copy=True)
    for epoch in range(state["epoch"] + 1, cfg.epochs + 1):
        began = time.perf_counter()
        torch.manual_seed(cfg.seed * 7919 + epoch)  # dropout draws per epoch: a resumed run matches an unbroken one
        epoch_data = data[TRAIN]
        if cfg.one_instruction_per_frame:
            epoch_data = Subset(epoch_data, data[TRAIN].one_instruction_per_frame(cfg.seed * 1000 + epoch))
        loader = DataLoader(epoch_data, batch_size=cfg.batch, shuffle=True, collate_fn=collate,
                            generator=torch.Generator().manual_seed(cfg.seed * 1000 + epoch))
        model.train()
        total, n = 0.0, 0
        opt.zero_grad()
        for step, b in enumerate(tqdm(loader, desc=f"epoch {epoch}", disable=not progress, leave=False)):
            pred = model(PolicyInputs.from_batch(b))
            loss = trajectory_loss(pred, b["targets"], b["loss_phase"], b["target_visible"])["total"]
            (loss / cfg.grad_accum).backward()
            if (step + 1) % cfg.grad_accum == 0 or step + 1 == len(loader):
                opt.step()
                opt.zero_grad()
            total, n = total + loss.item() * len(b["phase"]), n + len(b["phase"])
        val = evaluate_teacher(model, data[VAL], cfg.batch)
        row = {"epoch": epoch, "train_loss": total / max(n, 1), **val, "seconds": time.perf_counter() - began}
        if not all(math.isfinite(row[k]) for k in ("train_loss", "val_loss")):
            raise TrainingDiverged(f"epoch {epoch}: train loss {row['train_loss']}, val loss {row['val_loss']}; no "
                                   "checkpoint of it is kept. Check the features for NaN (`rivervln features` "
                                   "again) or lower the learning rate")
        save = {"method": method, "policy": policy, "stats": stats, "train": asdict(cfg), "data": list(roots),
                "backbone": backbone}
        if start is not None:
            atomic_write(out / "last.pt", lambda tmp, last=start: torch.save(last, tmp))
            start = None
        if selector is not None:
            candidate = out / "candidate"
            checkpoint.save(candidate, model, **save, best=row)
            row["val_sr"] = float(selector(candidate, epoch))
        _log(out / "metrics.csv", row)
        if state["best"] is None or key(row) < key(state["best"]):
            state["best"] = row
            checkpoint.save(out, model, **save, best=row)
        last = _resume_payload(model, opt, epoch, state["best"], inputs)
        atomic_write(out / "last.pt", lambda tmp, last=last: torch.save(last, tmp))
    return state["best"] or {}


def _resume_payload(model, opt, epoch: int, best: dict | None, inputs: dict, copy: bool = False) -> dict:
    """What ``last.pt`` holds after ``epoch`` epochs (0: none yet); ``copy``: of the tensors as they are now,
    not views that the next optimiser steps change."""
    model_state, optim_state = model.state_dict(), opt.state_dict()
    if copy:
        model_state = {k: v.detach().clone() for k, v in model_state.items()}
        optim_state = deepcopy(optim_state)
    return {"model": model_state, "optim": optim_state, "epoch": epoch,
            "best": json.dumps(best), "inputs": json.dumps(inputs)}


def _keep_rows_up_to(path: Path, epoch: int) -> None:
    """Drop the metrics rows of epochs after ``epoch``: a run stopped between an epoch's row and its resume
    state logged a row that the resumed run logs again."""
    if not path.exists():
        return
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        return
    column = rows[0].index("epoch") if "epoch" in rows[0] else None
    kept = [rows[0]] + [r for r in rows[1:] if column is None or (r[column].isdigit() and int(r[column]) <= epoch)]
    if len(kept) < len(rows):
        def write(tmp, kept=kept):
            with open(tmp, "w", newline="") as fh:
                csv.writer(fh).writerows(kept)
        atomic_write(path, write)


@torch.no_grad()
def evaluate_teacher(model, data: FeatureSamples, batch: int = 32) -> dict:
    """Val loss and Teacher ADE (m): waypoints from the ground-truth anchor, mean over the six; on
    one (fixed, seeded) instruction per frame, as an epoch of the ``cpu`` recipe sees them."""
    model.eval()
    loss = ade = 0.0
    n = 0
    for b in DataLoader(Subset(data, data.one_instruction_per_frame(0)), batch_size=max(batch, 128), shuffle=False,
                        collate_fn=collate):
        pred = model(PolicyInputs.from_batch(b))
        loss += trajectory_loss(pred, b["targets"], b["loss_phase"], b["target_visible"])["total"].item() * len(pred)
        wp_p, wp_t = accumulate_increments(pred, torch), accumulate_increments(b["targets"], torch)
        ade += torch.linalg.norm(wp_p[..., :2] - wp_t[..., :2], dim=-1).mean(1).sum().item()
        n += len(pred)
    return {"val_loss": loss / max(n, 1), "val_teacher_ade": ade / max(n, 1)}


def load_trained(directory: str | Path):
    """(model, PolicyConfig) of a training run's checkpoint, its training config validated too (an agent
    loads a policy with :func:`rivervln.policies.factory.load_policy`)."""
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


# What a run writes, but last.pt; and model.pt, checkpoint format v2's weights, which a run would leave beside its own
TRAIN_OUTPUTS = ("model.safetensors", "model.pt", "config.json", "metrics.csv", "candidate", "selection")
MAX_EPOCH = 100_000  # as many as `train --epochs` takes
RESUME_COPIES = 5  # a resume state holds the model and AdamW's moments (2, or 3 with amsgrad) and steps: at most 5x


def resume_limit(policy: PolicyConfig) -> int:
    """The most bytes a run of ``policy`` can write to ``last.pt``, uncompressed: its model's and optimiser's
    tensors, every value float64, and the pickle and records around them."""
    return MAX_ELEMENT_BYTES * RESUME_COPIES * checkpoint.policy_elements(policy, IncrementStats.nominal()) \
        + TORCH_FILE_SLACK


def _check_resumable(out: Path, inputs: dict, cfg: TrainConfig, selected: bool = False,
                     limit: int | None = None) -> dict | None:
    """The resume state of OUT's run (None where there is none), refused before any data is loaded where it
    is another run's: started from other inputs (:func:`~.run_inputs.differences` names them), or of no
    recorded inputs; and an OUT that holds a checkpoint, a metrics log, a candidate or selection episodes
    no resumable run wrote (a finished or shipped one, or someone's file: no ``last.pt`` beside it), which
    this run would overwrite or add to."""
    last = out / "last.pt"
    if not last.exists():
        theirs = [n for n in TRAIN_OUTPUTS if (out / n).exists() or (out / n).is_symlink()]
        if theirs:
            raise ConfigError(f"{out} holds {', '.join(theirs)} that this run did not write (no last.pt of a run "
                              "to resume); train into a new OUT, or move them away")
        return None
    saved = _resume_state(last, cfg, limit=limit)
    fresh = f"train into a new --out, or delete {out} to start over"
    if saved["inputs"] is None:
        raise ConfigError(f"{last} records no inputs of its run (a rivervln before they were kept wrote it), so "
                          f"this run cannot tell whether it would continue another run as its own; {fresh}")
    differ = differences(saved["inputs"], inputs)
    if differ:
        raise ConfigError(f"{last} is the resume state of a run of another {'; '.join(differ)}: resuming it would "
                          f"report that run as this one; {fresh}")
    problem = _best_problem(saved["best"], saved["epoch"], selected)  # the same run: its selection's row
    if problem:
        raise CheckpointError(f"{last}: damaged resume state ({problem}); a run never saves one: delete it to start "
                              "over, or train into a new OUT")
    return saved


def _resume_state(path: Path, cfg: TrainConfig, selected: bool = False, limit: int | None = None) -> dict:
    """``last.pt`` as {"model", "optim", "epoch" (an int in [0, the run's epochs]), "best" (dict or None),
    "inputs" (dict, or None where it records none)}; a file that is not one (not a regular file, larger than
    ``limit`` bytes or of zip members that would inflate past it (:func:`resume_limit`), truncated, another
    kind, missing keys, an epoch that is no count or past the run's epochs, a best row of NaN or without what
    the model selection compares, weights or optimiser moments of NaN, of a complex, integer or boolean
    dtype) is a :class:`CheckpointError`."""
    if limit is not None:
        try:
            size = regular_file(path, CheckpointError, "resume state").st_size  # a FIFO blocked torch.load
        except OSError as exc:  # a folder, no permission
            raise CheckpointError(f"{path}: unreadable resume state ({exc.strerror or type(exc).__name__}); delete "
                                  "it to start over, or train into a new --out") from None
        problem = f"{size:,} bytes, more than the {limit:,} this run's model and optimiser state can be" \
            if size > limit else zip_problem(path, limit, "this run's model and optimiser state")
        if problem:
            raise CheckpointError(f"{path}: damaged resume state ({problem}); it is no resume state of this run: "
                                  "delete it to start over, or train into a new --out")
    try:
        saved = torch.load(path, weights_only=True)
        epoch, best, inputs = saved["epoch"], saved["best"], saved.get("inputs")
        state = {"model": saved["model"], "optim": saved["optim"], "epoch": epoch,
                 "best": json.loads(best) if best else None, "inputs": json.loads(inputs) if inputs else None}
    except Exception as exc:  # torch.load raises many kinds for a damaged file
        raise CheckpointError(f"{path}: damaged resume state ({type(exc).__name__}); delete it to start over, "
                              "or train into a new OUT") from None
    epoch = state["epoch"]
    if type(epoch) is not int or not 0 <= epoch <= MAX_EPOCH or not isinstance(state["model"], dict) \
            or not isinstance(state["optim"], dict) or not (state["best"] is None or isinstance(state["best"], dict)) \
            or not (state["inputs"] is None or isinstance(state["inputs"], dict)):
        raise CheckpointError(f"{path}: damaged resume state (epoch {str(epoch)[:40]}, or parts of the wrong kind); "
                              "delete it to start over, or train into a new OUT")
    if epoch > cfg.epochs:
        raise CheckpointError(f"{path}: the resume state is at epoch {epoch}, past this run's {cfg.epochs} epochs; "
                              f"train into a new OUT, or with --epochs {epoch} or more to continue it")
    problem = _best_problem(state["best"], state["epoch"], selected) or _bad_tensor(state["model"], "model") \
        or _bad_tensor(state["optim"], "optimiser")
    if problem:
        raise CheckpointError(f"{path}: damaged resume state ({problem}); a run never saves one: delete it to start "
                              "over, or train into a new OUT")
    return state


BEST_KEYS = ("epoch", "train_loss", "val_loss")  # what every epoch's row has (the model selection reads them)


def _best_problem(best: dict | None, epoch: int, selected: bool) -> str | None:
    """What is wrong with a resume state's best row, if anything: none after an epoch ran, a key the
    model selection compares missing, a number not finite (a NaN best is never beaten, so the best
    model would never be saved again), an epoch not among those run."""
    if best is None:
        return "no best row after an epoch" if epoch else None
    needed = (*BEST_KEYS, "val_sr") if selected else BEST_KEYS
    missing = [k for k in needed if k not in best]
    if missing:
        return f"the best row lacks {missing}"
    for key, value in best.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            return f"the best row's {key} is {value!r:.40}, not a finite number"
    if best["epoch"] != int(best["epoch"]) or not 1 <= best["epoch"] <= epoch:
        return f"the best row's epoch {best['epoch']!r} is not one of the epochs run (1 to {epoch})"
    return None


MAX_STATE_DEPTH = 8  # levels of a resume state's model or optimiser state (AdamW's: 4)


def _bad_tensor(state, name: str) -> str | None:
    """The first tensor of a (nested) state that is not a finite float of a weight's dtype (NaN, infinities,
    a complex, integer or boolean dtype: :func:`~.weight_checks.tensor_problem`), or a number of the
    optimiser's settings that is not finite, named; None if there is none."""
    todo = [(state, name, 0)]
    while todo:
        node, where, depth = todo.pop()
        if depth > MAX_STATE_DEPTH:
            return f"its {name} state is nested more than {MAX_STATE_DEPTH} levels deep"
        items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, (list, tuple)) else ()
        for key, value in items:
            if torch.is_tensor(value):
                if (problem := tensor_problem(str(key), value)) is not None:
                    return f"its {where} state's {problem}"
            elif isinstance(value, float) and not math.isfinite(value):
                return f"its {where} state's {quoted(key)} is {value}, not a finite number"
            elif isinstance(value, (dict, list, tuple)):
                todo.append((value, f"{where}[{quoted(key)}]", depth + 1))
    return None
