"""``rivervln`` command line: thin wrappers over the library, no logic of their own."""

from __future__ import annotations

import json
from pathlib import Path

import click

from rivervln.cli.common import (
    COUNT,
    MAIN_EPILOG,
    SEED,
    SMALL_COUNT,
    FiniteRange,
    InterruptibleGroup,
    OutPath,
    executor_options,
    foxglove_option,
    parse_pose,
    runtime_option,
)
from rivervln.cli.common import friendly as _friendly
from rivervln.cli.common import removes_empty_out as _removes_empty_out
from rivervln.cli.ecosystem import DATASET_COMMANDS, ECOSYSTEM_COMMANDS
from rivervln.cli.language import EVAL_LANGUAGE_COMMANDS, LANGUAGE_COMMANDS
from rivervln.cli.learning import LEARNING_COMMANDS
from rivervln.cli.report_command import REPORT_COMMANDS
from rivervln.cli.setup_commands import SETUP_COMMANDS
from rivervln.data.builder import SCALES, TINY_SCALE
from rivervln.policies.registry import METHOD_NAMES
from rivervln.tasks.splits import TEST_UNSEEN, VAL
from rivervln.utils.atomic import atomic_write_all, json_writer, write_json_atomic

EVAL_SPLITS = (VAL, TEST_UNSEEN)  # the splits the evaluations score (the policies learn on train)


@click.group(cls=InterruptibleGroup, context_settings={"help_option_names": ["-h", "--help"]}, epilog=MAIN_EPILOG)
@click.version_option(package_name="rivervln")
def main() -> None:
    """RiverVLN: long-horizon vision-language navigation for unmanned surface vehicles on rivers."""


for _command in LEARNING_COMMANDS + LANGUAGE_COMMANDS + SETUP_COMMANDS + ECOSYSTEM_COMMANDS + REPORT_COMMANDS:
    main.add_command(_command)


@main.group()
def world() -> None:
    """Procedural river worlds: sample, inspect, draw."""


@world.command("sample")
@click.option("--seed", type=click.IntRange(min=0), required=True, help="Random seed (same seed, same world).")
@click.option("--family", type=click.Choice(["urban", "rural", "industrial"]), default=None,
              help="World family (landmark mix and bridge styles); default: drawn from the seed.")
@click.option("--forks", type=click.IntRange(0, 2), default=1, show_default=True, help="Number of forks.")
@click.option("--length", type=FiniteRange(150.0, 350.0), default=None, help="Target channel length in metres.")
@click.option("--out", "out", type=OutPath(dir_okay=False, path_type=Path), required=True,
              help="Where to write the world JSON.")
@_friendly
def world_sample(seed: int, family: str | None, forks: int, length: float | None, out: Path) -> None:
    """Generate a world and write it as JSON."""
    from rivervln.world import sample_world, save_world

    options = {"family": family, "forks": forks}
    if length is not None:
        options["length"] = length
    w = sample_world(seed, **options)
    save_world(w, out)
    counts: dict[str, int] = {}
    for o in w.objects:
        counts[o.category] = counts.get(o.category, 0) + 1
    click.echo(f"world seed={seed} family={w.family}: {len(w.branches)} branches, "
               f"{w.channel_length:.0f} m of channel, {len(w.objects)} objects -> {out}")
    click.echo("  " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))


@world.command("show")
@click.argument("world_file", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--out", "out", type=OutPath(dir_okay=False, path_type=Path), required=True,
              help="Where to write the PNG map.")
@_friendly
def world_show(world_file: Path, out: Path) -> None:
    """Draw a world top-down (water, banks, labelled objects, centerlines) to a PNG."""
    from rivervln.world import load_world
    from rivervln.world.plot import save_world_png

    save_world_png(load_world(world_file), out)
    click.echo(f"map -> {out}")


@world.command("info")
@click.argument("world_file", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@_friendly
def world_info(world_file: Path) -> None:
    """Print a world's branches and objects as JSON lines."""
    from rivervln.world import load_world

    w = load_world(world_file)
    for b in w.branches:
        click.echo(json.dumps({"branch": b.id, "parent": b.parent, "side": b.side,
                               "length_m": round(b.length, 1), "blocks": [x.type for x in b.blocks]}))
    for o in w.objects:
        click.echo(json.dumps({"id": o.id, "category": o.category, "attributes": o.attributes,
                               "xy": [round(o.pose[0], 1), round(o.pose[1], 1)], "branch": o.branch}))


@main.command("render")
@click.argument("world_file", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--pose", "pose_text", default=None, metavar="X,Y,YAW",
              help="Vessel pose in the world frame (m, m, rad); default: the world's start pose.")
@click.option("--out", "out", type=OutPath(dir_okay=False, path_type=Path), required=True,
              help="Where to write the PNG frame.")
@click.option("--boxes", is_flag=True, help="Draw the grounding boxes with their labels.")
@click.option("--size", default="512x288", show_default=True, help="Image size WIDTHxHEIGHT (e.g. 1280x720).")
@click.option("--appearance-seed", type=SEED, default=None,
              help="Randomise sun, sky, water, fog and exposure with this seed (default: the neutral look).")
@click.option("--json", "json_out", type=OutPath(dir_okay=False, path_type=Path), default=None,
              help="Also write the grounding boxes as JSON here.")
@_friendly
def render(world_file: Path, pose_text: str | None, out: Path, boxes: bool, size: str,
           appearance_seed: int | None, json_out: Path | None) -> None:
    """Render one camera frame of a world from a vessel pose."""
    from rivervln.sensors import CameraModel, Renderer
    from rivervln.sensors.overlay import draw_boxes
    from rivervln.world import load_world

    w = load_world(world_file)
    pose = parse_pose(pose_text) if pose_text else w.start_pose
    camera = CameraModel.from_size(size)
    with Renderer(camera) as renderer:
        renderer.load_world(w)
        if appearance_seed is not None:
            renderer.randomize(appearance_seed)
        frame = renderer.render(pose)
    image = draw_boxes(frame.rgb, frame.boxes) if boxes else draw_boxes(frame.rgb, [])
    boxes_json = json_writer({"pose": list(pose), "size": [camera.width, camera.height],
                              "boxes": [b.to_dict() for b in frame.boxes]})
    png = (out, lambda tmp: image.save(tmp, format="PNG"))
    atomic_write_all([png, (json_out, boxes_json)] if json_out else [png])  # both or neither
    click.echo(f"frame {camera.width}x{camera.height} at pose {tuple(round(v, 2) for v in pose)}: "
               f"{len(frame.boxes)} visible objects -> {out}")


@main.group()
def dataset() -> None:
    """Build, summarise, look at and export RiverVLN datasets."""


for _command in DATASET_COMMANDS:
    dataset.add_command(_command)


@dataset.command("build")
@click.option("--out", "out", type=OutPath(file_okay=False, path_type=Path), required=True,
              help="Dataset directory (created, or resumed if a build was interrupted).")
@click.option("--scale", type=click.Choice(list(SCALES)), default=TINY_SCALE, show_default=True)
@click.option("--seed", type=SEED, default=0, show_default=True)
@click.option("--workers", type=SMALL_COUNT, default=1, show_default=True, help="Parallel processes.")
@executor_options
@_friendly
def dataset_build(out: Path, scale: str, seed: int, workers: int, executor: str, ray_address: str | None) -> None:
    """Build (or resume) a dataset; the result is byte-identical for the same seed."""
    import time

    from rivervln.data import build_dataset

    start = time.perf_counter()
    manifest = build_dataset(out, scale, seed, workers, executor, ray_address=ray_address)
    n = sum(len(v) for v in manifest["splits"].values())
    click.echo(f"dataset {scale} (seed {seed}): {n} routes in {time.perf_counter() - start:.0f} s -> {out}")


@dataset.command("stats")
@click.argument("root", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--no-paper", is_flag=True, help="Leave out the paper's figures.")
@_friendly
def dataset_stats_cmd(root: Path, no_paper: bool) -> None:
    """Print the paper's statistics table for a dataset, as Markdown."""
    from rivervln.data import RiverVLNDataset
    from rivervln.data.stats import dataset_stats, stats_markdown

    click.echo(stats_markdown(dataset_stats(RiverVLNDataset(root)), with_paper=not no_paper))


@dataset.command("verify")
@click.argument("root", type=click.Path(exists=True, file_okay=False, path_type=Path))
@_friendly
def dataset_verify(root: Path) -> None:
    """Check every file of a dataset against the checksums recorded when it was built (exit 1 if any differ)."""
    from tqdm import tqdm

    from rivervln.data import RiverVLNDataset
    from rivervln.data.integrity import DatasetIntegrityError, verify_dataset

    ds = RiverVLNDataset(root)
    report = verify_dataset(ds, tqdm(ds.route_ids(), unit="route", desc="verifying", leave=False))
    if not report.ok:
        raise DatasetIntegrityError(f"{root}: {report.summary()}")
    click.echo(f"{root}: {report.summary()}")


@dataset.command("show")
@click.argument("root", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.argument("route_id")
@click.option("--out", "out", type=OutPath(dir_okay=False, path_type=Path), required=True)
@_friendly
def dataset_show(root: Path, route_id: str, out: Path) -> None:
    """Draw a route: the map with the trajectory coloured by phase, and a strip of frames."""
    from rivervln.data import RiverVLNDataset
    from rivervln.data.show import save_route_figure

    ds = RiverVLNDataset(root)
    try:
        ep = ds.episode(route_id)
    except KeyError:
        raise click.BadParameter(f"no route {route_id!r}; routes are e.g. {ds.route_ids()[:4]}") from None
    save_route_figure(ep, out)
    click.echo(f"route {route_id} -> {out}")


@main.group("eval")
def evaluate() -> None:
    """Evaluate: language/phase/grounding, offline Table I, closed-loop Tables II and III."""


for _command in EVAL_LANGUAGE_COMMANDS:
    evaluate.add_command(_command)


@evaluate.command("offline")
@click.option("--data", "root", type=click.Path(exists=True, file_okay=False, path_type=Path), required=True)
@click.option("--runs", type=click.Path(exists=True, file_okay=False, path_type=Path), default=None,
              help="A folder with one checkpoint folder per method (pgt-nav/, gnm-style/, no-phase/, ...; "
                   "default: the shipped checkpoints).")
@click.option("--split", type=click.Choice(EVAL_SPLITS), default=VAL, show_default=True)
@click.option("--out", "out", type=OutPath(dir_okay=False, path_type=Path), default=None,
              help="Also write the results as JSON here.")
@_friendly
def eval_offline(root: Path, runs: Path | None, split: str, out: Path | None) -> None:
    """The paper's Table I (teacher-forced and recursive rollout) for every method found in RUNS; the
    features of a backbone a checkpoint reads are cached first where DATA lacks them."""
    from rivervln.evaluation.offline import score_runs, table_markdown

    results = score_runs(root, split, runs, echo=lambda line: click.echo(line, err=True))
    click.echo(table_markdown(results))
    if out is not None:
        write_json_atomic(out, results)


@evaluate.command("sensitivity")
@click.option("--data", "root", type=click.Path(exists=True, file_okay=False, path_type=Path), required=True)
@click.option("--runs", type=click.Path(exists=True, file_okay=False, path_type=Path), required=True,
              help="A folder with one checkpoint folder per method (e.g. the shipped ones, rivervln/checkpoints/).")
@click.option("--split", type=click.Choice(EVAL_SPLITS), default=VAL, show_default=True)
@click.option("--seed", type=SEED, default=0, show_default=True, help="Seeds the shuffles and replacements.")
@click.option("--out", "out", type=OutPath(dir_okay=False, path_type=Path), default=None,
              help="Also write the results as JSON here.")
@_friendly
def eval_sensitivity(root: Path, runs: Path, split: str, seed: int, out: Path | None) -> None:
    """Teacher ADE and lateral W6 error of every method in RUNS with each input replaced in turn."""
    from rivervln.evaluation.offline import check_feature_width
    from rivervln.evaluation.sensitivity import common_backbone, evaluate_sensitivity, sensitivity_markdown
    from rivervln.language.text_encoder import TextEncoder
    from rivervln.policies import checkpoint
    from rivervln.policies.feature_samples import FeatureSamples

    loaded = checkpoint.load_runs(runs)
    history = max(ck.policy.history for ck in loaded.values())
    data = FeatureSamples(root, split, common_backbone(loaded, runs), TextEncoder(), history=history)
    for m, ck in loaded.items():
        check_feature_width(data, ck, runs / m, root)
    results = evaluate_sensitivity({m: ck.model for m, ck in loaded.items()}, data, seed=seed)
    click.echo(sensitivity_markdown(results))
    if out is not None:
        write_json_atomic(out, results)


@evaluate.command("closed-loop")
@click.option("--checkpoint", type=click.Path(exists=True, file_okay=False, path_type=Path), default=None,
              help="One checkpoint folder, or a folder of <method>/ checkpoints (default: the shipped ones, "
                   "rivervln/checkpoints/).")
@click.option("--methods", default="pgt-nav", show_default=True,
              help="Comma-separated: learned methods (" + ", ".join(METHOD_NAMES) + "), pgt-nav-learned-stop "
                   "(PGT-NAV with the terminal goal off) and checkpoint-free agents (expert: the ceiling; "
                   "straight, always-left: floors).")
@click.option("--tasks", default="all", show_default=True,
              help="Comma-separated task families (long, bridge, left, right, l-turn, r-turn) or 'all'.")
@click.option("--trials", type=COUNT, default=20, show_default=True, help="Trials per task.")
@click.option("--split", type=click.Choice(EVAL_SPLITS), default=VAL, show_default=True)
@click.option("--test-unseen/--no-test-unseen", default=None,
              help="Add Table II's Test-Unseen row (--trials held-out left/right trials); default: with --tasks all.")
@click.option("--seed", type=SEED, default=0, show_default=True,
              help="Dataset seed the scenarios are drawn from (0: the shipped models' training build, its Long "
                   "routes since rebalanced; any other "
                   "seed gives worlds no model was trained on).")
@click.option("--workers", type=SMALL_COUNT, default=2, show_default=True)
@executor_options
@click.option("--videos", type=click.IntRange(0, 100_000), default=1, show_default=True,
              help="Episodes per task and method that get a map and a camera GIF.")
@click.option("--out", "out", type=OutPath(file_okay=False, path_type=Path), required=True)
@runtime_option
@foxglove_option
@_friendly
@_removes_empty_out
def eval_closed_loop(checkpoint: Path | None, methods: str, tasks: str, trials: int, split: str,
                     test_unseen: bool | None, seed: int, workers: int, executor: str, ray_address: str | None,
                     videos: int, out: Path, runtime: str | None, live) -> None:
    """Closed-loop episodes; Table II (PGT-NAV per task) and Table III (methods on left/right)."""
    from rivervln.closed_loop import episode_specs, test_unseen_specs
    from rivervln.evaluation.closed_loop_eval import evaluate_closed_loop
    from rivervln.evaluation.closed_loop_jobs import resolve_checkpoints
    from rivervln.evaluation.closed_loop_tables import write_tables
    from rivervln.tasks import TASK_FAMILIES

    method_list = [m.strip() for m in methods.split(",") if m.strip()]
    task_list = list(TASK_FAMILIES) if tasks == "all" else [t.strip() for t in tasks.split(",") if t.strip()]
    groups = {t: episode_specs(split, [t], trials, seed=seed) for t in task_list}
    if test_unseen if test_unseen is not None else (tasks == "all" and split == VAL):
        groups[TEST_UNSEEN] = test_unseen_specs(trials, seed=seed)
    info = evaluate_closed_loop(resolve_checkpoints(checkpoint, method_list), groups, out, workers=workers,
                                executor=executor, ray_address=ray_address, videos=videos, watch=live,
                                runtime=runtime or "auto")
    click.echo(write_tables(info, out) or json.dumps(info["aggregated"], indent=1))
    click.echo(f"{len(info['per_episode'])} episodes in {info['eval_s']:.0f} s -> {out}")


@evaluate.command("instruction-swap")
@click.option("--checkpoint", type=click.Path(exists=True, file_okay=False, path_type=Path), default=None,
              help="A learned policy's checkpoint folder (default: the shipped rivervln/checkpoints/pgt-nav).")
@click.option("--trials", type=COUNT, default=20, show_default=True,
              help="Trials per task (left, right).")
@click.option("--split", type=click.Choice(EVAL_SPLITS), default=VAL, show_default=True)
@click.option("--seed", type=SEED, default=0, show_default=True, help="Dataset seed the scenarios are drawn from.")
@click.option("--workers", type=SMALL_COUNT, default=2, show_default=True)
@click.option("--out", "out", type=OutPath(file_okay=False, path_type=Path), default=None,
              help="Write OUT/instruction_swap.json.")
@_friendly
def eval_instruction_swap(checkpoint: Path | None, trials: int, split: str, seed: int, workers: int,
                          out: Path | None) -> None:
    """Left/right bridge-opening trials run as told and with the instruction mirrored (left <-> right):
    which opening the vessel passes each time, and how often it changes."""
    from rivervln.closed_loop import episode_specs
    from rivervln.evaluation.instruction_swap import SWAP_TASKS, evaluate_instruction_swap, swap_markdown
    from rivervln.policies.factory import DEFAULT_CHECKPOINT

    checkpoint = checkpoint or DEFAULT_CHECKPOINT
    specs = [s for t in SWAP_TASKS for s in episode_specs(split, [t], trials, seed=seed)]
    click.echo(swap_markdown(evaluate_instruction_swap(checkpoint, specs, out, workers=workers)))


@main.command("demo")
@click.option("--checkpoint", type=click.Path(exists=True, file_okay=False, path_type=Path), default=None,
              help="PGT-NAV checkpoint folder (default: the shipped rivervln/checkpoints/pgt-nav).")
@click.option("--out", "out", type=OutPath(file_okay=False, path_type=Path), default=Path("demo"),
              show_default=True)
@runtime_option
@foxglove_option
@_friendly
@_removes_empty_out
def demo(checkpoint: Path | None, out: Path, runtime: str | None, live) -> None:
    """The main job: one closed-loop PGT-NAV episode (the first trial of the first Val Long route),
    writing OUT/episode.gif, OUT/map.png and OUT/metrics.json."""
    from rivervln.evaluation.demo import run_demo

    summary = run_demo(out, checkpoint, watch=live, runtime=runtime or "auto", progress=True)
    click.echo(summary)


@main.command("bench")
@click.argument("names", nargs=-1)
@click.option("--list", "list_only", is_flag=True, help="List the benchmarks and exit.")
def bench(names: tuple[str, ...], list_only: bool) -> None:
    """Run performance benchmarks; each prints `name: value unit`."""
    from rivervln.bench import BENCHMARKS, run

    if list_only:
        for name in BENCHMARKS:
            click.echo(name)
        return
    unknown = [n for n in names if n not in BENCHMARKS]
    if unknown:
        raise click.BadParameter(f"unknown benchmark(s) {unknown}; choose from {list(BENCHMARKS)}")
    for name in names or tuple(BENCHMARKS):
        for line in run(name):
            click.echo(line)
