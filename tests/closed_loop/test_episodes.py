import numpy as np
import pytest

from rivervln import closed_loop
from rivervln.closed_loop import EpisodeSpec, Scenario, episode_specs
from rivervln.closed_loop.episodes import START_YAW
from rivervln.errors import ConfigError


def test_trials_start_where_the_expert_did_but_not_quite_its_heading(left_scenario):
    s0 = np.asarray(left_scenario.expert.trajectory.states[0], float)
    starts = [Scenario(EpisodeSpec(left_scenario.spec.route, 0, t)).start_state for t in range(8)]
    turn = [s[2] - s0[2] for s in starts]
    assert all(np.array_equal(s[:2], s0[:2]) and np.array_equal(s[3:], s0[3:]) for s in starts)
    assert all(abs(d) <= START_YAW for d in turn) and min(turn) < 0 < max(turn)
    assert np.array_equal(starts[3], Scenario(EpisodeSpec(left_scenario.spec.route, 2, 3)).start_state), \
        "the start depends on the trial only"


def test_specs_follow_the_dataset_seed():
    a, b = episode_specs("val", ["left"], 3, seed=0), episode_specs("val", ["left"], 3, seed=1)
    assert [s.route.seed for s in a] == [0] * 3 and [s.route.seed for s in b] == [1] * 3
    unseen = closed_loop.test_unseen_specs(4, seed=1)
    assert [s.route.task for s in unseen] == ["left", "left", "right", "right"]
    assert all(s.route.split == "test-unseen" and s.route.seed == 1 for s in unseen)
    with pytest.raises(ConfigError, match="unknown task"):
        episode_specs("val", ["zigzag"], 1)
