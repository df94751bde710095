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


ECOSYSTEM_COMMANDS = (export_mcap,)
