from rivervln.evaluation.phase_diagnostics import PhaseDiagnostics, confusion_markdown, lag_markdown
from rivervln.tasks.plan import PhasePlan, PlanStep, steps_for_goal


def gate_plan():
    steps = steps_for_goal("pass", "light_gate", {"color": "green"}) + [PlanStep("stop", None, {})]
    return PhasePlan("Pass through the green gate, then stop.", tuple(steps))


def test_confusion_and_lags_of_one_route():
    plan = gate_plan()
    true = [0, 0, 1, 1, 1, 2, 2, 3, 3, 3]
    managed = [0, 0, 0, 1, 1, 1, 2, 2, 3, 3]  # search ends 1 late, the pass begins 1 late, the stop 1 late
    d = PhaseDiagnostics()
    d.add_route(plan, plan, true, managed)
    out = d.to_dict()
    assert out["transition_lag"] == {"search -> approach / light_gate": [1], "approach -> pass / light_gate": [1],
                                     "pass -> stop / light_gate": [1]}
    assert out["confusion"]["approach -> search"] == 1 and out["confusion"]["stop -> pass"] == 1
    assert sum(out["confusion"].values()) == len(true)
    never = PhaseDiagnostics()
    never.add_route(plan, plan, true, [0] * len(true))  # the manager never leaves search
    assert never.to_dict()["transition_lag"]["search -> approach / light_gate"] == [len(true) - 2]
    table = confusion_markdown(out)
    assert table.splitlines()[0].startswith("| true \\ manager | search | approach | pass | stop |")
    assert "| search -> approach / light_gate | 1 | +1.0 |" in lag_markdown(out)


def test_lags_need_the_same_plan_shape():
    plan = gate_plan()
    shorter = PhasePlan("Stop.", (PlanStep("stop", None, {}),))
    d = PhaseDiagnostics()
    d.add_route(plan, shorter, [0, 1, 2, 3], [0, 0, 0, 0])
    assert d.to_dict()["transition_lag"] == {} and d.to_dict()["confusion"]["approach -> stop"] == 1
