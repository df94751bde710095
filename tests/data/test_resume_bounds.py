"""A resumed build (or DAgger round) reuses a finished route's summary from its episode.json: read
bounded and checked, never trusted whole."""

import pytest

from rivervln.data import RouteSpec
from rivervln.data.episode import build_route, built_route_meta
from rivervln.data.format import DatasetFormatError
from rivervln.utils.bounded_read import MAX_JSON_BYTES

SPEC = RouteSpec(0, "val", 2, "left", ("urban", "rural"), "train")


@pytest.mark.parametrize("content, says", [
    (b"{not json", "cannot be read as JSON"),
    (b"[1, 2]", "no summary object"),
    (b'{"summary": 3}', "no summary object"),
    (b"\xff\xfe", "cannot be read as JSON"),
])
def test_a_damaged_finished_route_is_named_not_reused(tmp_path, content, says):
    folder = tmp_path / "routes" / SPEC.route_id
    folder.mkdir(parents=True)
    (folder / "episode.json").write_bytes(content)
    with pytest.raises(DatasetFormatError, match=says) as caught:
        build_route(SPEC, None, tmp_path)  # the route exists: no renderer is needed to reuse it
    assert str(folder) in str(caught.value) and "delete" in str(caught.value)


def test_an_oversized_or_non_regular_episode_json_is_refused_before_it_is_read(tmp_path):
    folder = tmp_path / "big"
    folder.mkdir()
    with open(folder / "episode.json", "wb") as f:
        f.truncate(MAX_JSON_BYTES + 1)  # sparse: no disk used
    with pytest.raises(DatasetFormatError, match="delete"):
        built_route_meta(folder)
    (tmp_path / "dir" / "episode.json").mkdir(parents=True)
    with pytest.raises(DatasetFormatError):
        built_route_meta(tmp_path / "dir")


def test_a_finished_route_gives_its_summary(tmp_path):
    folder = tmp_path / "routes" / SPEC.route_id
    folder.mkdir(parents=True)
    (folder / "episode.json").write_text('{"summary": {"route_id": "x", "frames": 3}}')
    assert build_route(SPEC, None, tmp_path) == {"route_id": "x", "frames": 3}
