import pytest

from rivervln.tasks import PhasePlan, PlanFormatError

DESIGN_EXAMPLE = {
    "instruction": "Pass through the left opening of the bridge, then stop beside the red building.",
    "phases": [
        {"phase": "search", "target": "bridge_opening", "attributes": {"side": "left"}},
        {"phase": "approach", "target": "bridge_opening", "attributes": {"side": "left"}},
        {"phase": "pass", "target": "bridge_opening", "attributes": {"side": "left"}},
        {"phase": "search", "target": "building", "attributes": {"color": "red"}},
        {"phase": "approach", "target": "building", "attributes": {"color": "red"}},
        {"phase": "stop-near-target", "target": "building", "attributes": {"color": "red"}}]}


def test_design_example_round_trips():
    plan = PhasePlan.from_dict(DESIGN_EXAMPLE)
    assert plan.to_dict() == DESIGN_EXAMPLE
    assert plan.names[-1] == "stop-near-target"
    bare = PhasePlan.from_dict({"instruction": "Stop.", "phases": [{"phase": "stop", "target": None}]})
    assert bare.names == ["stop"]


@pytest.mark.parametrize("bad, words", [
    ({"phase": "drift", "target": "bridge"}, "drift"),
    ({"phase": "search", "target": "submarine"}, "submarine"),
    ({"phase": "search", "target": None}, "needs a target"),
    ({"phase": "search", "target": "bridge", "attributes": {"colour": "red"}}, "colour"),
    ({"phase": "search", "target": "bridge", "attributes": {"color": "purple"}}, "purple"),
    ({"phase": "search", "target": "bridge", "attributes": {"ordinal": 0}}, "ordinal"),
])
def test_bad_steps_are_named(bad, words):
    data = {"instruction": "x", "phases": [bad, {"phase": "stop", "target": None}]}
    with pytest.raises(PlanFormatError, match=words):
        PhasePlan.from_dict(data)


def test_ordering_rules():
    with pytest.raises(PlanFormatError, match="last phase"):
        PhasePlan.from_dict({"instruction": "x", "phases": [{"phase": "search", "target": "bridge"}]})
    with pytest.raises(PlanFormatError, match="not the last"):
        PhasePlan.from_dict({"instruction": "x", "phases": [{"phase": "stop", "target": None},
                                                              {"phase": "stop", "target": None}]})
