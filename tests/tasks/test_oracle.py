import numpy as np

from rivervln.sensors import CameraModel, Renderer
from rivervln.tasks.instructions import make_instructions
from rivervln.tasks.oracle import PhaseOracle
from rivervln.tasks.route import RouteGeometry


def phase_sequence(world, route, run, plan, renderer):
    oracle = PhaseOracle(world, route, plan)
    poses = run.trajectory.poses
    travel = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(poses[:, :2], axis=0).T))])
    picks = np.searchsorted(travel, np.arange(0.0, travel[-1], 1.0))
    seq = []
    for i in picks:
        frame = renderer.render(poses[i])
        seq.append(oracle.update(poses[i, :2], frame.boxes, renderer.camera.width * renderer.camera.height))
    return np.array(seq), poses[picks]


def test_oracle_walks_the_plan_in_order(routes):
    with Renderer(CameraModel(256, 144)) as renderer:
        for task in ("left", "l-turn"):
            world, route, run = routes[task]
            renderer.load_world(world)
            plan = make_instructions(world, route, 1, np.random.default_rng(0))[0]
            seq, poses = phase_sequence(world, route, run, plan, renderer)
            assert np.all(np.diff(seq) >= 0), "phases never go back"
            assert seq[0] <= 1 and seq[-1] == len(plan.phases) - 1, "a target in view at the start skips search"
            non_search = {i for i, st in enumerate(plan.phases) if st.phase != "search"}
            assert non_search <= set(seq), "every phase but a search whose target is already in view is visited"
            geo = RouteGeometry(world, route)
            goal = route.subgoals[0]
            goal_index = [i for i, s in enumerate(plan.phases) if s.phase in ("pass", "maneuver")][0]
            s_at = np.array([geo.along(p[:2]) for p in poses])
            in_goal = s_at[seq == goal_index]
            assert in_goal.min() > goal.s - 12.0, "the goal phase starts near the plane / fork"
            if plan.phases[goal_index].phase == "pass":
                assert in_goal.max() >= goal.s, "a pass lasts until the vessel is through"


def _box(object_id, x0, x1, pixels, range_m):
    from rivervln.sensors import GroundingBox
    w, h = 512, 288
    box = (int(x0 * w), 130, int(x1 * w), 150)
    return GroundingBox(object_id, "direction_sign", {}, box, (box[0] / w, 130 / h, box[2] / w, 150 / h),
                        pixels, box[0] == 0 or box[2] == w, range_m, 0.7)


def test_search_ends_when_its_small_target_leaves_the_view_sideways_close_by(routes):
    world, route, _ = routes["l-turn"]
    plan = make_instructions(world, route, 1, np.random.default_rng(0))[0]
    start = RouteGeometry(world, route).start_pose()[:2]
    small = 200  # px: under the 0.4 % (590 px at 512x288) that counts as seen

    def after(sightings):
        oracle = PhaseOracle(world, route, plan)
        assert oracle.phase == "search"
        target = oracle.target_id
        for x0, x1, range_m in sightings:
            oracle.update(start, [_box(target, x0, x1, small, range_m)] if x0 is not None else [], 512 * 288)
        return oracle.phase

    assert after([(0.02, 0.05, 20.0), (0.0, 0.03, 18.0), (None, None, None)]) == "approach"
    assert after([(0.95, 0.98, 20.0), (0.97, 1.0, 18.0), (None, None, None)]) == "approach"
    assert after([(0.45, 0.48, 20.0), (None, None, None)]) == "search", "lost in mid-view: not beside the vessel"
    assert after([(0.0, 0.03, 60.0), (None, None, None)]) == "search", "far: it left the view on a bend"
    assert after([(0.0, 0.03, 18.0)]) == "search", "still in view"
