"""Per-frame backbone features of a dataset, computed once and stored as float16.

    DIR/features/<backbone name>/<route_id>.npy     (n_frames, dim) float16, frame order

Keyed by dataset (its directory) and backbone (its name). Each route's file is written to a temporary
name and renamed, so a killed run resumes with the routes it had not finished; a route's file counts as
cached only where it reads as one (:mod:`rivervln.perception.feature_file`: inside the dataset, a
regular file, a .npy header of frames x the backbone's width, as long as it says, finite), so a damaged
one (a FIFO, an .npz, garbage, another backbone's, a link out of the dataset) is computed again: the
rename replaces a link, never writing through it; ``features/`` or ``features/<backbone>/`` a link is
refused before anything is written. A progress bar counts frames. Training and
offline evaluation read these; in closed loop only the newest frame goes through the backbone.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from rivervln.data import DatasetFormatError, RiverVLNDataset
from rivervln.perception.backbone import Backbone
from rivervln.perception.backbone_spec import BackboneUnavailable, feature_dim
from rivervln.perception.feature_file import read_feature_file, recache_hint
from rivervln.utils.atomic import atomic_write
from rivervln.utils.folder_lock import exclusive_folder
from rivervln.utils.parallel import free_cores, map_jobs, set_torch_threads, worker_local


def feature_path(root: str | Path, backbone_name: str, route_id: str) -> Path:
    return Path(root) / "features" / backbone_name / f"{route_id}.npy"


def cache_features(root: str | Path, backbone: Backbone, split: str | None = None, batch: int = 4,
                   progress: bool = True) -> int:
    """Compute the feature files that are missing or damaged (:func:`is_cached`); returns the number of
    frames computed."""
    ds = RiverVLNDataset(root)
    _check_folders(root, backbone.name)
    episodes = [ep for ep in ds.episodes(split) if not is_cached(root, backbone.name, ep, backbone.dim)]
    total = sum(ep.n_frames for ep in episodes)
    bar = tqdm(total=total, unit="frame", disable=not progress, desc=f"features ({backbone.name})")
    for ep in episodes:
        _save_atomic(feature_path(root, backbone.name, ep.route_id), _episode_features(ep, backbone, batch, bar.update))
    bar.close()
    return total


def is_cached(root, backbone_name: str, ep, width: int | None = None, redo_damaged: bool = True) -> bool:
    """Whether episode ``ep``'s features of the backbone are cached: its file reads as features of its
    frames (:func:`~rivervln.perception.feature_file.read_feature_file`; ``width`` None: the named
    backbone's, where rivervln knows it); with ``redo_damaged`` False, whether anything is there at all
    (a damaged file is then left for the reader to name)."""
    path = feature_path(root, backbone_name, ep.route_id)
    if not redo_damaged:
        return path.exists() or path.is_symlink()
    try:
        read_feature_file(path, ep.n_frames, width or _backbone_width(backbone_name), backbone_name, "", Path(root))
    except DatasetFormatError:
        return False
    return True


def cache_features_of(root: str | Path, backbone_name: str, split: str | None = None, batch: int = 4,
                      workers: int = 1, threads: int | None = None, progress: bool = True,
                      redo_damaged: bool = True) -> int:
    """:func:`cache_features` with the named backbone on ``workers`` processes (one route at a time
    each), every one on ``threads`` torch (and ONNX Runtime) threads; ``threads`` None: the cores not
    busy now, shared out (:func:`free_cores`). Returns the number of frames computed: of the routes whose
    file is missing or damaged (:func:`is_cached`; ``redo_damaged`` False: missing only). One writer at a
    time holds the backbone's feature folder; the name is checked before it is made (:func:`feature_dim`:
    BackboneUnavailable for one it cannot run), and a run that fails removes the folders it made while
    they are still empty."""
    ds = RiverVLNDataset(root)
    folders = _check_folders(root, backbone_name)
    if all(is_cached(root, backbone_name, ep, redo_damaged=redo_damaged) for ep in ds.episodes(split)):
        return 0  # every route's features are cached (a stand-in backbone's too: nothing to run)
    feature_dim(backbone_name)  # BackboneUnavailable for a name it cannot run, before any folder is made
    made = [folder for folder in folders if not folder.exists()]
    try:
        with exclusive_folder(folders[1], "features"):
            return _cache(root, ds, backbone_name, split, batch, workers, threads, progress, redo_damaged)
    except BaseException:
        for folder in reversed(made):  # the backbone's folder, then features/, each only while empty
            with contextlib.suppress(OSError):
                folder.rmdir()
        raise


def _check_folders(root, backbone_name: str) -> tuple[Path, Path]:
    """``features/`` and ``features/<backbone>/``, refused (:class:`DatasetFormatError`) where either is a link:
    the cache is written inside the dataset, as its routes are."""
    folders = (Path(root) / "features", Path(root) / "features" / backbone_name)
    for folder in folders:
        if folder.is_symlink():  # the cache lives in the dataset, as its routes do
            raise DatasetFormatError(f"{folder} is a link out of the dataset's folder; the feature cache is "
                                     "written inside the dataset: remove the link and run `rivervln features` again")
    return folders


def _cache(root, ds, backbone_name: str, split: str | None, batch: int, workers: int, threads: int | None,
           progress: bool, redo_damaged: bool) -> int:
    todo = [ep for ep in ds.episodes(split) if not is_cached(root, backbone_name, ep, redo_damaged=redo_damaged)]
    threads = threads or max(1, free_cores() // max(workers, 1))
    bar = tqdm(total=sum(ep.n_frames for ep in todo), unit="frame", disable=not progress,
               desc=f"features ({backbone_name}, {workers} x {threads} threads)")
    jobs = [(str(root), backbone_name, ep.route_id, batch) for ep in todo]
    before = torch.get_num_threads()  # one worker runs here: give the caller its thread count back
    try:
        for n in map_jobs(_route_features, jobs, workers, init=set_torch_threads, init_args=(threads,)):
            bar.update(n)
    finally:
        torch.set_num_threads(before)
        bar.close()
    return bar.n


def _route_features(job: tuple[str, str, str, int]) -> int:
    from rivervln.perception.backbone import backbone_from_name

    root, name, route_id, batch = job
    backbone = worker_local(f"backbone {name}", lambda: backbone_from_name(name))
    ep = RiverVLNDataset(root).episode(route_id)
    _save_atomic(feature_path(root, name, route_id), _episode_features(ep, backbone, batch))
    return ep.n_frames


def _episode_features(ep, backbone: Backbone, batch: int, done: Callable[[int], object] | None = None) -> np.ndarray:
    """(n_frames, dim) float16 features of an episode's frames, ``batch`` at a time; ``done(n)`` after each."""
    out = np.empty((ep.n_frames, backbone.dim), np.float16)
    for start in range(0, ep.n_frames, batch):
        idx = range(start, min(start + batch, ep.n_frames))
        out[start:start + len(idx)] = backbone(np.stack([ep.image(k) for k in idx])).astype(np.float16)
        if done is not None:
            done(len(idx))
    return out


def load_features(root: str | Path, backbone_name: str, route_id: str, n_frames: int | None = None) -> np.ndarray:
    """The cached (n_frames, width) features of a route, checked by their header before they are read
    (:func:`~rivervln.perception.feature_file.read_feature_file`: inside the dataset, a regular file, a
    .npy array of frames x the backbone's width, as long as its header says, finite); anything else is a
    :class:`DatasetFormatError` naming the file and the `rivervln features` command that caches it again."""
    path = feature_path(root, backbone_name, route_id)
    return read_feature_file(path, n_frames, _backbone_width(backbone_name), backbone_name,
                             recache_hint(root, backbone_name), Path(root))


def _backbone_width(name: str) -> int | None:
    """The width of the named backbone's features; None for a name this rivervln does not parse (a
    stand-in backbone's width is its caller's to check)."""
    try:
        return feature_dim(name)
    except BackboneUnavailable:
        return None


def _save_atomic(path: Path, array: np.ndarray) -> None:
    def write(tmp: Path) -> None:
        with open(tmp, "wb") as fh:  # a handle: np.save would add ".npy" to a path
            np.save(fh, array)

    atomic_write(path, write, managed=True)  # a damaged cache file (a FIFO too) is replaced
