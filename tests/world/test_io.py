import json

import pytest

from rivervln.errors import WorldFormatError
from rivervln.world import load_world, sample_world, save_world


@pytest.fixture(scope="module")
def world():
    return sample_world(11)


def test_round_trip(tmp_path, world):
    path = save_world(world, tmp_path / "w.json")
    back = load_world(path)
    assert back == world
    assert back.branches[1].side == world.branches[1].side
    assert [o.to_dict() for o in back.objects] == [o.to_dict() for o in world.objects]
    assert back.water.equals(world.water)
    assert not list(tmp_path.glob(".*tmp")), "no temporary file left behind"


def test_malformed_json(tmp_path):
    p = tmp_path / "bad.json"
    p.write_text("{not json")
    with pytest.raises(WorldFormatError, match="not valid JSON"):
        load_world(p)


def test_wrong_version_and_schema(tmp_path, world):
    data = world.to_dict()
    data["version"] = 99
    p = tmp_path / "v.json"
    p.write_text(json.dumps(data))
    with pytest.raises(WorldFormatError, match="version 99"):
        load_world(p)
    data = world.to_dict()
    data["schema"] = "something.else"
    p.write_text(json.dumps(data))
    with pytest.raises(WorldFormatError, match="schema"):
        load_world(p)


def test_bad_content_is_named(tmp_path, world):
    data = world.to_dict()
    data["objects"][0]["category"] = "submarine"
    p = tmp_path / "c.json"
    p.write_text(json.dumps(data))
    with pytest.raises(WorldFormatError, match="submarine"):
        load_world(p)
    data = world.to_dict()
    del data["branches"]
    p.write_text(json.dumps(data))
    with pytest.raises(WorldFormatError, match="missing"):
        load_world(p)
    data = world.to_dict()
    data["branches"][0]["widths"] = [1.0]
    p.write_text(json.dumps(data))
    with pytest.raises(WorldFormatError, match="branch"):
        load_world(p)
    with pytest.raises(WorldFormatError, match="no such"):
        load_world(tmp_path / "missing.json")
