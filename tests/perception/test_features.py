import numpy as np
import pytest

from rivervln.data import DatasetFormatError, RiverVLNDataset
from rivervln.perception.backbone import EfficientNetLite0, backbone_from_name
from rivervln.perception.backbone_spec import COLUMNS_BACKBONE, DEFAULT_BACKBONE, BackboneUnavailable
from rivervln.perception.feature_cache import cache_features, feature_path, load_features
from stand_in_backbones import MeanColour


def test_efficientnet_lite0_features():
    bb = EfficientNetLite0()
    rng = np.random.default_rng(0)
    imgs = rng.integers(0, 255, size=(2, 288, 512, 3), dtype=np.uint8)
    f = bb(imgs)
    assert f.shape == (2, 1280) and np.isfinite(f).all()
    assert np.allclose(bb(imgs), f, atol=1e-5), "frozen and deterministic"
    assert not np.allclose(f[0], f[1])
    assert bb.name == "efficientnet-lite0-256x144"
    half = imgs.reshape(2, 144, 2, 256, 2, 3).mean(axis=(2, 4)).round().astype(np.uint8)
    assert np.abs(bb(half) - f).max() < 0.1 < np.abs(bb(imgs[:, ::2, ::2]) - f).max(), "area-downsampled"
    assert bb.classify(imgs[:1]).shape == (1, 1000)


def test_column_tokens_keep_the_layout_and_pool_to_the_pooled_feature():
    cols, pooled = backbone_from_name(COLUMNS_BACKBONE), backbone_from_name(DEFAULT_BACKBONE)
    assert cols.dim == 8 * pooled.dim and cols.name.endswith("-cols8") and pooled.name == DEFAULT_BACKBONE
    rng = np.random.default_rng(0)
    imgs = rng.integers(100, 156, (1, 288, 512, 3)).astype(np.uint8)
    c = cols(imgs).reshape(1, 8, -1)
    assert np.allclose(c.mean(1), pooled(imgs), atol=1e-4), "the columns' mean is the pooled feature"
    changed = imgs.copy()
    changed[:, 60:230, 448:] = rng.integers(0, 255, (1, 170, 64, 3))  # something appears at the right edge
    delta = np.abs(cols(changed).reshape(1, 8, -1) - c).mean(2)[0]
    assert delta[7] > 3 * delta[0] and delta.argmax() >= 6, f"the right columns see it, the left ones hardly: {delta}"
    with pytest.raises(BackboneUnavailable, match="unknown backbone"):
        backbone_from_name("resnet-50")


class FreshMeanColour(MeanColour):
    name = "mean-colour-fresh"  # a cache no other test has filled


def test_cache_is_resumable_and_validated(tiny):
    bb = FreshMeanColour()
    ds = RiverVLNDataset(tiny)
    first = ds.episodes("val")[0]
    n = cache_features(tiny, bb, split="val", progress=False)
    assert n == first.n_frames and bb.calls == n
    feats = load_features(tiny, bb.name, first.route_id, first.n_frames)
    assert feats.dtype == np.float16 and feats.shape == (first.n_frames, 5)
    assert np.allclose(feats[3], bb(first.image(3)[None])[0], atol=2e-3)
    assert cache_features(tiny, bb, split="val", progress=False) == 0, "a second run has nothing to do"
    path = feature_path(tiny, bb.name, first.route_id)
    path.write_bytes(b"broken")
    with pytest.raises(DatasetFormatError, match="corrupt"):
        load_features(tiny, bb.name, first.route_id)
    path.unlink()  # the shared tiny dataset goes back to a clean, resumable state
    assert cache_features(tiny, bb, split="val", progress=False) == first.n_frames
    with pytest.raises(DatasetFormatError, match="no cached features"):
        load_features(tiny, "other-backbone", first.route_id)


def test_imagenet_weights_on_a_real_photo():
    """matplotlib ships a real photograph (Grace Hopper in uniform): the weights must know it."""
    from pathlib import Path

    import matplotlib
    from PIL import Image

    photo = Path(matplotlib.get_data_path()) / "sample_data" / "grace_hopper.jpg"
    img = np.asarray(Image.open(photo).convert("RGB").resize((512, 288)))[None]
    top5 = np.argsort(-EfficientNetLite0().classify(img)[0])[:5]
    assert 652 in top5, "ImageNet class 652, military uniform"


def test_the_named_cache_shares_routes_among_workers_with_the_threads_asked(tiny, tmp_path):
    import shutil

    import torch
    from click.testing import CliRunner

    from rivervln.cli import main
    from rivervln.perception.feature_cache import cache_features_of
    from rivervln.utils.parallel import free_cores

    name = "efficientnet-lite0-256x144-cols2"
    data = tmp_path / "d"
    shutil.copytree(tiny, data, ignore=shutil.ignore_patterns("features"))
    eps = RiverVLNDataset(data).episodes("val")
    res = CliRunner().invoke(main, ["features", str(data), "--split", "val", "--backbone", name, "--workers", "2",
                                    "--threads", "1"])
    assert res.exit_code == 0 and f"cached {sum(e.n_frames for e in eps)} frames" in res.output, res.output
    bb = backbone_from_name(name)
    ep = eps[-1]
    feats = load_features(data, name, ep.route_id, ep.n_frames)
    want = bb(np.stack([ep.image(0), ep.image(ep.n_frames - 1)]))
    assert np.allclose(feats[[0, -1]], want, rtol=1e-2, atol=1e-2), "float16 of the backbone's features"
    before = torch.get_num_threads()
    assert cache_features_of(data, name, split="val", workers=1, threads=1, progress=False) == 0, "all cached"
    assert torch.get_num_threads() == before, "a run in this process gives its thread count back"
    import os

    assert 1 <= free_cores() <= os.cpu_count()


@pytest.mark.parametrize("name, says", [
    ("efficientnet-lite0-99999x99999-cols8", "99999x99999"),  # tried to allocate 480 GB
    ("efficientnet-lite0-2049x144", "2049x144"),
    ("efficientnet-lite0-0x0", "0x0"),  # a traceback from inside the network
    ("efficientnet-lite0-31x32", "31x32"),
    ("efficientnet-lite0-256x144-cols257", "257 column"),
    ("efficientnet-lite0-256x144-cols99999999", "cols99999999.*out of range"),
    ("efficientnet-lite0-256x144-cols0", "efficientnet-lite0-256x144"),  # another spelling of the pooled one
    ("efficientnet-lite0-0256x144-cols8", COLUMNS_BACKBONE),  # ... and of the policies' (another cache folder)
])
def test_a_backbone_name_out_of_range_or_not_as_rivervln_spells_it_is_refused(name, says):
    from rivervln.perception.backbone_spec import feature_dim, parse_backbone_name

    for use in (parse_backbone_name, feature_dim, backbone_from_name):
        with pytest.raises(BackboneUnavailable, match=says):
            use(name)


def test_the_backbone_sizes_at_the_bounds_are_names_rivervln_knows():
    from rivervln.perception.backbone_spec import feature_dim, parse_backbone_name

    for name, size, columns in (("efficientnet-lite0-32x32", (32, 32), 0),
                                ("efficientnet-lite0-2048x2048-cols256", (2048, 2048), 256),
                                (COLUMNS_BACKBONE, (256, 144), 8)):
        assert parse_backbone_name(name) == (size, columns)
        assert feature_dim(name) == 1280 * max(columns, 1)
    with pytest.raises(BackboneUnavailable, match="2048"):
        EfficientNetLite0(input_size=(4096, 4096))


def test_features_with_a_backbone_it_cannot_run_or_a_route_it_cannot_read_leave_no_folder(tiny, tmp_path):
    """`rivervln features DATA --backbone efficientnet-lite0-99999x99999-cols8` tried to allocate 480 GB and
    left features/<name>/ behind, empty; a failure on a damaged route left the same."""
    import shutil

    from click.testing import CliRunner

    from rivervln.cli import main

    data = tmp_path / "d"
    shutil.copytree(tiny, data, ignore=shutil.ignore_patterns("features"))
    for name in ("efficientnet-lite0-99999x99999-cols8", "efficientnet-lite0-0x0"):
        res = CliRunner().invoke(main, ["features", str(data), "--split", "val", "--backbone", name, "--workers", "1"])
        assert res.exit_code == 1 and res.output.startswith("Error: BackboneUnavailable: "), res.output
        assert not (data / "features").exists(), "nothing written"
    for ep in RiverVLNDataset(data).episodes("val"):
        (ep.dir / "images" / str(ep.frames["image"][0])).write_bytes(b"not a jpeg")
    res = CliRunner().invoke(main, ["features", str(data), "--split", "val", "--workers", "1"])
    assert res.exit_code == 1 and "Error: DatasetFormatError: " in res.output, res.output
    assert not (data / "features").exists(), "no empty folder left by a failed run"
