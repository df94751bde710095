"""The catamaran's 3-DOF manoeuvring model in Fossen's form, M ν̇_r + C(ν_r) ν_r + D(ν_r) ν_r = τ.

State: world pose (x, y, yaw) and body velocities ν = (u surge, v sway, r yaw rate), plus the two
propeller shaft speeds (rad/s), which follow their commands with a first-order lag. The hydrodynamic
terms act on the velocity relative to the water, ν_r = ν − ν_c; the current's body-frame
acceleration ν̇_c = (r v_c, −r u_c, 0) follows from the vessel's rotation (Fossen 2021, §10.3).

Terms: rigid-body and added-mass Coriolis (Munk moment kept, as in the current MSS Otter), linear
damping from the design speed and time constants, quadratic yaw damping N_r(1 + 10|r|)r, and
cross-flow drag by strip theory, integrated in closed form over the hull length. The integrator is
fixed-step (default 100 Hz internal), semi-implicit in the damping so every input stays stable.
The inner loop is plain-float Python: this is the hot path of dataset building and closed loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rivervln.errors import VesselStateError
from rivervln.geometry import wrap_angle
from rivervln.vessel.current import CurrentField, NoCurrent
from rivervln.vessel.params import OtterDerived, OtterParams


@dataclass(frozen=True, slots=True)
class VesselState:
    """World pose (m, rad), body velocities (m/s, rad/s), propeller speeds (rad/s), time (s)."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    u: float = 0.0
    v: float = 0.0
    r: float = 0.0
    n_port: float = 0.0
    n_stbd: float = 0.0
    t: float = 0.0

    @property
    def pose(self) -> np.ndarray:
        return np.array([self.x, self.y, self.yaw])

    @property
    def speed(self) -> float:
        return math.hypot(self.u, self.v)

    def as_array(self) -> np.ndarray:
        return np.array([self.x, self.y, self.yaw, self.u, self.v, self.r, self.n_port, self.n_stbd, self.t])

    @classmethod
    def from_pose(cls, pose_world, u: float = 0.0) -> VesselState:
        x, y, yaw = (float(v) for v in pose_world)
        return cls(x, y, yaw, float(u))


@dataclass(frozen=True, slots=True)
class ThrusterCommand:
    """Commanded propeller shaft speeds (rad/s); positive pushes the vessel forward."""

    n_port: float
    n_stbd: float


def _crossflow_integrals(vr: float, r: float, length: float) -> tuple[float, float]:
    """∫|z|z dx and ∫x|z|z dx over x in [-L/2, L/2] with z = vr + x r (exact)."""
    half = 0.5 * length
    if abs(vr) >= abs(r) * half:
        sgn = 1.0 if vr >= 0.0 else -1.0
        return sgn * (vr * vr * length + r * r * length ** 3 / 12.0), sgn * vr * r * length ** 3 / 6.0
    if abs(r) < 1e-9:  # here |v_r + x r| <= |r| L: both integrals are below 1e-17
        return 0.0, 0.0
    a, b = vr - r * half, vr + r * half
    g2 = b * b * abs(b) - a * a * abs(a)
    g3 = b * b * b * abs(b) - a * a * a * abs(a)
    return g2 / (3.0 * r), (g3 / 4.0 - vr * g2 / 3.0) / (r * r)


class Catamaran:
    """Otter-class twin-propeller catamaran.

    ``step(state, command, dt)`` advances the state by ``dt`` seconds with internal steps of at most
    ``1 / internal_rate_hz``; a non-finite result raises :class:`VesselStateError`.
    """

    def __init__(self, params: OtterParams | None = None, current: CurrentField | None = None,
                 internal_rate_hz: float = 100.0):
        if internal_rate_hz < 50.0:
            raise ValueError(f"internal_rate_hz must be at least 50 Hz; got {internal_rate_hz}")
        self.params = params or OtterParams()
        self.coeffs: OtterDerived = self.params.derived()
        self.current: CurrentField = current or NoCurrent()
        self.internal_dt = 1.0 / internal_rate_hz

    def thrust(self, n: float) -> float:
        """Thrust (N) of one propeller at shaft speed ``n`` (rad/s), saturated to its limits."""
        c = self.coeffs
        n = min(max(n, c.n_min), c.n_max)
        return c.k_pos * n * abs(n) if n > 0.0 else c.k_neg * n * abs(n)

    def step(self, state: VesselState, command: ThrusterCommand, dt: float = 0.05) -> VesselState:
        if not dt > 0.0:
            raise ValueError(f"dt must be positive (s); got {dt}")
        c = self.coeffs
        steps = max(1, int(math.ceil(dt / self.internal_dt - 1e-9)))
        h = dt / steps
        n1c = min(max(float(command.n_port), c.n_min), c.n_max)
        n2c = min(max(float(command.n_stbd), c.n_min), c.n_max)
        if not (math.isfinite(n1c) and math.isfinite(n2c)):
            raise VesselStateError(f"non-finite thruster command {command}")
        cxw, cyw = self.current.velocity(state.x, state.y)
        alpha = 1.0 - math.exp(-h / c.propeller_time_constant)
        m, xg, a11, a22 = c.mass, c.x_g, c.a11, c.a22
        m11, m22, m23, m33 = c.m11, c.m22, c.m23, c.m33
        xu, yv, nr, kq, cf, L, lever = c.xu, c.yv, c.nr, c.yaw_quadratic, c.cross_flow, c.length, c.lever
        kp, kn = c.k_pos, c.k_neg
        l3 = L ** 3
        mxg, ma11, ma22, munk = m * xg, m + a11, m + a22, a22 - a11
        x, y, yaw, u, v, r, n1, n2 = (state.x, state.y, state.yaw, state.u, state.v, state.r,
                                      state.n_port, state.n_stbd)
        for _ in range(steps):
            cs, sn = math.cos(yaw), math.sin(yaw)
            uc = cs * cxw + sn * cyw
            vc = -sn * cxw + cs * cyw
            ur, vr = u - uc, v - vc
            n1 += (n1c - n1) * alpha
            n2 += (n2c - n2) * alpha
            t1 = kp * n1 * abs(n1) if n1 > 0.0 else kn * n1 * abs(n1)
            t2 = kp * n2 * abs(n2) if n2 > 0.0 else kn * n2 * abs(n2)
            ar = abs(r)
            avr = abs(vr)
            i0, i1 = _crossflow_integrals(vr, r, L)
            f1 = t1 + t2 + (mxg * r + ma22 * vr) * r - xu * ur
            f2 = -ma11 * ur * r - yv * vr - cf * i0
            f3 = lever * (t2 - t1) - (mxg * r + munk * vr) * ur - nr * (1.0 + kq * ar) * r - cf * i1
            # Semi-implicit step: (M + h D_eff) Δν_r = h f, with D_eff the damping's local slope.
            dv = yv + 2.0 * cf * avr * L
            dr = nr * (1.0 + 2.0 * kq * ar) + cf * avr * l3 / 6.0
            du = h * f1 / (m11 + h * xu)
            a_ = m22 + h * dv
            d_ = m33 + h * dr
            det = a_ * d_ - m23 * m23
            dvr = h * (d_ * f2 - m23 * f3) / det
            drr = h * (a_ * f3 - m23 * f2) / det
            u += du + h * r * vc
            v += dvr - h * r * uc
            r += drr
            x += h * (cs * u - sn * v)
            y += h * (sn * u + cs * v)
            yaw += h * r
        yaw = wrap_angle(yaw)
        out = VesselState(x, y, yaw, u, v, r, n1, n2, state.t + dt)
        if not math.isfinite(x + y + yaw + u + v + r + n1 + n2):  # a sum is finite iff every term is
            raise VesselStateError(
                f"vessel state became non-finite after t={state.t:.2f} s (state {state}, command {command})"
            )
        return out
