import json
import math
from collections import Counter

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from rivervln.errors import ConfigError
from rivervln.world import CATEGORIES, FAMILIES, sample_world
from rivervln.world.categories import IN_WATER_CATEGORIES, UNIQUE_COLOR_CATEGORIES
from rivervln.world.footprints import footprint, obstacle_parts

SEEDS = range(8)


@pytest.fixture(scope="module")
def worlds():
    return [sample_world(s) for s in SEEDS]


def test_same_seed_same_world_and_bytes():
    a, b = sample_world(42), sample_world(42)
    assert a == b
    assert json.dumps(a.to_dict()) == json.dumps(b.to_dict())
    assert sample_world(43) != a


def test_network_has_a_fork_with_left_and_right_branches(worlds):
    for w in worlds:
        assert len(w.branches) == 3
        trunk, left, right = w.branches
        assert (left.parent, left.side, right.parent, right.side) == (0, "left", 0, "right")
        h = trunk.headings[-1]
        forward = np.array([math.cos(h), math.sin(h)])
        for child, sign in ((left, 1), (right, -1)):
            assert np.allclose(child.points[0], trunk.points[-1])
            step = child.points[-1] - child.points[0]
            cross = forward[0] * step[1] - forward[1] * step[0]
            assert sign * cross > 0, "the left branch must end up to the left of the trunk's heading"


def test_channel_length_widths_and_bend_radius(worlds):
    for w in worlds:
        assert 150.0 <= w.channel_length <= 400.0
        for b in w.branches:
            assert np.all(b.widths >= 20.0 - 1e-9) and np.all(b.widths <= 60.0 + 1e-9)
            assert np.all(np.abs(np.diff(b.widths)) < 1.5), "widths must vary smoothly"
            for block in b.blocks:
                if block.type == "bend":
                    assert block.params["radius"] >= 30.0
            h = np.unwrap(b.headings)
            curvature = np.abs(np.diff(h)) / np.maximum(np.diff(b.s), 1e-9)
            assert curvature.max() <= 1 / 30.0 + 0.005


def test_water_is_one_connected_region(worlds):
    for w in worlds:
        assert w.water.geom_type == "Polygon", "all branches must join into one body of water"


def test_all_sixteen_categories_across_a_handful_of_seeds(worlds):
    seen = Counter(o.category for w in worlds for o in w.objects)
    assert set(seen) == set(CATEGORIES), f"missing {set(CATEGORIES) - set(seen)}"


def test_bridges_span_the_channel_with_ordered_openings(worlds):
    for w in worlds:
        bridges = w.objects_of("bridge")
        assert any(b.attributes["count"] >= 2 for b in bridges)
        for bridge in bridges:
            branch = w.branch(bridge.branch)
            openings = sorted(w.children(bridge.id), key=lambda o: o.attributes["index"])
            assert len(openings) == bridge.attributes["count"] and 1 <= len(openings) <= 4
            assert all(o.size[1] >= 5.0 for o in openings)
            d = [o.d for o in openings]
            assert d == sorted(d, reverse=True), "index 1 is the leftmost opening (largest d)"
            sides = [o.attributes["side"] for o in openings]
            if len(openings) >= 2:
                assert sides[0] == "left" and sides[-1] == "right"
            heading = branch.pose_at(bridge.s)[2]
            assert abs(math.remainder(bridge.pose[2] - heading, 2 * math.pi)) < 1e-6, "square to the channel"
            total = sum(o.size[1] for o in openings) + sum(p[1] for p in bridge.geometry["piers"])
            assert total == pytest.approx(branch.width_at(bridge.s), abs=1e-6)
            assert w.in_water([o.xy for o in openings]).all()
            assert (w.clearance([o.xy for o in openings]) >= 2.0).all()


def test_gates_and_signs(worlds):
    gates = [g for w in worlds for g in w.objects_of("light_gate")]
    assert gates
    for gate in gates:
        assert 6.0 <= gate.size[1] <= 10.0
    for w in worlds:
        for gate in w.objects_of("light_gate"):
            assert w.in_water(gate.xy)
        signs = w.objects_of("direction_sign")
        assert len(signs) == 1
        sign = signs[0]
        trunk = w.branches[0]
        assert sign.branch == trunk.id and sign.attributes["direction"] in ("left", "right")
        assert trunk.length - 45.0 <= sign.s <= trunk.length, "the sign stands shortly before the fork"
        facing = math.remainder(sign.pose[2] - (trunk.pose_at(sign.s)[2] + math.pi), 2 * math.pi)
        assert abs(facing) < 1e-6, "the sign faces the approaching vessel"


def test_unique_colours_for_targetable_categories(worlds):
    for w in worlds:
        pairs = Counter((o.category, o.attributes.get("color")) for o in w.objects
                        if o.category in UNIQUE_COLOR_CATEGORIES)
        assert all(n == 1 for n in pairs.values()), pairs


def test_objects_stand_where_they_belong_and_do_not_overlap(worlds):
    for w in worlds:
        placed = [o for o in w.objects if o.category != "bridge_opening"]
        for o in placed:
            fp = footprint(o)
            if o.category in ("buoy", "barrel", "rock", "moored_boat"):
                assert w.water.contains(fp), o
            elif o.category in ("building", "house", "tower", "lighthouse", "tree", "crane", "lamp_post"):
                assert not fp.intersects(w.water), o
            for part in obstacle_parts(o):
                assert o.category in IN_WATER_CATEGORIES and part.intersects(w.water)
        polys = [footprint(o) for o in placed if o.category not in ("bridge", "dock", "moored_boat")]
        tree = shapely.STRtree(polys)
        pairs = tree.query(polys, predicate="intersects")
        assert np.all(pairs[0] == pairs[1]), "object footprints overlap"


def test_options_forks_families_and_errors():
    assert len(sample_world(5, forks=0).branches) == 1
    assert len(sample_world(5, forks=2).branches) == 5
    for fam in FAMILIES:
        assert sample_world(3, family=fam).family == fam
    with pytest.raises(ConfigError, match="unknown key"):
        sample_world(1, colour="red")
    with pytest.raises(ConfigError, match="family"):
        sample_world(1, family="desert")
    with pytest.raises(ConfigError):
        sample_world(-1)


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 10**6), st.sampled_from([0, 1, 2]), st.sampled_from([None, *FAMILIES]))
def test_invariants_hold_for_any_seed(seed, forks, family):
    w = sample_world(seed, forks=forks, family=family)
    assert 150.0 <= w.channel_length <= 400.0
    assert len(w.branches) == 1 + 2 * forks
    assert w.water.geom_type == "Polygon"
    assert w.in_water(np.array(w.start_pose[:2]))
    assert not w.footprint_collides(np.array(w.start_pose))
    for o in w.objects_of("bridge_opening"):
        assert o.size[1] >= 5.0
    pairs = Counter((o.category, o.attributes.get("color")) for o in w.objects
                    if o.category in UNIQUE_COLOR_CATEGORIES)
    assert max(pairs.values()) == 1
    assert len(w.objects_of("direction_sign")) == forks
