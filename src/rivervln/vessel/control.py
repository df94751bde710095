"""20 Hz control: surge-speed and yaw-rate loops and allocation to the two propellers.

The loops use the model's own damping as feed-forward plus PI feedback; allocation keeps the yaw
moment first when a propeller saturates. Limits (paper §III-A): commanded speed ≤ 2.0 m/s for the
expert (1.5 m/s in closed loop), yaw rate ≤ 1.0 rad/s, turning radius ≥ 2.0 m in forward tracking.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rivervln.vessel.dynamics import Catamaran, ThrusterCommand, VesselState

EXPERT_SPEED = 2.0  # m/s, the expert's cruise speed: the controller's speed cap unless told another (closed loop)
EXPERT_DECEL = 0.3  # m/s^2, the expert's planned deceleration to a stop point: the controller's unless told another


@dataclass(frozen=True)
class ControllerConfig:
    """Gains and limits of the 20 Hz stack (SI units)."""

    rate_hz: float = 20.0
    max_speed: float = EXPERT_SPEED  # m/s
    max_reverse_speed: float = 0.5  # m/s
    max_yaw_rate: float = 1.0  # rad/s
    min_turn_radius: float = 2.0  # m, applies to forward tracking
    slow_turn_rate: float = 0.25  # rad/s allowed when nearly stopped (turning in place)
    accel: float = 0.4  # m/s^2, speed reference slew when speeding up
    decel: float = EXPERT_DECEL  # m/s^2, planned deceleration to a stop point
    lookahead: float = 5.0  # m, line-of-sight look-ahead distance
    heading_gain: float = 1.2  # 1/s, r_d = gain * heading error
    surge_kp: float = 2.0  # 1/s, (scaled by m11)
    surge_ki: float = 0.3  # 1/s^2
    yaw_kp: float = 6.0  # 1/s, (scaled by m33)
    yaw_ki: float = 2.0  # 1/s^2
    arrive_radius: float = 1.5  # m, a stop point counts as reached within this distance
    hold_speed_gain: float = 0.25  # 1/s, station-keeping surge reference per metre of error

    @property
    def dt(self) -> float:
        return 1.0 / self.rate_hz


class SpeedYawController:
    """Tracks a surge-speed and yaw-rate reference; returns propeller commands."""

    def __init__(self, vessel: Catamaran, config: ControllerConfig | None = None):
        self.vessel = vessel
        self.config = config or ControllerConfig()
        self._iu = 0.0
        self._ir = 0.0

    def reset(self) -> None:
        self._iu = self._ir = 0.0

    def limit_yaw_rate(self, r_d: float, u: float) -> float:
        """Clamp a yaw-rate reference to the rate limit and the minimum turning radius at speed u."""
        cfg = self.config
        lim = min(cfg.max_yaw_rate, max(abs(u) / cfg.min_turn_radius, cfg.slow_turn_rate))
        return max(-lim, min(lim, r_d))

    def command(self, state: VesselState, u_d: float, r_d: float) -> ThrusterCommand:
        cfg, c = self.config, self.vessel.coeffs
        dt = cfg.dt
        eu, er = u_d - state.u, r_d - state.r
        tau_x = c.xu * u_d + c.m11 * (cfg.surge_kp * eu + self._iu)
        tau_n = c.nr * (1.0 + c.yaw_quadratic * abs(r_d)) * r_d + c.m33 * (cfg.yaw_kp * er + self._ir)
        cmd, saturated = self._allocate(tau_x, tau_n)
        if not saturated:  # conditional integration (anti-windup)
            self._iu += cfg.surge_ki * eu * dt
            self._ir += cfg.yaw_ki * er * dt
        return cmd

    def _allocate(self, tau_x: float, tau_n: float) -> tuple[ThrusterCommand, bool]:
        c = self.vessel.coeffs
        t_max, t_min = c.thrust_max, c.thrust_min
        half_span = 0.5 * (t_max - t_min)
        diff = tau_n / (2.0 * c.lever)
        saturated = abs(diff) > half_span
        diff = max(-half_span, min(half_span, diff))
        common = 0.5 * tau_x
        lo, hi = t_min + abs(diff), t_max - abs(diff)
        if common < lo or common > hi:
            saturated = True
            common = max(lo, min(hi, common))
        return ThrusterCommand(_shaft_speed(c, common - diff), _shaft_speed(c, common + diff)), saturated


def _shaft_speed(c, thrust: float) -> float:
    if thrust >= 0.0:
        return math.sqrt(thrust / c.k_pos)
    return -math.sqrt(-thrust / c.k_neg)
