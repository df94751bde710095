"""Worlds with bad fields are refused on load with a WorldFormatError naming the field."""
import copy
import json
import math
import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rivervln.errors import WorldFormatError
from rivervln.world import load_world, sample_world, world_from_dict


@pytest.fixture(scope="module")
def world_dict():
    return json.loads(json.dumps(sample_world(0).to_dict()))


def _set(path, value):
    def mutate(d):
        *head, last = path
        for key in head:
            d = d[key]
        d[last] = value
    return mutate


CASES = [
    (_set(["seed"], -1), "seed"),
    (_set(["branches", 0, "points", 3], [1e300, 0.0]), "branches[0].points[3][0]"),
    (_set(["branches", 0, "points", 3], [math.nan, 0.0]), "branches[0].points[3][0]"),
    (_set(["start_pose", 0], math.inf), "start_pose[0]"),
    (_set(["start_pose", 2], math.nan), "start_pose[2]"),
    (_set(["objects", 0, "size", 0], 1e308), "objects[0].size[0]"),
    (_set(["objects", 1, "pose", 1], -math.inf), "objects[1].pose[1]"),
    (_set(["branches", 0, "widths", 0], -3.0), "branches[0].widths[0]"),
    (_set(["branches", 0, "blocks", 0, "type"], "volcano"), "branches[0].blocks[0].type"),
    (_set(["objects", 0, "geometry", "piers"], [[1.0]]), "objects[0].geometry.piers[0]"),
    (_set(["objects", 0, "geometry", "clearance"], "high"), "objects[0].geometry.clearance"),
    (_set(["objects", 0, "category"], "volcano"), "objects[0].category"),
    (_set(["objects", 0, "branch"], 99), "objects[0].branch"),
    (_set(["objects", 0, "parent"], 12345), "objects[0].parent"),
    (_set(["branches", 1, "parent"], 77), "branches[1].parent"),
    (_set(["branches", 0, "widths"], [5.0]), "branches[0].widths"),
    (_set(["family"], "lunar"), "family"),
    (_set(["options", "length"], math.nan), "options.length"),
    (_set(["options", "length"], 1e9), "options.length"),
    (_set(["options", "forks"], -7), "options.forks"),
    (_set(["options", "forks"], 1.5), "options.forks"),
    (_set(["options", "family"], 123), "options.family"),
    (_set(["options", "require_bridge"], "yes"), "options.require_bridge"),
    (_set(["options", "colour"], "red"), "options"),
    (_set(["options"], [1, 2]), "options"),
    (_set(["objects", 0, "attributes", "count"], 10**30), "objects[0].attributes.count"),
    (_set(["objects", 0, "attributes", "count"], -2), "objects[0].attributes.count"),
    (_set(["objects", 0, "attributes", "color"], "x" * 10_000), "objects[0].attributes.color"),
    (_set(["objects", 0, "attributes"], {f"k{i}": i for i in range(100_000)}), "objects[0].attributes"),
]


@pytest.mark.parametrize("mutate, field", CASES, ids=[c[1] for c in CASES])
def test_a_bad_field_is_named(world_dict, mutate, field):
    assert world_dict["objects"][0]["category"] == "bridge"
    bad = copy.deepcopy(world_dict)
    mutate(bad)
    with pytest.raises(WorldFormatError) as err:
        world_from_dict(bad, source="w.json")
    assert f"w.json: {field} " in str(err.value)
    assert len(str(err.value)) < 400, "the message quotes a bounded excerpt of the value"


def test_a_good_world_loads_and_a_missing_bridge_span_is_named(world_dict):
    assert world_from_dict(copy.deepcopy(world_dict)).objects[0].category == "bridge"
    bad = copy.deepcopy(world_dict)
    del bad["objects"][0]["geometry"]["span"]
    with pytest.raises(WorldFormatError, match=r"objects\[0\]\.geometry\.span is required for a bridge"):
        world_from_dict(bad)


def test_a_world_of_hand_made_options_loads_where_they_are_sane(world_dict):
    """A world built by hand records no options, or some; the generator's own are all in range."""
    for options in ({}, {"forks": 0}, {"family": None, "length": None}, world_dict["options"]):
        assert world_from_dict(copy.deepcopy(world_dict) | {"options": options}).options == options


def test_a_number_of_thousands_of_digits_is_named_not_a_traceback(world_dict, tmp_path):
    path = tmp_path / "w.json"
    path.write_text(json.dumps(world_dict).replace('"seed": 0', '"seed": ' + "9" * 5000, 1))
    with pytest.raises(WorldFormatError, match="not valid JSON"):
        load_world(path)


def test_binary_and_unreadable_files(tmp_path):
    binary = tmp_path / "w.json"
    binary.write_bytes(b"\xff\xfe\x00\x81binary")
    with pytest.raises(WorldFormatError, match="not a text"):
        load_world(binary)
    with pytest.raises(WorldFormatError, match="cannot be read"):
        load_world(tmp_path)  # a folder
    if os.geteuid() != 0:  # root reads any file
        locked = tmp_path / "locked.json"
        locked.write_text("{}")
        locked.chmod(0)
        with pytest.raises(WorldFormatError, match="cannot be read"):
            load_world(locked)


def _leaves(d, path=()):
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _leaves(v, (*path, k))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            yield from _leaves(v, (*path, i))
    else:
        yield path


JUNK = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**30, 10**30), st.none(),
                 st.booleans(), st.text(max_size=5), st.lists(st.floats(), max_size=3),
                 st.dictionaries(st.text(max_size=3), st.integers(), max_size=2))


@settings(max_examples=300, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_any_mutated_leaf_loads_or_is_named(world_dict, data):
    leaves = list(_leaves(world_dict))
    bad = copy.deepcopy(world_dict)
    for _ in range(data.draw(st.integers(1, 3))):
        path = leaves[data.draw(st.integers(0, len(leaves) - 1))]
        _set(list(path), data.draw(JUNK))(bad)
    try:
        world = world_from_dict(bad)
    except WorldFormatError:
        return
    assert all(math.isfinite(v) for o in world.objects for v in (*o.pose, *o.size))
