"""``rivervln dagger``: imitation in closed loop (DAgger, Ross, Gordon and Bagnell 2011), resumable.

    OUT/round_0/                 the policy trained on the dataset alone (or ``--init``'s checkpoint)
    OUT/rollouts/r<k>/           round k's rollouts as a RiverVLN dataset (train split only) with their
                                 cached features; each route's ``source`` names the round, β, the learner
    OUT/round_<k>/               the policy trained on the dataset and rollouts r1..rk, warm-started from
                                 round k-1's
    OUT/selection/round_<k>/     its closed-loop episodes on the fixed Val selection set
    OUT/dagger.json              the run's inputs (a resume from others is refused) and one entry per
                                 finished round (data, β, epochs, Val SR, seconds)
    OUT/best/                    the round with the best Val SR (ties: the later round)

Round k rolls the round k-1 policy out on train routes, each decision the expert's with probability
β_k (the β-mixture of the early rounds), renders every visited state, labels it with the clean
expert's intent from that state (:mod:`rivervln.closed_loop.demonstrations`), aggregates and retrains.
Model selection is by closed-loop success rate on a fixed set of Val episodes (trial seeds that the
reported Val evaluation, trials 0-19, does not use), never by Teacher ADE, and never on Test-Unseen.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from rivervln.closed_loop import EpisodeSpec, episode_specs
from rivervln.data import RiverVLNDataset, RouteSpec, plan_routes
from rivervln.data.episode import INSTRUCTIONS_PER_ROUTE
from rivervln.data.finished_routes import check_finished_routes, clear_finished
from rivervln.data.format import FORMAT_NAME, FORMAT_VERSION
from rivervln.data.integrity import manifest_checksums, recorded_checksums
from rivervln.errors import ConfigError
from rivervln.evaluation.closed_loop_eval import evaluate_closed_loop
from rivervln.evaluation.episode_inputs import inputs_records
from rivervln.policies.run_inputs import checkpoint_content, dataset_sha256, differences
from rivervln.tasks import TASK_FAMILIES
from rivervln.tasks.splits import TEST_UNSEEN, TRAIN, VAL
from rivervln.utils.bounded_read import read_text_bounded
from rivervln.utils.folder_lock import exclusive_folder
from rivervln.utils.owned_outputs import LEDGER, ForeignOutputError, OwnedOutputs, json_with_keys

SELECTION_TRIAL_BASE = 1000  # selection episodes use trial seeds from here (the reported ones are 0..N-1)


@dataclass(frozen=True)
class DaggerConfig:
    rounds: int = 3
    betas: tuple[float, ...] = (0.5, 0.25, 0.0)  # round k uses betas[k-1], the last repeating
    init_epochs: int = 4  # round 0, on the dataset alone
    round_epochs: int = 2  # each later round, on the aggregate, warm-started
    routes: int = 0  # train routes rolled out per round (0: all), a seeded sample
    selection_trials: int = 3  # Val selection episodes per task
    workers: int = 2
    seed: int = 0

    def beta(self, k: int) -> float:
        return float(self.betas[min(k - 1, len(self.betas) - 1)])

    def validate(self) -> None:
        if self.rounds < 0 or self.init_epochs < 1 or self.round_epochs < 1 or self.selection_trials < 1:
            raise ConfigError("dagger: rounds >= 0, epochs >= 1 and selection trials >= 1")
        if not self.betas or not all(0.0 <= b <= 1.0 for b in self.betas):
            raise ConfigError(f"dagger: betas must be in [0, 1]; got {self.betas}")


def selection_specs(data: str | Path, trials: int) -> dict[str, list[EpisodeSpec]]:
    """The fixed Val selection set: ``trials`` episodes per task on the dataset's Val routes (the
    reported evaluation's cycling over routes and instructions, at trial seeds from SELECTION_TRIAL_BASE)."""
    manifest = RiverVLNDataset(data).manifest
    tasks = {s["task"] for s in manifest["specs"] if s["split"] == VAL}
    return {task: [dataclasses.replace(e, trial=SELECTION_TRIAL_BASE + e.trial)
                   for e in episode_specs(VAL, [task], trials, manifest["scale"], manifest["seed"])]
            for task in TASK_FAMILIES if task in tasks}


def select_sr(data: str | Path, out: Path, method: str, trials: int, workers: int):
    """A :data:`~rivervln.policies.training.Selector`: average closed-loop SR over the selection set."""
    groups = selection_specs(data, trials)

    def score(candidate: Path, epoch: int) -> float:
        where = out / f"epoch_{epoch}"
        if where.exists() or where.is_symlink():  # the candidate's weights are new: never reuse episodes
            _selection_made(where)
            shutil.rmtree(where)
        info = evaluate_closed_loop({method: candidate}, groups, where, workers=workers, progress=False)
        return float(info["aggregated"][method]["average"]["sr"])

    score.describes = {"by": "closed-loop Val SR", "trials": trials}  # what a resumed run's selection must be
    return score


def _selection_made(where: Path) -> None:
    """Refuse (:class:`ForeignOutputError`) to remove ``where`` unless it is a folder an evaluation made (its
    ledger of ``eval closed-loop`` there, or, without a ledger, its episodes' inputs records): not
    someone's folder, a file or a link at that name."""
    made = where.is_dir() and not where.is_symlink() and (not OwnedOutputs(where, "eval closed-loop").new
                                                          or bool(inputs_records(where)))
    if not made:
        raise ForeignOutputError(f"{where} was not made by the model selection's evaluation (no {LEDGER} of "
                                 "`rivervln eval closed-loop` there), so it is not removed: move it away, or choose "
                                 "another --out")


def train_routes(data: str | Path, count: int, seed: int, k: int) -> list[RouteSpec]:
    manifest = RiverVLNDataset(data).manifest
    specs = [r for r in plan_routes(manifest["scale"], manifest["seed"]) if r.split == TRAIN]
    if count and count < len(specs):
        pick = np.random.default_rng([seed, k, 23]).choice(len(specs), count, replace=False)
        specs = [specs[i] for i in sorted(pick)]
    return specs


LOG_FILE = "dagger.json"


def dagger_inputs(data: str | Path, method: str, cfg: DaggerConfig, train_cfg, init: str | Path | None) -> dict:
    """What a DAgger run's rounds are computed from (JSON-ready; its log keeps it): the dataset and ``--init``
    by their content, the method, the configuration but its rounds (a run may go on for more), workers and
    β (checked per finished round), and the training configuration but what each round sets."""
    return json.loads(json.dumps({
        "data": dataset_sha256(data), "method": method, "init": checkpoint_content(init),
        **{k: v for k, v in dataclasses.asdict(cfg).items() if k not in ("rounds", "workers", "betas")},
        "train": {k: v for k, v in dataclasses.asdict(train_cfg).items() if k not in ("epochs", "seed")}}))


@dataclass
class DaggerLog:
    owned: OwnedOutputs  # OUT's ledger: the log is written through it
    rounds: list[dict] = field(default_factory=list)
    inputs: dict | None = None  # the run's (dagger_inputs); None in a log that records none

    @classmethod
    def open(cls, owned: OwnedOutputs) -> DaggerLog:
        path = owned.root / LOG_FILE
        try:
            saved = json.loads(read_text_bounded(path, ConfigError, "DAgger log")) if path.exists() else {"rounds": []}
            rounds, inputs = saved["rounds"], saved.get("inputs")
        except (OSError, ValueError, RecursionError, KeyError, TypeError, AttributeError):
            rounds = inputs = None
        rows_ok = isinstance(rounds, list) and all(isinstance(r, dict) and type(r.get("round")) is int for r in rounds)
        if not rows_ok or not (inputs is None or isinstance(inputs, dict)):
            raise ConfigError(f"{path} is not the log of a DAgger run (unreadable, or no list of rounds); move it "
                              "away, or run into a new --out")
        return cls(owned, rounds, inputs)

    def check_inputs(self, inputs: dict, cfg: DaggerConfig) -> None:
        """Refuse (:class:`ConfigError`, naming each input that differs) to resume a run of other inputs, or
        of a log with finished rounds that records none: this run would report its rounds as its own."""
        fresh = f"run into a new --out, or delete {self.owned.root} to start over"
        if self.rounds and self.inputs is None:
            raise ConfigError(f"{self.owned.root / LOG_FILE} records no inputs of its run (a rivervln before they "
                              f"were kept wrote it), so its rounds cannot be told from another run's; {fresh}")
        differ = differences(self.inputs, inputs) if self.inputs is not None else []
        differ += [f"betas (round {r['round']}: {r.get('beta')} then, {cfg.beta(r['round'])} now)"
                   for r in sorted(self.rounds, key=lambda r: r["round"])
                   if 0 < r["round"] <= cfg.rounds and r.get("beta") != cfg.beta(r["round"])]
        if differ:
            raise ConfigError(f"{self.owned.root} holds the rounds of a DAgger run of another {'; '.join(differ)}: "
                              f"resuming it would report them as this run's; {fresh}")
        self.inputs = inputs

    def done(self, k: int) -> dict | None:
        return next((r for r in self.rounds if r["round"] == k), None)

    def add(self, entry: dict) -> None:
        self.rounds = [r for r in self.rounds if r["round"] != entry["round"]] + [entry]
        self.owned.write_json(LOG_FILE, {"inputs": self.inputs, "rounds": self.rounds})


def _own_outputs(out: Path, cfg: DaggerConfig, init, inputs: dict) -> tuple[OwnedOutputs, DaggerLog]:
    """OUT's ledger and the run's log, every file of a fixed name this run writes checked first: the log,
    each round's rollouts manifest, ``best/`` and (from ``--init``, while round 0 is not done) ``round_0/``,
    which it fills by copying; those folders are then the run's. A DAgger folder without a ledger but with
    its log keeps its outputs. The log's rounds must be of this run's ``inputs``
    (:meth:`DaggerLog.check_inputs`)."""
    owned = OwnedOutputs(out, "dagger")
    copied = ["best", *(["round_0"] if init is not None else [])]
    legacy = owned.new and json_with_keys(out / LOG_FILE, ("rounds",))
    if legacy:
        DaggerLog.open(owned).check_inputs(inputs, cfg)  # before the ledger is written
        owned.adopt([LOG_FILE, *(f"rollouts/r{k}/dataset.json" for k in range(1, cfg.rounds + 1))], copied)
    owned.check([LOG_FILE])
    log = DaggerLog.open(owned)
    log.check_inputs(inputs, cfg)
    if log.done(0) is not None:
        copied = copied[:1]
    owned.check([*(f"rollouts/r{k}/dataset.json" for k in range(1, cfg.rounds + 1)),
                 *(p.relative_to(out).as_posix() for folder in copied if (out / folder).is_dir()
                   for p in sorted((out / folder).rglob("*")) if not p.is_dir())])
    owned.claim(copied)
    return owned, log


def run_dagger(data: str | Path, out: str | Path, method: str, cfg: DaggerConfig, train_cfg, init: str | Path | None,
               progress: bool = True, echo=print) -> dict:
    """All rounds (resuming finished ones); returns the log. One writer at a time holds OUT; a file there
    of a name this run writes that no DAgger run wrote is refused before anything runs
    (:class:`~rivervln.utils.owned_outputs.ForeignOutputError`)."""
    cfg.validate()
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{out} is a file; --out must be a folder")
    with exclusive_folder(out, "dagger"):
        return _run_dagger(Path(data), out, method, cfg, train_cfg, init, progress, echo)


def _run_dagger(data: Path, out: Path, method: str, cfg: DaggerConfig, train_cfg, init, progress: bool,
                echo) -> dict:
    from rivervln.language.text_encoder import TextEncoder
    from rivervln.perception.backbone import backbone_from_name
    from rivervln.perception.backbone_spec import backbone_name_for
    from rivervln.perception.feature_cache import cache_features
    from rivervln.policies.registry import config_of
    from rivervln.policies.training import train

    owned, log = _own_outputs(out, cfg, init, dagger_inputs(data, method, cfg, train_cfg, init))
    policy = config_of(method)
    backbone_name = backbone_name_for(policy.visual_tokens)
    text = TextEncoder()
    roots: list[Path] = [data]
    previous: Path | None = Path(init) if init else None
    for k in range(cfg.rounds + 1):
        began = time.perf_counter()
        entry = log.done(k)
        if k > 0:
            roots.append(out / "rollouts" / f"r{k}")
        if entry is not None:
            previous = out / f"round_{k}"
            continue
        rollout_info = {}
        if k > 0:
            rollout_info = collect_round(data, roots[-1], previous, k, cfg, progress, owned)
            cache_features(roots[-1], backbone_from_name(backbone_name), progress=progress)
        ckpt = out / f"round_{k}"
        if k == 0 and init is not None:
            shutil.copytree(init, ckpt, dirs_exist_ok=True)
            best = {}
        else:
            selector = select_sr(data, out / "selection" / f"round_{k}", method, cfg.selection_trials, cfg.workers)
            epochs = cfg.init_epochs if k == 0 else cfg.round_epochs
            tc = replace(train_cfg, epochs=epochs, seed=cfg.seed)
            best = train(roots, ckpt, policy, tc, backbone_name, text, progress, init=previous, selector=selector)
        if "val_sr" not in best:  # an --init checkpoint: score it once
            best = best | {"val_sr": select_sr(data, out / "selection" / "round_0", method, cfg.selection_trials,
                                               cfg.workers)(ckpt, 0)}
        entry = {"round": k, "beta": cfg.beta(k) if k else None, "data": [str(r) for r in roots], **rollout_info,
                 "best_epoch": best.get("epoch"), "val_sr": best["val_sr"], "val_loss": best.get("val_loss"),
                 "val_teacher_ade": best.get("val_teacher_ade"), "seconds": round(time.perf_counter() - began, 1)}
        log.add(entry)
        echo(f"round {k}: " + (f"beta {entry['beta']:.2f}, {rollout_info['routes']} rollouts "
                               f"({rollout_info['frames']} frames, rollout success {rollout_info['success']:.2f}); "
                               if k else "") +
             f"Val SR {entry['val_sr']:.3f} (selection set) at epoch {entry['best_epoch']}; {entry['seconds']:.0f} s")
        previous = ckpt
    rounds = sorted((r for r in log.rounds if r["round"] <= cfg.rounds), key=lambda r: r["round"])  # this run's
    best = max(rounds, key=lambda r: (r["val_sr"], r["round"]))
    shutil.copytree(out / f"round_{best['round']}", out / "best", dirs_exist_ok=True,
                    ignore=shutil.ignore_patterns("last.pt", "candidate"))
    return {"rounds": rounds, "best_round": best["round"]}


def collect_round(data: Path, root: Path, learner: Path, k: int, cfg: DaggerConfig, progress: bool,
                  owned: OwnedOutputs | None = None) -> dict:
    """Roll round ``k``'s learner out on train routes into the dataset at ``root`` (resumable); its manifest
    is written through ``owned`` (the run's ledger; the root's when none is given)."""
    from rivervln.evaluation.dagger_jobs import RolloutJob, run_rollouts

    specs = train_routes(data, cfg.routes, cfg.seed, k)
    jobs = [RolloutJob(str(learner), EpisodeSpec(s, (k + s.index) % INSTRUCTIONS_PER_ROUTE,
                                                 2000 + 100 * k + s.index % 100),
                       f"r{k}_{s.route_id}", cfg.beta(k), k, str(root)) for s in specs]
    check_finished_routes(root, [j.route_id for j in jobs], recorded_checksums(root / "dataset.json"))
    summaries = list(tqdm(run_rollouts(jobs, cfg.workers), total=len(jobs), unit="rollout", disable=not progress,
                          desc=f"DAgger round {k} (beta {cfg.beta(k):.2f})"))
    written = [s for s in summaries if s is not None]
    manifest = {"format": FORMAT_NAME, "version": FORMAT_VERSION, "scale": f"dagger-r{k}", "seed": cfg.seed,
                "splits": {TRAIN: sorted(s["route_id"] for s in written), VAL: [], TEST_UNSEEN: []},
                "specs": [], "complete": True, "source": {"kind": "dagger", "round": k, "beta": cfg.beta(k),
                                                          "learner": str(learner), "data": str(data)},
                "episode_sha256": manifest_checksums(root, [s["route_id"] for s in written])}
    owned = owned or OwnedOutputs(root, "dagger")
    owned.write_json((root / "dataset.json").relative_to(owned.root).as_posix(), manifest)
    clear_finished(root, [j.route_id for j in jobs])  # the manifest vouches for the rollouts now
    return {"routes": len(written), "frames": int(sum(s["frames"] for s in written)),
            "success": float(np.mean([s["success"] for s in written])) if written else 0.0}
