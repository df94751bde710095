"""The LeRobot export, read back without lerobot (pyarrow, pandas, PyAV) against format v3.0's schema."""

import json

import numpy as np
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from rivervln.cli import main
from rivervln.data import RiverVLNDataset
from rivervln.data.lerobot_export import CAMERA, FPS, LeRobotExportError, export_lerobot
from rivervln.tasks.plan import PHASES

DEFAULTS = {"timestamp": "float32", "frame_index": "int64", "episode_index": "int64", "index": "int64",
            "task_index": "int64"}


@pytest.fixture(scope="module")
def exported(tiny, tmp_path_factory):
    out = tmp_path_factory.mktemp("lerobot") / "tiny-lerobot"
    res = CliRunner().invoke(main, ["dataset", "export", str(tiny), "--format", "lerobot", "--out", str(out),
                                    "--instructions", "first"])
    assert res.exit_code == 0, res.output
    return RiverVLNDataset(tiny), out


def test_info_json_follows_the_v3_schema_field_by_field(exported):
    ds, out = exported
    info = json.loads((out / "meta" / "info.json").read_text())
    assert list(info) == ["codebase_version", "robot_type", "total_episodes", "total_frames", "total_tasks",
                          "chunks_size", "data_files_size_in_mb", "video_files_size_in_mb", "fps", "splits",
                          "data_path", "video_path", "features"]
    episodes = [ep for split in ("train", "val", "test-unseen") for ep in ds.episodes(split)]
    assert info["codebase_version"] == "v3.0" and info["fps"] == FPS and info["chunks_size"] == 1000
    assert info["total_episodes"] == len(episodes) and info["total_frames"] == sum(ep.n_frames for ep in episodes)
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    assert info["video_path"] == "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
    ranges = sorted(tuple(map(int, r.split(":"))) for r in info["splits"].values())
    assert ranges[0][0] == 0 and ranges[-1][1] == len(episodes)
    assert all(a[1] == b[0] for a, b in zip(ranges, ranges[1:], strict=False)), "the splits tile the episodes"
    feats = info["features"]
    assert list(feats)[-5:] == list(DEFAULTS), "LeRobot's default features last"
    for name, dtype in DEFAULTS.items():
        assert feats[name] == {"dtype": dtype, "shape": [1], "names": None}
    cam = feats[CAMERA]
    assert cam["dtype"] == "video" and cam["shape"] == [288, 512, 3] and cam["names"] == ["height", "width", "channels"]
    assert list(cam["info"]) == ["video.height", "video.width", "video.codec", "video.pix_fmt", "video.is_depth_map",
                                 "video.fps", "video.channels", "has_audio"]
    assert feats["observation.phase"]["names"] == list(PHASES) and feats["action"]["shape"] == [18]
    assert all("/" not in name for name in feats)


def test_frames_tasks_and_episodes_tables_match_the_dataset(exported):
    ds, out = exported
    info = json.loads((out / "meta" / "info.json").read_text())
    data = pq.read_table(out / "data" / "chunk-000" / "file-000.parquet")
    assert data.column_names == [n for n, f in info["features"].items() if f["dtype"] != "video"]
    action = data.schema.field("action").type
    assert action.list_size == 18 and str(action.value_type) == "float", "fixed_size_list<float>[18]"
    assert str(data.schema.field("timestamp").type) == "float" and str(data.schema.field("index").type) == "int64"
    cols = {n: data.column(n).to_numpy(zero_copy_only=False) for n in data.column_names}
    assert np.array_equal(cols["index"], np.arange(data.num_rows))
    assert np.allclose(cols["timestamp"], cols["frame_index"] / FPS)
    import pandas as pd

    tasks = pd.read_parquet(out / "meta" / "tasks.parquet")
    assert tasks.index.name == "task" and list(tasks["task_index"]) == list(range(len(tasks)))
    eps = pq.read_table(out / "meta" / "episodes" / "chunk-000" / "file-000.parquet").to_pylist()
    first = [ep for split in ("train", "val", "test-unseen") for ep in ds.episodes(split)][0]
    row = eps[0]
    assert row["tasks"] == [first.plans[0].instruction] and tasks.iloc[cols["task_index"][0]].name == row["tasks"][0]
    a, b = row["dataset_from_index"], row["dataset_to_index"]
    assert (a, b, row["length"]) == (0, first.n_frames, first.n_frames)
    assert np.allclose(np.stack(cols["action"][a:b]), first.intent_targets.reshape(first.n_frames, -1))
    phases = np.stack(cols["observation.phase"][a:b])
    assert [PHASES[i] for i in phases.argmax(1)] == [str(p) for p in first.frames["phase"]]
    assert (phases.sum(1) == 1).all()
    assert row[f"videos/{CAMERA}/to_timestamp"] == pytest.approx(first.n_frames / FPS)
    assert {"stats/action/mean", "stats/timestamp/max", f"stats/{CAMERA}/std"} <= set(row)
    assert all(r["dataset_from_index"] == q["dataset_to_index"] for q, r in zip(eps, eps[1:], strict=False))
    stats = json.loads((out / "meta" / "stats.json").read_text())
    assert set(stats) == set(info["features"]) and np.array(stats[CAMERA]["mean"]).shape == (3, 1, 1)
    assert 0 <= np.min(stats[CAMERA]["min"]) and np.max(stats[CAMERA]["max"]) <= 1
    assert {"min", "max", "mean", "std", "count", "q01", "q50", "q99"} <= set(stats["action"])


def test_each_episode_video_is_constant_rate_av1_of_its_frames(exported):
    import av

    ds, out = exported
    first = [ep for split in ("train", "val", "test-unseen") for ep in ds.episodes(split)][0]
    with av.open(str(out / "videos" / CAMERA / "chunk-000" / "file-000.mp4")) as container:
        stream = container.streams.video[0]
        assert stream.codec_context.name in ("libdav1d", "av1", "libaom-av1") or "av1" in stream.codec_context.name
        frames = list(container.decode(stream))
    assert len(frames) == first.n_frames and (frames[0].width, frames[0].height) == (512, 288)
    times = np.array([f.time for f in frames])
    assert np.allclose(times, np.arange(len(frames)) / FPS, atol=1e-4), "frame k at k / fps"
    for k in (0, len(frames) // 2):
        diff = np.abs(frames[k].to_ndarray(format="rgb24").astype(int) - first.image(k)).mean()
        assert diff < 8, f"frame {k} decodes to the stored image (lossy AV1), mean difference {diff:.1f}"


def test_bad_exports_are_named_and_leave_nothing(tiny, tmp_path):
    (tmp_path / "taken").mkdir()
    with pytest.raises(LeRobotExportError, match="exists"):
        export_lerobot(tiny, tmp_path / "taken")
    with pytest.raises(LeRobotExportError, match="instructions"):
        export_lerobot(tiny, tmp_path / "a", instructions="some")

    def interrupted(jobs):
        yield jobs[0]
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        export_lerobot(tiny, tmp_path / "b", instructions="first", progress=interrupted)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken"], "nothing half-written"



def test_the_export_keeps_the_encoders_banner_off_the_terminal(tiny, tmp_path):
    """SVT-AV1 writes some 40 "Svt[info]" lines to the process's stderr per video, past ffmpeg's log level
    (so a subprocess, to see the real file descriptor)."""
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "rivervln", "dataset", "export", str(tiny), "--format", "lerobot",
                           "--split", "test-unseen", "--out", str(tmp_path / "out")],  # 4 videos
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "Svt[info]" not in proc.stderr and "Svt[" not in proc.stdout, proc.stderr[:2000]
    warnings = [line for line in proc.stderr.splitlines() if line.startswith("Svt[warn]")]
    assert len(warnings) == len(set(warnings)) <= 5, "each of the encoder's warnings once"
    assert "wrote" in proc.stdout and len(list((tmp_path / "out" / "videos").rglob("*.mp4"))) == 4, "it still encodes"


def test_the_encoders_info_lines_are_dropped_and_its_warnings_shown_once(capfd):
    import os
    import sys

    from rivervln.data.lerobot_export import _encoder_log_quieted

    warned: set[str] = set()
    for _ in range(3):  # three videos
        with _encoder_log_quieted(warned):
            os.write(2, b"Svt[info]: SVT [version]: banner\nSvt[warn]: the preset's\nSvt[error]: broken\n")
            print("python's own stderr", file=sys.stderr)
    os.write(2, b"after\n")
    err = capfd.readouterr().err.splitlines()
    assert sorted(err) == ["Svt[error]: broken"] * 3 + ["Svt[warn]: the preset's", "after"] + \
        ["python's own stderr"] * 3, err
