import re

from rivervln import bench
from rivervln.bench.episode_speed import speed_lines

LINE = re.compile(r"^[a-z0-9_]+: -?[0-9.]+ ?\S*")


def test_benchmarks_print_name_value_unit_lines():
    lines = list(bench.world_generation(seeds=2)) + list(bench.dynamics_control_rtf(repeats=1))
    assert len(lines) == 5
    for line in lines:
        assert LINE.match(line), line
    steady = list(bench.vessel_steady_states())
    assert any(line.startswith("steady_both_full_forward: u=3.08") for line in steady), steady


def test_the_closed_loop_lines_give_the_breakdown_and_the_render_backbone_bound():
    seconds = {"render": 1.0, "backbone": 1.5, "observe": 2.0, "act": 0.5, "planner": 0.25, "shield": 0.25}
    rtf, breakdown, bound = speed_lines("closed_loop", 200.0, 5.0, seconds, "demo")
    assert rtf.startswith("closed_loop_rtf: 40.0x real time (200 s simulated in 5.0 s, demo; goal >= 50x: above")
    assert breakdown == ("closed_loop_breakdown: render 20%, backbone 30%, phase manager and history 10%, policy 10%, "
                         "planner 5%, shield 5%, rest 20% of the episode's wall time")
    # render + backbone alone: 200 s in 2.5 s = 80x; 40x is half of it
    assert bound.startswith("closed_loop_bound: 80.0x real time with render + backbone alone (2.50 s of the 5.00 s)")
    assert bound.endswith("this run reached 50% of it (goal >= 80%: below)")
    for line in (rtf, bound):  # name: value unit (the breakdown is a list of shares)
        assert LINE.match(line), line
    fast = list(speed_lines("closed_loop", 200.0, 2.6, seconds))[2]
    assert fast.endswith("reached 96% of it (goal >= 80%: meets)"), fast
    assert list(speed_lines("x", 1.0, 1.0, {}))[2] == "x_bound: not measured (no render or backbone time recorded)"
