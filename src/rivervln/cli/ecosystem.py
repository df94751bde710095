"""``rivervln export-mcap``: rivervln's runs in the formats robotics tools read."""

from __future__ import annotations

from pathlib import Path

import click

from rivervln.cli.common import friendly


@click.command("export-mcap")
@click.argument("source", type=click.Path(exists=True, path_type=Path))
@click.option("--route", "route_id", default=None, help="With a dataset folder as SOURCE: the route to export.")
@click.option("--instruction", type=click.IntRange(min=0), default=0, show_default=True,
              help="With --route: which of the route's instructions the bag carries.")
@click.option("--out", type=click.Path(path_type=Path), required=True,
              help="The rosbag2 folder to write (metadata.yaml + one .mcap file); must not exist.")
@friendly
def export_mcap(source: Path, route_id: str | None, instruction: int, out: Path) -> None:
    """A closed-loop episode record (OUT/episodes/<method>/<id>.json, demo/episode.json) or, with --route,
    a dataset route as a ROS 2 bag in MCAP storage: camera, odometry, tf, paths, instruction, phase and
    the grounding box in standard ROS 2 messages (docs/ecosystem.md), for Foxglove, RViz or ros2 bag."""
    from rivervln.evaluation.ros_export import ExportError, episode_log, read_record, route_log, write_bag

    if source.is_dir():
        if route_id is None:
            raise click.UsageError("SOURCE is a dataset folder: name the route with --route")
        from rivervln.data import RiverVLNDataset

        mcap = write_bag(route_log(RiverVLNDataset(source).episode(route_id), instruction), out)
    else:
        if route_id is not None:
            raise ExportError("--route is for a dataset folder; SOURCE is an episode record")
        from rivervln.sensors import Renderer

        with Renderer() as renderer:
            mcap = write_bag(episode_log(read_record(source), renderer), out)
    click.echo(f"wrote {mcap} ({mcap.stat().st_size / 1e6:.1f} MB)")


@click.command("export")
@click.argument("root", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--format", "fmt", type=click.Choice(["lerobot"]), required=True, help="The format to write.")
@click.option("--out", type=click.Path(path_type=Path), required=True, help="The folder to write; must not exist.")
@click.option("--split", "splits", multiple=True, type=click.Choice(["train", "val", "test-unseen"]),
              help="Split(s) to export (default: all three, in LeRobot's info.json splits).")
@click.option("--instructions", type=click.Choice(["all", "first"]), default="all", show_default=True,
              help="One LeRobot episode per route and instruction, or per route with its first instruction.")
@friendly
def dataset_export(root: Path, fmt: str, out: Path, splits: tuple[str, ...], instructions: str) -> None:
    """Write the dataset at ROOT in LeRobot's dataset format v3.0 (docs/ecosystem.md): parquet frames,
    an AV1 video per episode, meta/info.json, stats, tasks and episodes."""
    from tqdm import tqdm

    from rivervln.data.format import SPLITS
    from rivervln.data.lerobot_export import export_lerobot

    info = export_lerobot(root, out, tuple(splits) or SPLITS, instructions,
                          progress=lambda jobs: tqdm(jobs, unit="episode", desc="lerobot export"))
    click.echo(f"wrote {out}: {info['total_episodes']} episodes, {info['total_frames']} frames, "
               f"{info['total_tasks']} tasks (LeRobot {info['codebase_version']}, {info['fps']} fps)")


ECOSYSTEM_COMMANDS = (export_mcap,)
DATASET_COMMANDS = (dataset_export,)
