"""The planner's and the shield's settings are checked when made: a value that would build an endless
grid or an unbounded reach is a ConfigError naming it, from Python or from a config dict."""

import math

import pytest

from rivervln.errors import ConfigError
from rivervln.planning.safety_planner import PlannerConfig
from rivervln.planning.shield import ShieldConfig


@pytest.mark.parametrize("cls, overrides, says", [
    (PlannerConfig, {"resolution": 0.0}, "resolution"), (PlannerConfig, {"window": 1e9}, "window"),
    (PlannerConfig, {"margin": -1.0}, "margin"), (PlannerConfig, {"max_expansions": 1.5}, "whole number"),
    (PlannerConfig, {"corridor_weight": math.nan}, "corridor_weight"),
    (ShieldConfig, {"brake": 0.0}, "brake"), (ShieldConfig, {"horizon": math.inf}, "horizon"),
    (ShieldConfig, {"crawl_speed": "slow"}, "crawl_speed"),
])
def test_a_setting_out_of_range_is_named(cls, overrides, says):
    with pytest.raises(ConfigError, match=says):
        cls(**overrides)
    with pytest.raises(ConfigError, match=says):
        cls.from_dict(overrides)


def test_the_defaults_are_in_range():
    assert PlannerConfig().resolution == 0.5 and ShieldConfig().brake > 0
