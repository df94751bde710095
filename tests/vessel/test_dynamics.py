import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rivervln.errors import VesselStateError
from rivervln.vessel import Catamaran, ThrusterCommand, VesselState
from rivervln.vessel.dynamics import _crossflow_integrals


def run(vessel, state, cmd, seconds, dt=0.05):
    for _ in range(int(round(seconds / dt))):
        state = vessel.step(state, cmd, dt)
    return state


@pytest.fixture(scope="module")
def vessel():
    return Catamaran()


def test_full_forward_reaches_the_published_design_speed(vessel):
    c = vessel.coeffs
    s = run(vessel, VesselState(), ThrusterCommand(c.n_max, c.n_max), 60.0)
    assert s.u == pytest.approx(6 * 0.5144, abs=0.01)  # Otter: 6 knots at full thrust
    assert abs(s.v) < 1e-9 and abs(s.r) < 1e-9


def test_one_propeller_turns_towards_the_idle_side(vessel):
    c = vessel.coeffs
    s = run(vessel, VesselState(), ThrusterCommand(0.0, c.n_max), 60.0)
    assert s.r > 0.1, "starboard propeller alone turns the vessel to port (counter-clockwise)"
    s = run(vessel, VesselState(), ThrusterCommand(c.n_max, 0.0), 60.0)
    assert s.r < -0.1


def test_inertia_vessel_coasts_after_thrust_is_cut(vessel):
    c = vessel.coeffs
    s = run(vessel, VesselState(), ThrusterCommand(c.n_max * 0.6, c.n_max * 0.6), 30.0)
    u0, x0 = s.u, s.x
    s = run(vessel, s, ThrusterCommand(0.0, 0.0), 2.0)
    assert s.u > 0.1 * u0, "surge decays over seconds, not instantly"
    assert s.x - x0 > 1.0


def test_propeller_lag(vessel):
    c = vessel.coeffs
    s = vessel.step(VesselState(), ThrusterCommand(c.n_max, c.n_max), 0.05)
    assert 0.0 < s.n_port < 0.6 * c.n_max
    s = run(vessel, s, ThrusterCommand(c.n_max, c.n_max), 1.0)
    assert s.n_port == pytest.approx(c.n_max, rel=1e-3)


def test_commands_saturate(vessel):
    s = run(vessel, VesselState(), ThrusterCommand(1e6, 1e6), 2.0)
    assert s.n_port == pytest.approx(vessel.coeffs.n_max, rel=1e-3)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.tuples(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5)), min_size=1, max_size=6))
def test_stable_for_any_command_sequence(seq):
    vessel = Catamaran()
    c = vessel.coeffs
    s = VesselState()
    for a, b in seq:
        s = run(vessel, s, ThrusterCommand(a * c.n_max, b * c.n_max), 10.0)
        assert abs(s.u) < 4.0 and abs(s.v) < 3.0 and abs(s.r) < 3.0


def test_non_finite_state_raises(vessel):
    with pytest.raises(VesselStateError):
        vessel.step(VesselState(u=float("nan")), ThrusterCommand(0, 0))
    with pytest.raises(VesselStateError):
        vessel.step(VesselState(), ThrusterCommand(float("nan"), 0))


def trapezoid(y, x):
    return float(np.sum((y[1:] + y[:-1]) * np.diff(x)) / 2.0)


def test_crossflow_integrals_match_strip_sum():
    L = 2.0
    x = np.linspace(-L / 2, L / 2, 20001)
    for vr, r in [(0.3, 0.1), (0.05, 0.8), (-0.4, 0.3), (0.0, -1.0), (0.5, 0.0), (-3e-274, 4e-273), (0.0, 0.0)]:
        z = vr + x * r
        i0 = trapezoid(np.abs(z) * z, x)
        i1 = trapezoid(x * np.abs(z) * z, x)
        a0, a1 = _crossflow_integrals(vr, r, L)
        assert a0 == pytest.approx(i0, abs=1e-6) and a1 == pytest.approx(i1, abs=1e-6)


def test_internal_rate_floor():
    with pytest.raises(ValueError):
        Catamaran(internal_rate_hz=20)
    slow = Catamaran(internal_rate_hz=50)
    fast = Catamaran(internal_rate_hz=200)
    cmd = ThrusterCommand(60.0, 90.0)
    a, b = run(slow, VesselState(), cmd, 20.0), run(fast, VesselState(), cmd, 20.0)
    assert math.hypot(a.x - b.x, a.y - b.y) < 0.5, "integration converges with the internal rate"
