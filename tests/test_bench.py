import re

from rivervln import bench

LINE = re.compile(r"^[a-z0-9_]+: -?[0-9.]+ ?\S*")


def test_benchmarks_print_name_value_unit_lines():
    lines = list(bench.world_generation(seeds=2)) + list(bench.dynamics_control_rtf(repeats=1))
    assert len(lines) == 5
    for line in lines:
        assert LINE.match(line), line
    steady = list(bench.vessel_steady_states())
    assert any(line.startswith("steady_both_full_forward: u=3.08") for line in steady), steady
