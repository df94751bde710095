"""A training config out of range is refused when it is made, naming the setting (a resumed run's or a
checkpoint's config too: both are read through the same dataclass)."""

import math

import pytest

from rivervln.config import from_dict
from rivervln.errors import ConfigError
from rivervln.policies.training import TrainConfig


@pytest.mark.parametrize("overrides, says", [
    ({"epochs": 0}, "epochs"), ({"epochs": 2.5}, "epochs must be a whole number"), ({"batch": True}, "batch"),
    ({"grad_accum": 10**9}, "grad_accum"), ({"lr": math.nan}, "lr"), ({"lr": 0.0}, "lr"), ({"lr": math.inf}, "lr"),
    ({"weight_decay": -1.0}, "weight_decay"), ({"seed": -1}, "seed"), ({"grounding_noise": 1e9}, "grounding_noise"),
    ({"phase_age_jitter": -3.0}, "phase_age_jitter"), ({"one_instruction_per_frame": 1}, "true or false"),
    ({"phases": "oracel"}, "phases must be one of"),
])
def test_a_training_setting_out_of_range_is_named(overrides, says):
    with pytest.raises(ConfigError, match=says):
        TrainConfig(**overrides)
    with pytest.raises(ConfigError, match=says):
        from_dict(TrainConfig, overrides, where="train config")


def test_both_recipes_are_in_range():
    assert TrainConfig.named("paper").epochs == 200 and TrainConfig.named("cpu").batch == 32
