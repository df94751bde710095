"""A cached feature file is checked by its .npy header before it is read (perception/feature_file.py): a
header claiming a huge shape allocated before any check, an .npz under the .npy name was a traceback, a
FIFO blocked the readers for ever, and `rivervln features` counted a FIFO or garbage as cached. Readers
name the file and the command that caches it again; the cache computes a damaged file again."""

import io
import json
import os
import shutil
import subprocess
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from numpy.lib import format as npy

from rivervln.data import DatasetFormatError, RiverVLNDataset
from rivervln.perception.feature_cache import cache_features, cache_features_of, feature_path, load_features
from rivervln.policies.feature_samples import FeatureSamples
from stand_in_backbones import MeanColour

TESTS = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def cached_copy(tiny, tmp_path_factory):
    root = tmp_path_factory.mktemp("features") / "d"
    shutil.copytree(tiny, root, ignore=shutil.ignore_patterns("features"))
    cache_features(root, MeanColour(), split="val", progress=False)
    ep = RiverVLNDataset(root).episodes("val")[0]
    return root, ep, feature_path(root, MeanColour.name, ep.route_id)


@pytest.fixture()
def cached(cached_copy):
    """A copy of the tiny dataset with its val route's stand-in features cached: (root, episode, path); the
    file is put back as it was after each test."""
    path = cached_copy[2]
    good = path.read_bytes()
    yield cached_copy
    path.unlink(missing_ok=True)
    path.write_bytes(good)


def _header(shape, dtype="<f2", fortran=False) -> bytes:
    buf = io.BytesIO()
    npy.write_array_header_1_0(buf, {"descr": dtype, "fortran_order": fortran, "shape": shape})
    return buf.getvalue()


def _damage(path: Path, n: int, kind: str) -> None:
    good = np.load(path)
    if kind == "garbage":
        path.write_bytes(b"\x93NUMPY garbage, not a header")
    elif kind == "npz":
        with open(path, "wb") as fh:
            np.savez(fh, features=good)
    elif kind == "huge shape":  # 10**12 x 5 float16: 10 TB claimed, 160 bytes there
        path.write_bytes(_header((10**12, 5)) + good.tobytes()[:160])
    elif kind == "negative shape":
        path.write_bytes(_header((-n, -5)) + good.tobytes())
    elif kind == "truncated":
        path.write_bytes(path.read_bytes()[:-7])
    elif kind == "trailing bytes":
        path.write_bytes(path.read_bytes() + b"\0" * 16)
    elif kind == "another width":
        np.save(path, np.zeros((n, 7), np.float16))
    elif kind == "other rows":
        np.save(path, np.zeros((n + 1, 5), np.float16))
    elif kind == "fortran order":
        np.save(path, np.asfortranarray(np.zeros((n, 5), np.float32)))
    elif kind == "integers":
        np.save(path, np.zeros((n, 5), np.int16))
    elif kind == "objects":  # a pickle: never loaded
        np.save(path, np.array([[object()] * 5] * n, dtype=object), allow_pickle=True)
    elif kind == "nan":
        good[1, 2] = np.nan
        np.save(path, good)


DAMAGE = {"garbage": "corrupt feature file: no .npy array", "npz": "corrupt feature file: a zip archive",
          "huge shape": "1000000000000", "negative shape": "features of shape (-",
          "truncated": "(truncated, or damaged)", "trailing bytes": "(truncated, or damaged)",
          "another width": "features of shape", "other rows": "feature rows for", "fortran order": "Fortran order",
          "integers": "not finite floats", "objects": "not finite floats", "nan": "not finite floats (NaN or inf)"}
WIDTH_UNKNOWN = {"another width"}  # a stand-in backbone's width is its caller's to check (the cache knows it)
ROWS_KNOWN_ONLY = {"other rows"}  # with the frames unknown, another row count is no damage
THROUGH_TRAINING = {"garbage", "npz", "huge shape", "nan"}


@pytest.mark.parametrize("kind", list(DAMAGE))
def test_a_damaged_feature_file_is_named_by_the_readers_and_computed_again_by_the_cache(cached, kind):
    root, ep, path = cached
    _damage(path, ep.n_frames, kind)
    frames = [] if kind in WIDTH_UNKNOWN else [ep.n_frames] if kind in ROWS_KNOWN_ONLY else [ep.n_frames, None]
    for rows in frames:  # None: the frames unknown (the file's own header and size must refuse it)
        tracemalloc.start()
        with pytest.raises(DatasetFormatError) as caught:
            load_features(root, MeanColour.name, ep.route_id, rows)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        said = str(caught.value)
        assert said.startswith(f"{path}: ") and DAMAGE[kind] in said, said
        assert f"rivervln features {root} --backbone {MeanColour.name}" in said, said
        assert peak < 1 << 20, f"{peak:,} bytes allocated for a file the header refuses"
    if kind == "huge shape":
        assert "its header says 1000000000000 x 5" in said, "refused by the file's size, before any allocation"
    if kind in THROUGH_TRAINING:
        with pytest.raises(DatasetFormatError, match=DAMAGE[kind].replace("(", r"\(").replace(")", r"\)")):
            FeatureSamples(root, "val", MeanColour.name, None)  # training's reader, the same check
    assert cache_features_of(root, MeanColour.name, split="val", redo_damaged=False, progress=False) == 0, \
        "eval offline's caching leaves a damaged file for the reader to name"
    bb = MeanColour()
    assert cache_features(root, bb, split="val", progress=False) == ep.n_frames == bb.calls, "not counted cached"
    assert load_features(root, MeanColour.name, ep.route_id, ep.n_frames).shape == (ep.n_frames, 5)
    assert cache_features(root, bb, split="val", progress=False) == 0, "whole again: cached"


FIFO_CHILD = """
import json, sys
from rivervln.data import DatasetFormatError, RiverVLNDataset
from rivervln.perception.feature_cache import cache_features, cache_features_of, load_features
from rivervln.policies.feature_samples import FeatureSamples
from stand_in_backbones import MeanColour

root, route = sys.argv[1], sys.argv[2]
said = []
for read in (lambda: load_features(root, MeanColour.name, route), lambda: FeatureSamples(root, "val", MeanColour.name,
                                                                                         None)):
    try:
        read()
        said.append("read")
    except DatasetFormatError as exc:
        said.append(str(exc))
said.append(cache_features_of(root, MeanColour.name, split="val", redo_damaged=False, progress=False))
said.append(cache_features(root, MeanColour(), split="val", progress=False))
print(json.dumps(said))
"""


def test_a_feature_file_that_is_a_fifo_is_named_unopened_and_the_cache_replaces_it(cached):
    root, ep, path = cached
    path.unlink()
    os.mkfifo(path)
    proc = subprocess.run([sys.executable, "-c", FIFO_CHILD, str(root), ep.route_id], capture_output=True, text=True,
                          timeout=300, cwd=TESTS, env={**os.environ, "PYTHONPATH": os.pathsep.join(
                              [str(TESTS), *filter(None, [os.environ.get("PYTHONPATH")])])})
    assert proc.returncode == 0, proc.stderr[-3000:]
    load, samples, offline, recached = json.loads(proc.stdout.strip().splitlines()[-1])
    for said in (load, samples):
        assert said.startswith(f"{path}: the feature file is a FIFO, not a regular file; run `rivervln features "
                               f"{root} --backbone {MeanColour.name}`"), said
    assert offline == 0 and recached == ep.n_frames, "counted as cached"
    assert path.is_file() and load_features(root, MeanColour.name, ep.route_id, ep.n_frames).shape == (ep.n_frames, 5)


def test_rivervln_features_counts_a_file_as_cached_only_when_it_reads_as_its_backbones(cached):
    """What `rivervln features` (cache_features_of) skips: a file of the named backbone's width, whole."""
    from rivervln.perception.backbone_spec import POLICY_BACKBONE, feature_dim
    from rivervln.perception.feature_cache import is_cached

    root, ep, _ = cached
    path = feature_path(root, POLICY_BACKBONE, ep.route_id)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        for content, cached_now in ((np.zeros((ep.n_frames, feature_dim(POLICY_BACKBONE)), np.float16), True),
                                    (np.zeros((ep.n_frames, 1280), np.float16), False),  # the pooled backbone's
                                    (b"garbage", False)):  # a FIFO: in a child process, above
            path.unlink(missing_ok=True)
            if isinstance(content, np.ndarray):
                np.save(path, content)
            else:
                path.write_bytes(content)
            assert is_cached(root, POLICY_BACKBONE, ep) is cached_now, content
            assert is_cached(root, POLICY_BACKBONE, ep, redo_damaged=False), "eval offline: there, for its reader"
    finally:
        shutil.rmtree(path.parent)


@pytest.mark.parametrize("how", ["file", "dangling file", "backbone folder"])
def test_a_feature_file_linked_out_of_the_dataset_is_named_and_the_cache_replaces_the_link(cached, tmp_path, how):
    """Whole features of the route, only out of the dataset: read through the link before; now refused
    as an image linked out is, and `rivervln features` computes the file again in place of the link (the
    file linked to is never written)."""
    root, ep, path = cached
    outside = tmp_path / "elsewhere" / path.name
    outside.parent.mkdir()
    shutil.copy(path, outside)
    good = outside.read_bytes()
    if how == "backbone folder":  # features/<backbone>/ itself a link out: the readers refuse it too
        folder = path.parent
        shutil.move(folder, tmp_path / "folder")
        folder.symlink_to(tmp_path / "folder", target_is_directory=True)
        said = f"{path}: the feature file is in a linked folder, at {(tmp_path / 'folder' / path.name).resolve()}"
    else:
        path.unlink()
        path.symlink_to(outside if how == "file" else tmp_path / "nowhere.npy")
        said = f"{path}: the feature file is a link to {(outside if how == 'file' else tmp_path / 'nowhere.npy')}"
    try:
        for read in (lambda: load_features(root, MeanColour.name, ep.route_id, ep.n_frames),
                     lambda: FeatureSamples(root, "val", MeanColour.name, None)):
            with pytest.raises(DatasetFormatError) as caught:
                read()
            assert str(caught.value).startswith(said), str(caught.value)
            assert f"out of the dataset folder {root.resolve()}" in str(caught.value), str(caught.value)
            assert f"rivervln features {root} --backbone {MeanColour.name}" in str(caught.value)
        if how == "backbone folder":  # refused by every writer: `rivervln features` and a DAgger round's cache
            for write in (lambda: cache_features_of(root, MeanColour.name, split="val", progress=False),
                          lambda: cache_features(root, MeanColour(), split="val", progress=False)):
                with pytest.raises(DatasetFormatError, match="is a link out of the dataset's folder"):
                    write()
            assert sorted(p.name for p in (tmp_path / "folder").iterdir()) == [path.name], "nothing written through"
            return
        assert cache_features_of(root, MeanColour.name, split="val", redo_damaged=False, progress=False) == 0, \
            "eval offline's caching leaves the link for the reader to name"
        assert cache_features(root, MeanColour(), split="val", progress=False) == ep.n_frames, "not counted cached"
        assert not path.is_symlink() and path.is_file(), "the link replaced by the file, not written through"
        assert outside.read_bytes() == good and not (tmp_path / "nowhere.npy").exists()
        assert load_features(root, MeanColour.name, ep.route_id, ep.n_frames).shape == (ep.n_frames, 5)
    finally:
        if how == "backbone folder":
            path.parent.unlink()
            shutil.move(tmp_path / "folder", path.parent)


def test_a_feature_file_linked_inside_the_dataset_reads_as_before(cached):
    """As an image may be a link to another file of the dataset, so may a feature file."""
    root, ep, path = cached
    kept = root / "kept.npy"
    shutil.copy(path, kept)
    path.unlink()
    path.symlink_to(os.path.relpath(kept, path.parent))
    try:
        assert load_features(root, MeanColour.name, ep.route_id, ep.n_frames).shape == (ep.n_frames, 5)
        assert cache_features(root, MeanColour(), split="val", progress=False) == 0, "cached"
    finally:
        kept.unlink()


def test_eval_offline_names_a_linked_feature_file_and_rivervln_features_replaces_it(tiny, tmp_path):
    """Through the commands: eval offline on the shipped checkpoint refuses a feature file linked out of the
    dataset, naming it; `rivervln features` computes it again where the link was."""
    from click.testing import CliRunner

    from rivervln.cli import main
    from rivervln.perception.backbone_spec import POLICY_BACKBONE, feature_dim
    from rivervln.policies.factory import SHIPPED_CHECKPOINTS

    root = tmp_path / "d"
    shutil.copytree(tiny, root, ignore=shutil.ignore_patterns("features"))
    for ep in RiverVLNDataset(root).episodes("val"):
        path = feature_path(root, POLICY_BACKBONE, ep.route_id)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.save(path, np.zeros((ep.n_frames, feature_dim(POLICY_BACKBONE)), np.float16))
    outside = tmp_path / "outside.npy"
    shutil.move(path, outside)
    path.symlink_to(outside)
    good = outside.read_bytes()
    shutil.copytree(SHIPPED_CHECKPOINTS / "pgt-nav", tmp_path / "shipped" / "pgt-nav")
    res = CliRunner().invoke(main, ["eval", "offline", "--data", str(root), "--split", "val", "--runs",
                                    str(tmp_path / "shipped"), "--out", str(tmp_path / "t.json")])
    assert res.exit_code == 1 and f"Error: DatasetFormatError: {path}: the feature file is a link to {outside}" \
        in res.output, res.output
    assert not (tmp_path / "t.json").exists() and "Traceback" not in res.output
    res = CliRunner().invoke(main, ["features", str(root), "--split", "val", "--workers", "1"])
    assert res.exit_code == 0, res.output
    assert not path.is_symlink() and np.load(path).shape == (ep.n_frames, feature_dim(POLICY_BACKBONE))
    assert outside.read_bytes() == good, "never written through the link"
