"""Tables II and III give every SR with its trial count and a Wilson 95 % interval, from the aggregate's
successes (an average's pooled over its tasks)."""

from rivervln.evaluation.closed_loop_metrics import aggregate, mean_of_aggregates
from rivervln.evaluation.closed_loop_tables import sr_interval, table2_markdown, table3_markdown
from rivervln.evaluation.intervals import wilson_interval


def _row(success: bool) -> dict:
    return {"success": success, "scr": 1.0, "plr": 1.0, "collision": False, "wrong_passage": False, "p_total": 0,
            "p_correct": 0, "g_total": 0, "g_correct": 0, "spl": 0.5, "ndtw": 0.5}


def test_each_sr_has_its_trials_and_interval():
    left = aggregate([_row(i < 15) for i in range(20)])
    right = aggregate([_row(i < 4) for i in range(10)])
    assert (left["successes"], left["trials"]) == (15, 20)
    average = mean_of_aggregates([left, right])
    assert (average["successes"], average["trials"]) == (19, 30)
    assert sr_interval(left) == wilson_interval(15, 20) and sr_interval({"trials": 0}) is None
    lo, hi = wilson_interval(15, 20)
    md2 = table2_markdown({"left": left, "right": right, "average": average})
    assert "| SR | SR 95 % |" in md2 and f"| 20 | 0.750 | {lo:.2f}–{hi:.2f} |" in md2
    lo, hi = wilson_interval(19, 30)
    assert f"| Avg. | 30 | {average['sr']:.3f} | {lo:.2f}–{hi:.2f} |" in md2
    md3 = table3_markdown({"pgt-nav": left})
    assert "| PGT-NAV | 20 | 0.750 | " in md3 and "| SR 95 % |" in md3
