"""``rivervln features``, ``train`` and ``dagger``: the learning commands (thin wrappers)."""

from __future__ import annotations

from pathlib import Path

import click

from rivervln.cli.common import COUNT, SEED, SMALL_COUNT, OutPath, friendly, removes_empty_out
from rivervln.policies.registry import METHOD_NAMES, config_of
from rivervln.tasks.splits import SPLITS

_DIR = click.Path(exists=True, file_okay=False, path_type=Path)


@click.command("features")
@click.argument("root", type=_DIR)
@click.option("--split", type=click.Choice(SPLITS), default=None,
              help="Only this split (default: all).")
@click.option("--batch", type=SMALL_COUNT, default=4, show_default=True)
@click.option("--backbone", "backbone_name", default=None,
              help="Backbone name, e.g. efficientnet-lite0-256x144-cols8 (default: the policies' backbone).")
@click.option("--workers", type=SMALL_COUNT, default=None,
              help="Processes, one route at a time each (default: one per core not busy now).")
@click.option("--threads", type=SMALL_COUNT, default=None,
              help="Threads per process (default: the cores not busy now, shared out among the workers).")
@friendly
def features_cmd(root: Path, split: str | None, batch: int, backbone_name: str | None, workers: int | None,
                 threads: int | None) -> None:
    """Cache the frozen backbone's per-frame features of a dataset (resumable)."""
    from rivervln.perception.backbone_spec import POLICY_BACKBONE, feature_dim
    from rivervln.perception.feature_cache import cache_features_of
    from rivervln.utils.parallel import free_cores

    name = backbone_name or POLICY_BACKBONE
    feature_dim(name)  # a name this rivervln knows (BackboneUnavailable otherwise), before any worker starts
    n = cache_features_of(root, name, split=split, batch=batch, workers=workers or free_cores(), threads=threads)
    click.echo(f"cached {n} frames of {root} with {name}")


@click.command("train")
@click.option("--data", "root", type=_DIR, required=True)
@click.option("--extra-data", "extra", type=_DIR, multiple=True,
              help="More datasets whose train split joins DIR's (e.g. DAgger rounds: OUT/rollouts/r1).")
@click.option("--method", type=click.Choice(list(METHOD_NAMES)), default="pgt-nav", show_default=True)
@click.option("--config", "config_name", type=click.Choice(["paper", "cpu"]), default="cpu", show_default=True)
@click.option("--epochs", type=COUNT, default=None, help="Override the config's epochs.")
@click.option("--seed", type=SEED, default=0, show_default=True)
@click.option("--init", type=_DIR, default=None, help="Start from this checkpoint (same method).")
@click.option("--select-sr", "select_trials", type=click.IntRange(0, 100_000), default=0, show_default=True,
              help="Select the epoch by closed-loop Val SR over this many episodes per task (0: by val loss).")
@click.option("--workers", type=SMALL_COUNT, default=2, show_default=True,
              help="Processes for the selection episodes.")
@click.option("--phases", type=click.Choice(["oracle", "online"]), default=None,
              help="Train on the true phases or on the online phase manager's (default: the config's).")
@click.option("--target-fix", is_flag=True,
              help="G_t also carries the target triangulated from its bearings (PGT-NAV; docs/models.md).")
@click.option("--out", "out", type=OutPath(file_okay=False, path_type=Path), required=True)
@friendly
@removes_empty_out
def train_cmd(root: Path, extra: tuple[Path, ...], method: str, config_name: str, epochs: int | None, seed: int,
              init: Path | None, select_trials: int, workers: int, phases: str | None, target_fix: bool,
              out: Path) -> None:
    """Train a policy on cached features (run `rivervln features DIR` first); resumes from OUT."""
    from rivervln.evaluation.dagger import select_sr
    from rivervln.language.text_encoder import TextEncoder
    from rivervln.perception.backbone_spec import backbone_name_for
    from rivervln.policies.configuration import FIX_GROUNDING_DIM
    from rivervln.policies.training import TrainConfig, train

    overrides = {"seed": seed} | ({"epochs": epochs} if epochs else {}) | ({"phases": phases} if phases else {})
    fix = {"target_fix": True, "grounding_dim": FIX_GROUNDING_DIM} if target_fix else {}
    policy = config_of(method, **fix)
    selector = select_sr(root, out / "selection", method, select_trials, workers) if select_trials else None
    best = train([root, *extra], out, policy, TrainConfig.named(config_name, **overrides),
                 backbone_name_for(policy.visual_tokens), TextEncoder(), init=init, selector=selector)
    sr = f" Val SR {best['val_sr']:.3f}" if "val_sr" in best else ""
    click.echo(f"{method}: best epoch {best.get('epoch')} val loss {best.get('val_loss', float('nan')):.4f} "
               f"teacher ADE {best.get('val_teacher_ade', float('nan')):.3f} m{sr} -> {out}")


@click.command("dagger")
@click.option("--data", "root", type=_DIR, required=True, help="The dataset (with cached features).")
@click.option("--method", type=click.Choice(list(METHOD_NAMES)), default="pgt-nav", show_default=True)
@click.option("--out", type=OutPath(file_okay=False, path_type=Path), required=True)
@click.option("--rounds", type=click.IntRange(0, 100_000), default=3, show_default=True)
@click.option("--betas", default="0.5,0.25,0", show_default=True,
              help="Per round, the share of the expert's decisions in the rollouts (the last repeats).")
@click.option("--routes", type=click.IntRange(0, 100_000), default=0, show_default=True,
              help="Train routes rolled out per round (0: all).")
@click.option("--init-epochs", type=COUNT, default=4, show_default=True)
@click.option("--round-epochs", type=COUNT, default=2, show_default=True)
@click.option("--selection-trials", type=COUNT, default=3, show_default=True,
              help="Val episodes per task for the closed-loop model selection.")
@click.option("--init", type=_DIR, default=None, help="Round 0's checkpoint (skips training round 0).")
@click.option("--config", "config_name", type=click.Choice(["paper", "cpu"]), default="cpu", show_default=True)
@click.option("--workers", type=SMALL_COUNT, default=2, show_default=True)
@click.option("--seed", type=SEED, default=0, show_default=True)
@friendly
@removes_empty_out
def dagger_cmd(root: Path, method: str, out: Path, rounds: int, betas: str, routes: int, init_epochs: int,
               round_epochs: int, selection_trials: int, init: Path | None, config_name: str, workers: int,
               seed: int) -> None:
    """DAgger: roll the policy out on train routes, label every visited state with the expert's intent,
    aggregate, retrain; select each round by closed-loop Val SR (resumable)."""
    from rivervln.errors import ConfigError
    from rivervln.evaluation.dagger import DaggerConfig, run_dagger
    from rivervln.policies.training import TrainConfig

    try:
        beta_values = tuple(float(b) for b in betas.split(","))
    except ValueError:
        raise ConfigError(f"--betas must be comma-separated numbers in [0, 1]; got {betas!r}") from None
    cfg = DaggerConfig(rounds, beta_values, init_epochs, round_epochs, routes, selection_trials, workers, seed)
    result = run_dagger(root, out, method, cfg, TrainConfig.named(config_name), init, echo=click.echo)
    click.echo(f"best round {result['best_round']} -> {out / 'best'}")


LEARNING_COMMANDS = (features_cmd, train_cmd, dagger_cmd)
