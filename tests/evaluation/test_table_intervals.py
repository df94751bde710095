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


def test_the_bench_table_gives_the_average_and_test_unseen_with_trials_and_interval():
    from rivervln.evaluation.closed_loop_tables import rows_csv, task_sr_markdown, task_sr_rows

    left, right = aggregate([_row(i < 15) for i in range(20)]), aggregate([_row(i < 4) for i in range(10)])
    tu = aggregate([_row(i < 3) for i in range(20)])
    agg = {"expert": {"left": aggregate([_row(True)] * 20), "average": aggregate([_row(True)] * 20),
                      "test-unseen": aggregate([_row(True)] * 20)},
           "pgt-nav": {"left": left, "right": right, "average": mean_of_aggregates([left, right]), "test-unseen": tu}}
    md = task_sr_markdown(agg).splitlines()
    assert md[0] == "| Method | Left | Right | Avg. (95 %, trials) | Test-Unseen (95 %, trials) | Coll. (avg.) |"
    assert md[2].startswith("| PGT-NAV |"), "methods in table order: PGT-NAV before the ceiling"
    lo, hi = wilson_interval(19, 30)
    tlo, thi = wilson_interval(3, 20)
    avg = agg["pgt-nav"]["average"]["sr"]  # the tasks' mean; its interval pools their trials
    assert f"| 0.75 | 0.40 | {avg:.3f} ({lo:.2f}–{hi:.2f}, 30) | 0.150 ({tlo:.2f}–{thi:.2f}, 20) |" in md[2]
    assert "| Expert (ceiling) | 1.00 | – |" in md[3], "a task a method did not run is a dash"
    csv_text = rows_csv(task_sr_rows(agg))
    assert "Avg. trials" in csv_text.splitlines()[0] and "Test-Unseen 95 %" in csv_text.splitlines()[0]
