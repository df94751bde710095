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
