import numpy as np
import pytest

from rivervln.world import sample_world
from rivervln.world.footprints import obstacle_parts


@pytest.fixture(scope="module")
def world():
    return sample_world(4)


def test_in_water_and_clearance(world):
    start = np.array(world.start_pose[:2])
    assert world.in_water(start)
    far = np.array([world.bounds[0] + 1.0, world.bounds[1] + 1.0])
    assert not world.in_water(far)
    assert world.clearance(far) == 0.0
    trunk = world.branches[0]
    s = trunk.length / 2
    centre = trunk.point_at(s, 0.0)
    width = trunk.width_at(s)
    # clearance never exceeds the distance to the bank, and is close to it on an open centerline
    near_bank = trunk.point_at(s, width / 2 - 1.0)
    assert world.clearance(near_bank) == pytest.approx(1.0, abs=0.3)
    assert world.clearance(centre) <= width / 2 + 1e-6
    batch = world.clearance(np.stack([centre, near_bank, far]))
    assert batch.shape == (3,)


def test_obstacles_are_not_water(world):
    bridge = world.objects_of("bridge")[0]
    piers = obstacle_parts(bridge)
    if piers:
        c = np.array(piers[0].centroid.coords[0])
        assert not world.in_water(c)
        assert world.footprint_collides(np.array([c[0], c[1], 0.0]))


def test_footprint_collision(world):
    pose = np.array(world.start_pose)
    assert not world.footprint_collides(pose)
    trunk = world.branches[0]
    s = 8.0
    w = trunk.width_at(s)
    heading = trunk.pose_at(s)[2]
    on_bank = np.append(trunk.point_at(s, w / 2 - 0.2), heading)  # hull half over the bank
    assert world.footprint_collides(on_bank)
    poses = np.stack([pose, on_bank, pose])
    assert world.footprint_collides(poses).tolist() == [False, True, False]


def test_occupancy_grid(world):
    grid = world.occupancy_grid(0.5)
    start = np.array(world.start_pose[:2])
    assert not grid.is_occupied(start)
    assert grid.is_occupied(np.array([world.bounds[0] + 0.2, world.bounds[1] + 0.2]))
    assert grid.is_occupied(np.array([1e6, 1e6])), "outside the grid counts as blocked"
    rc = grid.world_to_cell(start)
    assert np.allclose(grid.cell_to_world(rc), start, atol=0.5)
    inflated = world.occupancy_grid(0.5, inflate=1.5)
    assert inflated.occupied.sum() > grid.occupied.sum()
    assert np.all(inflated.occupied[grid.occupied])
    field = grid.distance_field()
    r, c = rc
    assert field[r, c] == pytest.approx(world.clearance(start), abs=0.75)
    with pytest.raises(ValueError):
        world.occupancy_grid(0.0)


def test_lineage_and_centerline():
    w = sample_world(6, forks=2)
    leaves = w.leaves()
    assert len(leaves) == 3
    for leaf in leaves:
        ids = w.lineage(leaf)
        assert ids[0] == 0 and ids[-1] == leaf
        line = w.centerline(leaf)
        steps = np.hypot(*np.diff(line, axis=0).T)
        assert steps.max() <= 1.0 + 1e-9 and steps.min() > 0.0, "continuous, no repeated junction point"
        assert np.allclose(line[-1], w.branch(leaf).points[-1])


def test_the_footprint_watch_answers_as_the_full_test_along_a_track(world):
    from rivervln.world.queries import FootprintWatch

    rng = np.random.default_rng(0)
    trunk = world.branches[0]
    s = np.linspace(5.0, trunk.length - 5.0, 700)
    # weave across the channel and past both banks, a few cm a step as a 20 Hz hull moves
    d = np.sin(np.linspace(0.0, 9.0 * np.pi, len(s))) * (trunk.width_at(s) / 2 + 1.5)
    poses = np.column_stack([trunk.point_at(s, d), rng.uniform(-np.pi, np.pi, len(s))])
    counting = _CountingMap(world.map)
    watch = FootprintWatch(counting)
    got = [watch.collides(p) for p in poses]
    want = world.footprint_collides(poses).tolist()
    assert got == want and 0 < sum(want) < len(want), "the same answers, collisions and free water both met"
    assert counting.full_tests < len(poses) / 2, "most poses are answered without the full test"


class _CountingMap:
    def __init__(self, water_map):
        self.water_map, self.full_tests = water_map, 0

    def clearance(self, points):
        return self.water_map.clearance(points)

    def footprint_collides(self, *args):
        self.full_tests += 1
        return self.water_map.footprint_collides(*args)
