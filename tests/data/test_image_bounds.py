"""A dataset's images and frame tables (issue 34): regular files only (a FIFO blocked `dataset show` for
ever), and an image's pixels bounded from its header before it is decoded (60000x60000 was a PIL
traceback, 10000x10000 took 4.3 GB), by the bound import-bag uses."""

import io
import os
import shutil
import struct
import threading

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

from rivervln.cli import main
from rivervln.data import RiverVLNDataset
from rivervln.data.format import DatasetFormatError

LIMIT = 4096 * 3072  # the pixels of the largest image rivervln reads (import-bag's bound too)


@pytest.fixture()
def copy(tiny, tmp_path):
    root = tmp_path / "d"
    shutil.copytree(tiny, root)
    return root


def _jpeg_claiming(w: int, h: int) -> bytes:
    """A small real JPEG whose SOF header is rewritten to claim ``w`` x ``h`` pixels."""
    buf = io.BytesIO()
    Image.fromarray(np.zeros((16, 16, 3), np.uint8)).save(buf, format="JPEG")
    data = bytearray(buf.getvalue())
    at = data.index(b"\xff\xc0")
    data[at + 5:at + 9] = struct.pack(">HH", h, w)
    return bytes(data)


def _first_image(root):
    rid = RiverVLNDataset(root).route_ids()[0]
    ep = RiverVLNDataset(root).episode(rid)
    return rid, ep.image_path(0)


def _one_line(res, *says):
    assert res.exit_code == 1, res.output
    assert len(res.output.rstrip("\n").splitlines()) == 1, res.output
    assert res.output.startswith("Error: DatasetFormatError: "), res.output
    for s in says:
        assert s in res.output, res.output


@pytest.mark.parametrize("w, h", [(60000, 60000), (10000, 10000), (4097, 3072)])
def test_an_image_whose_header_claims_too_many_pixels_is_refused_undecoded(copy, w, h):
    rid, path = _first_image(copy)
    path.write_bytes(_jpeg_claiming(w, h))
    ep = RiverVLNDataset(copy).episode(rid)
    with pytest.raises(DatasetFormatError, match=f"{path.name}.*{LIMIT:,}"):
        ep.image(0)
    res = CliRunner().invoke(main, ["dataset", "show", str(copy), rid, "--out", str(copy.parent / "s.png")])
    _one_line(res, path.name, f"{LIMIT:,}")
    assert not (copy.parent / "s.png").exists()


def test_import_bag_and_the_loader_share_one_pixel_bound():
    from rivervln.data import bag_reader, format

    assert bag_reader.MAX_IMAGE_PIXELS is format.MAX_IMAGE_PIXELS == LIMIT


@pytest.fixture()
def fifo_at():
    made = []

    def make(path):
        path.unlink()
        os.mkfifo(path)
        opened = threading.Event()

        def writer():  # lets a reader that opened it see an empty file rather than block for ever
            os.close(os.open(path, os.O_WRONLY))
            opened.set()

        t = threading.Thread(target=writer, daemon=True)
        t.start()
        made.append((path, t))
        return opened

    yield make
    for path, t in made:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
        t.join(5)
        os.close(fd)


@pytest.mark.parametrize("verify", [False, True])
def test_an_image_that_is_a_fifo_is_refused_unopened(copy, fifo_at, verify):
    rid, path = _first_image(copy)
    opened = fifo_at(path)
    ep = RiverVLNDataset(copy, verify=verify).episode(rid)
    with pytest.raises(DatasetFormatError, match="not a regular file"):
        ep.image(0)
    res = CliRunner().invoke(main, ["dataset", "show", str(copy), rid, "--out", str(copy.parent / "s.png")])
    _one_line(res, path.name, "not a regular file")
    assert not opened.is_set()


def test_a_frame_table_that_is_a_fifo_is_refused_unopened(copy, fifo_at):
    rid, _ = _first_image(copy)
    opened = fifo_at(copy / "routes" / rid / "frames.parquet")
    with pytest.raises(DatasetFormatError, match="not a regular file"):
        RiverVLNDataset(copy).episode(rid).frames  # noqa: B018
    assert not opened.is_set()


def test_verify_names_a_fifo_without_reading_it(copy, fifo_at):
    rid, path = _first_image(copy)
    opened = fifo_at(path)
    res = CliRunner().invoke(main, ["dataset", "verify", str(copy)])
    assert res.exit_code == 1 and f"{path.name}: is a FIFO, not a regular file" in res.output, res.output
    assert not opened.is_set(), "verify opened the FIFO for its checksum"
