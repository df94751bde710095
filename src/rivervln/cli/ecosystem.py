"""``rivervln export-mcap``: rivervln's runs in the formats robotics tools read."""

from __future__ import annotations

from pathlib import Path

import click

from rivervln.cli.common import OutPath, friendly, one_line
from rivervln.tasks.splits import SPLITS, TEST_UNSEEN


@click.command("export-mcap")
@click.argument("source", type=click.Path(exists=True, path_type=Path))
@click.option("--route", "route_id", default=None, help="With a dataset folder as SOURCE: the route to export.")
@click.option("--instruction", type=click.IntRange(0, 1000), default=0, show_default=True,
              help="With --route: which of the route's instructions the bag carries.")
@click.option("--out", type=OutPath(path_type=Path), required=True,
              help="The rosbag2 folder to write (metadata.yaml + one .mcap file); must not exist.")
@click.option("--time-base", type=click.Choice(["episode", "wall"]), default="episode", show_default=True,
              help="Stamps as the run's own seconds from 0 (the same run gives the same bag; tools show "
                   "1970-01-01) or with the run's start at the export's wall-clock time.")
@friendly
def export_mcap(source: Path, route_id: str | None, instruction: int, out: Path, time_base: str) -> None:
    """A closed-loop episode record (OUT/episodes/<method>/<id>.json, demo/episode.json) or, with --route,
    a dataset route as a ROS 2 bag in MCAP storage: camera with its CameraInfo, odometry, tf and
    tf_static (map -> odom -> base_link -> camera -> camera_optical), paths, instruction, phase and the
    grounding box in standard ROS 2 messages (docs/ecosystem.md), for Foxglove, RViz or ros2 bag."""
    from rivervln.evaluation.ros_export import (
        ExportError,
        episode_log,
        read_record,
        route_log,
        time_base_start,
        write_bag,
    )

    start = time_base_start(time_base)

    if source.is_dir():
        if route_id is None:
            raise click.UsageError("SOURCE is a dataset folder: name the route with --route")
        from rivervln.data import RiverVLNDataset

        mcap = write_bag(route_log(RiverVLNDataset(source).episode(route_id), instruction), out, start)
    else:
        if route_id is not None:
            raise ExportError("--route is for a dataset folder; SOURCE is an episode record")
        from rivervln.sensors import Renderer

        with Renderer() as renderer:
            mcap = write_bag(episode_log(read_record(source), renderer), out, start)
    click.echo(f"wrote {mcap} ({mcap.stat().st_size / 1e6:.1f} MB)")


@click.command("export")
@click.argument("root", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--format", "fmt", type=click.Choice(["lerobot"]), required=True, help="The format to write.")
@click.option("--out", type=OutPath(path_type=Path), required=True, help="The folder to write; must not exist.")
@click.option("--split", "splits", multiple=True, type=click.Choice(SPLITS),
              help="Split(s) to export (default: all three, in LeRobot's info.json splits).")
@click.option("--instructions", type=click.Choice(["all", "first"]), default="all", show_default=True,
              help="One LeRobot episode per route and instruction, or per route with its first instruction.")
@friendly
def dataset_export(root: Path, fmt: str, out: Path, splits: tuple[str, ...], instructions: str) -> None:
    """Write the dataset at ROOT in LeRobot's dataset format v3.0 (docs/ecosystem.md): parquet frames,
    an AV1 video per episode, meta/info.json, stats, tasks and episodes."""
    from tqdm import tqdm

    from rivervln.data.lerobot_export import export_lerobot

    info = export_lerobot(root, out, tuple(splits) or SPLITS, instructions,
                          progress=lambda jobs: tqdm(jobs, unit="episode", desc="lerobot export"))
    click.echo(f"wrote {out}: {info['total_episodes']} episodes, {info['total_frames']} frames, "
               f"{info['total_tasks']} tasks (LeRobot {info['codebase_version']}, {info['fps']} fps)")


@click.command("import-bag")
@click.argument("bag", type=click.Path(exists=True, path_type=Path))
@click.option("--image-topic", required=True, help="sensor_msgs/CompressedImage or sensor_msgs/Image topic.")
@click.option("--odom-topic", required=True, help="nav_msgs/Odometry topic (pose in the world, body-frame twist).")
@click.option("--instruction", required=True, help="The run's instruction (read by the rule decomposer).")
@click.option("--phase-topic", default=None, help="Optional std_msgs/String topic of phase names labelling the run.")
@click.option("--split", type=click.Choice(SPLITS), default=TEST_UNSEEN,
              show_default=True, help="The split the route is listed in.")
@click.option("--out", type=OutPath(path_type=Path), required=True,
              help="The one-route dataset folder to write; must not exist.")
@friendly
def import_bag_cmd(bag: Path, image_topic: str, odom_topic: str, instruction: str, phase_topic: str | None,
                   split: str, out: Path) -> None:
    """A recorded USV run (ROS 2 bag folder, .mcap or ROS 1 .bag) as a one-route dataset: then
    `rivervln features OUT` and `rivervln eval offline --data OUT --split SPLIT` score a policy on it."""
    from rivervln.data.bag_import import import_bag
    from rivervln.language import UnreadableInstruction, decompose

    try:
        plan = decompose(instruction)
    except UnreadableInstruction as exc:
        raise click.ClickException(one_line(f"UnreadableInstruction: {exc}")) from exc
    s = import_bag(bag, out, image_topic, odom_topic, plan, phase_topic, split)
    click.echo(f"wrote {out}: route {s['route_id']} ({split}), {s['frames']} frames over {s['length_m']:.0f} m "
               f"and {s['duration_s']:.0f} s; phases: {'from ' + phase_topic if phase_topic else 'unlabelled'}")


ECOSYSTEM_COMMANDS = (export_mcap, import_bag_cmd)
DATASET_COMMANDS = (dataset_export,)
