"""Otter-class catamaran parameters (3-DOF surge-sway-yaw), derived as in Fossen's Otter USV model.

Sources (see docs/vessel.md for each number):
  [F21] T. I. Fossen, Handbook of Marine Craft Hydrodynamics and Motion Control, 2nd ed., Wiley 2021.
  [MSS] Fossen's MSS toolbox / Python Vehicle Simulator, ``otter`` model (Maritime Robotics Otter).
Frames: body x forward, y left, yaw counter-clockwise (REP-103). Fossen's model is written in the
NED/starboard convention; with the CG on the centreline the 3-DOF equations are the same in both,
and the port propeller simply sits at +y here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from rivervln.world.queries import HULL_BEAM, HULL_LENGTH

G = 9.81  # m/s^2
RHO = 1025.0  # kg/m^3, sea water as in [MSS]

# Hoerner's 2-D cross-flow drag coefficient against B/(2T), digitised data as tabulated in [MSS]
# (after Hoerner, Fluid-Dynamic Drag, 1965).
_HOERNER_B2T = (0.0109, 0.1766, 0.3530, 0.4519, 0.4728, 0.4929, 0.4933, 0.5585, 0.6464, 0.8336, 0.9880,
                1.3081, 1.6392, 1.8600, 2.3129, 2.6000, 3.0088, 3.4508, 3.7379, 4.0031)
_HOERNER_CD = (1.9661, 1.9657, 1.8976, 1.7872, 1.5837, 1.2786, 1.2108, 1.0836, 0.9986, 0.8796, 0.8284,
               0.7599, 0.6914, 0.6571, 0.6307, 0.5962, 0.5868, 0.5859, 0.5599, 0.5593)


def hoerner_cd(beam: float, draft: float) -> float:
    return float(np.interp(beam / (2.0 * draft), _HOERNER_B2T, _HOERNER_CD))


@dataclass(frozen=True)
class OtterParams:
    """Physical inputs (SI). Everything the dynamics need is derived in :meth:`derived`."""

    length: float = HULL_LENGTH  # m [MSS]
    beam: float = HULL_BEAM  # m [MSS]
    hull_mass: float = 55.0  # kg [MSS]
    payload_mass: float = 25.0  # kg [MSS default]
    hull_cg_x: float = 0.2  # m, hull CG ahead of the origin (midships) [MSS rg]
    payload_x: float = 0.05  # m, payload position ahead of the origin [MSS Python rp]
    gyration_yaw: float = 0.25 * 2.0  # m, R66 = 0.25 L [MSS]
    pontoon_beam: float = 0.25  # m [MSS]
    pontoon_y: float = 0.395  # m, propeller lever arm = pontoon centre offset [MSS]
    pontoon_block_coefficient: float = 0.4  # [MSS]
    t_sway: float = 1.0  # s, sway time constant [MSS]
    t_yaw: float = 1.0  # s, yaw time constant [MSS]
    u_max: float = 6 * 0.5144  # m/s, 6 knots design speed [MSS]
    k_pos: float = 0.02216 / 2  # N/(rad/s)^2, forward thrust coefficient per propeller [MSS]
    k_neg: float = 0.01289 / 2  # N/(rad/s)^2, reverse thrust coefficient per propeller [MSS]
    bollard_forward: float = 24.4 * G  # N, both propellers, forward [MSS]
    bollard_reverse: float = 13.6 * G  # N, both propellers, reverse [MSS]
    propeller_time_constant: float = 0.1  # s, first-order shaft-speed lag [MSS Python otter]
    yaw_quadratic_factor: float = 10.0  # N_r (1 + 10|r|) r [MSS]
    surge_added_mass_factor: float = 2.7  # Söding (1982) A11 = 2.7 rho V^(5/3) / L^2 [MSS]
    sway_added_mass_ratio: float = 1.5  # A22 = 1.5 m_hull [MSS]
    yaw_added_mass_ratio: float = 1.7  # A66 = 1.7 I_z [MSS]

    def derived(self) -> OtterDerived:
        return OtterDerived.from_params(self)


@dataclass(frozen=True)
class OtterDerived:
    """Derived 3-DOF coefficients (SI, at the body origin midships)."""

    mass: float
    x_g: float
    iz: float  # kg m^2, rigid-body yaw inertia about the origin
    a11: float
    a22: float
    a66: float
    m11: float
    m22: float
    m23: float
    m33: float
    xu: float  # N s/m (positive: damping coefficient, force = -xu * u)
    yv: float
    nr: float
    draft: float
    cross_flow: float  # 0.5 rho T Cd_2D (kg/m^3 * m), cross-flow drag per unit length / |v|v
    n_max: float  # rad/s
    n_min: float  # rad/s (negative)
    k_pos: float
    k_neg: float
    lever: float
    length: float
    beam: float
    yaw_quadratic: float
    propeller_time_constant: float
    thrust_max: float = field(default=0.0)  # N per propeller
    thrust_min: float = field(default=0.0)  # N per propeller (negative)

    @classmethod
    def from_params(cls, p: OtterParams) -> OtterDerived:
        m = p.hull_mass + p.payload_mass
        x_g = (p.hull_mass * p.hull_cg_x + p.payload_mass * p.payload_x) / m
        # Hull yaw inertia about its CG, moved to the origin with the combined CG as in [MSS],
        # plus the payload as a point mass; then the rigid-body matrix adds m x_g^2 (H^T M H).
        iz_cg = p.hull_mass * p.gyration_yaw ** 2
        iz = iz_cg + p.hull_mass * x_g ** 2 + p.payload_mass * p.payload_x ** 2 + m * x_g ** 2
        nabla = m / RHO
        draft = nabla / (2 * p.pontoon_block_coefficient * p.pontoon_beam * p.length)
        a11 = p.surge_added_mass_factor * RHO * (p.hull_mass / RHO) ** (5.0 / 3.0) / p.length ** 2
        a22 = p.sway_added_mass_ratio * p.hull_mass
        a66 = p.yaw_added_mass_ratio * (iz - m * x_g ** 2)
        m11, m22, m23, m33 = m + a11, m + a22, m * x_g, iz + a66
        n_max = math.sqrt(0.5 * p.bollard_forward / p.k_pos)
        n_min = -math.sqrt(0.5 * p.bollard_reverse / p.k_neg)
        return cls(
            mass=m, x_g=x_g, iz=iz, a11=a11, a22=a22, a66=a66, m11=m11, m22=m22, m23=m23, m33=m33,
            xu=p.bollard_forward / p.u_max, yv=m22 / p.t_sway, nr=m33 / p.t_yaw, draft=draft,
            cross_flow=0.5 * RHO * draft * hoerner_cd(p.pontoon_beam, draft),
            n_max=n_max, n_min=n_min, k_pos=p.k_pos, k_neg=p.k_neg, lever=p.pontoon_y,
            length=p.length, beam=p.beam, yaw_quadratic=p.yaw_quadratic_factor,
            propeller_time_constant=p.propeller_time_constant,
            thrust_max=p.k_pos * n_max * n_max, thrust_min=-p.k_neg * n_min * n_min,
        )
