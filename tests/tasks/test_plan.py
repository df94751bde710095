import pytest

from rivervln.tasks import PhasePlan, PlanFormatError


def test_design_example_round_trips(design_example):
    plan = PhasePlan.from_dict(design_example)
    assert plan.to_dict() == design_example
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
    ({"phase": "search", "target": "bridge", "attributes": {"ordinal": 10**400}}, r"\(401 characters\)"),
    ({"phase": "search", "target": "bridge", "attributes": {"ordinal": 101}}, r"\[1, 100\]"),
    ({"phase": "search", "target": "bridge", "attributes": {"count": True}}, "count"),
    ({"phase": "search", "target": "bridge", "attributes": {"ordinal": 2.0}}, "ordinal"),
    ({"phase": "search", "target": "b" * 5000}, r"\(5,002 characters\)"),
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
