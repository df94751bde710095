"""export-mcap then import-bag: a run comes back with every frame and every stamp (to the bag's ns)."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from rivervln.cli import main
from rivervln.closed_loop import ClosedLoopConfig, EpisodeSpec, Scenario, run_episode
from rivervln.closed_loop.agent import StraightAgent
from rivervln.data import RiverVLNDataset, RouteSpec
from rivervln.sensors import Renderer

IMAGES, ODOM = "/camera/image/compressed", "/odom"


def _ns(times) -> np.ndarray:
    """Times as the bag keeps them: whole nanoseconds, back in s."""
    return np.round(np.asarray(times, float) * 1e9) / 1e9


def _round_trip(source, tmp_path, instruction: str, export_args=(), import_args=()):
    res = CliRunner().invoke(main, ["export-mcap", str(source), *export_args, "--out", str(tmp_path / "bag")])
    assert res.exit_code == 0, res.output
    res = CliRunner().invoke(main, ["import-bag", str(tmp_path / "bag"), "--image-topic", IMAGES, "--odom-topic", ODOM,
                                    "--instruction", instruction, *import_args, "--out", str(tmp_path / "back")])
    assert res.exit_code == 0, res.output
    (back,) = RiverVLNDataset(tmp_path / "back", verify=True).episodes("test-unseen")
    return back


@pytest.mark.parametrize("time_base", ["episode", "wall"])
def test_a_dataset_route_comes_back_with_every_frame_stamp_and_phase(tiny, tmp_path, time_base):
    ep = RiverVLNDataset(tiny).episode("val_0000")
    travel = np.asarray(ep.frames["travel"])
    assert travel[-1] - travel[-2] < 0.5, "the route ends on a rest frame less than half a metre on"
    back = _round_trip(tiny, tmp_path, ep.plans[0].instruction, ["--route", ep.route_id, "--time-base", time_base],
                       ["--phase-topic", "/phase/true"])
    assert back.n_frames == ep.n_frames, "every frame, the final rest frame too"
    assert np.array_equal(np.asarray(back.frames["t"]), _ns(ep.frames["t"])), "every stamp, exactly"
    assert list(back.frames["phase"]) == list(ep.frames["phase"])
    assert np.abs(back.poses[:, :2] - ep.poses[:, :2]).max() < 1e-4
    assert back.meta["summary"]["duration_s"] == pytest.approx(ep.meta["summary"]["duration_s"], abs=1e-9)
    assert np.abs(back.image(ep.n_frames - 1).astype(int) - ep.image(ep.n_frames - 1)).mean() < 3


def test_a_closed_loop_episode_comes_back_with_every_frame_and_stamp(tmp_path):
    spec = EpisodeSpec(RouteSpec(0, "val", 2, "left", ("urban", "rural"), "train"), 0, 1)
    with Renderer() as renderer:
        result = run_episode(Scenario(spec), StraightAgent(), renderer, ClosedLoopConfig(time_limit_factor=0.6))
    rec = result.episode
    (tmp_path / "episode.json").write_text(json.dumps(result.record))
    assert rec.trajectory[0, 6] > 0 == rec.observations[0].t, "the track starts a tick after the first frame"
    assert len(rec.observations) > 20
    back = _round_trip(tmp_path / "episode.json", tmp_path, rec.instruction)
    t = [o.t for o in rec.observations]
    assert back.n_frames == len(rec.observations), "every frame, the first (t = 0) too"
    assert np.array_equal(np.asarray(back.frames["t"]), _ns(t)), "every stamp, exactly: no shift"
    poses = np.array([o.pose for o in rec.observations])
    assert np.abs(back.poses[:, :2] - poses[:, :2]).max() < 0.01, "at the odometry interpolated to each frame"
