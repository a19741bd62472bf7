"""Equations of motion (34)-(35) in the paper's polar form: the readable reference.

This module is the one to hold against the paper. It evaluates one state at a time in plain
Python; the ensemble kernel (:mod:`pipeline.model.kernel`) integrates the equivalent Cartesian
form of docs/model.md section 3, and ``tests/model/test_equations.py`` shows the two agree.

Conventions (docs/model.md section 1): ``x = r sin(theta)``, ``y = r cos(theta)``; theta grows
clockwise seen from +z, the sense of the string's rotation, so ``theta_dot > 0`` is forward
whirl.
"""

from __future__ import annotations

import math

from .params import BhaParams


def stabilizer_offset(params: BhaParams, phi: float) -> float:
    """``h = s_0 (1 + cos(phi)) / 2`` (m): the term of eqs. (17)-(19) set by the phase angle."""
    return params.derived.stabilizer_clearance * (1.0 + math.cos(phi)) / 2.0


def restoring_stiffness(params: BhaParams, r: float) -> float:
    """Equivalent stiffness k (N/m) of the chosen restoring law, for r > s_0.

    ``paper``: eq. (13), ``k = (dU/dr)/(r - s_0) = K_b r / (r - s_0)`` with U of eq. (12).
    ``bending``: ``k = K_b`` (docs/model.md section 4), finite at r = s_0.
    """
    K_b = params.derived.bending_stiffness
    if params.model_restoring_law == "paper":
        return K_b * r / (r - params.derived.stabilizer_clearance)
    return K_b


def generalized_forces(
    params: BhaParams, r: float, theta_dot: float, phi: float
) -> tuple[float, float]:
    """``(F_1, F_2)`` (N) printed under eqs. (34)-(35): restoring force plus wall contact.

    Three branches: ``r <= s_0`` (stabilizers inside their clearance: no force),
    ``s_0 < r <= c_0`` (restoring force of eqs. 20-21), ``r > c_0`` (plus the Hertz normal force
    of eq. 22 and the Coulomb friction of eq. 23).
    """
    d = params.derived
    s_0, c_0 = d.stabilizer_clearance, d.collar_clearance
    if r <= s_0:
        return 0.0, 0.0
    beta = d.friction_angle
    h = stabilizer_offset(params, phi)
    sin_alpha = h * math.sin(beta) / r  # eq. (19)
    cos_alpha = math.sqrt(1.0 - sin_alpha**2)
    bracket = restoring_stiffness(params, r) * (r * cos_alpha - h * math.cos(beta))  # eq. (18)
    F_1 = -bracket * cos_alpha  # eq. (20)
    F_2 = -bracket * sin_alpha  # eq. (21)
    if r > c_0:
        normal = params.contact_hertz_coefficient * (r - c_0) ** 1.5  # eq. (22)
        slip_speed = r * theta_dot + d.outer_radius * d.omega  # collar surface vs wall, eq. (23)
        sign = float(slip_speed > 0) - float(slip_speed < 0)  # sign(.) of eq. (23), 0 in pure rolling
        F_1 -= normal
        F_2 -= sign * params.contact_friction_coefficient * normal
    return F_1, F_2


def equations_of_motion(
    params: BhaParams,
    t: float,
    r: float,
    theta: float,
    r_dot: float,
    theta_dot: float,
    phi: float,
) -> tuple[float, float]:
    """Accelerations ``(r_ddot, theta_ddot)`` of eqs. (34)-(35) at one state, r > 0.

    Parameters
    ----------
    params : validated parameters (either restoring law).
    t : time, s (phase of the eccentric forcing, ``Omega t``).
    r, theta : radial displacement (m) and whirl angle (rad) of the collar centre at mid-span.
    r_dot, theta_dot : their rates, m/s and rad/s.
    phi : stabilizer contact phase angle of eq. (36), rad, in [0, pi].

    Returns
    -------
    (r_ddot, theta_ddot) in m/s^2 and rad/s^2.
    """
    if not r > 0:
        raise ValueError("the polar equations divide by r: r must be > 0")
    d = params.derived
    m, G, c_f, F_e, omega = d.mass, d.gyroscopic, d.damping, d.eccentric_force, d.omega
    speed = math.sqrt(r_dot**2 + (r * theta_dot) ** 2)  # |v| of eqs. (26)-(27)
    F_1, F_2 = generalized_forces(params, r, theta_dot, phi)
    # eq. (34): m r'' - m r theta'^2 + G r theta' + c_f r' |v| = F_e cos(theta - Omega t) + F_1
    r_ddot = (
        F_e * math.cos(theta - omega * t) + F_1 + m * r * theta_dot**2 - G * r * theta_dot - c_f * r_dot * speed
    ) / m
    # eq. (35): m r theta'' + 2 m r' theta' - G r' + c_f r theta' |v| = -F_e sin(theta - Omega t) + F_2
    theta_ddot = (
        -F_e * math.sin(theta - omega * t) + F_2 - 2 * m * r_dot * theta_dot + G * r_dot - c_f * r * theta_dot * speed
    ) / (m * r)
    return r_ddot, theta_ddot


def cartesian_accelerations(params: BhaParams, t: float, x: float, y: float, vx: float, vy: float,
                            phi: float) -> tuple[float, float]:
    """Accelerations ``(ax, ay)`` (m/s^2) of the Cartesian form (docs/model.md section 3):

        m a = F_e (sin(Omega t), cos(Omega t)) - c_f |v| v + G (vy, -vx) + F_1 e_r + F_2 e_theta

    with ``F_1, F_2`` of :func:`generalized_forces` (the same force laws as the polar form) and
    ``e_r = (x, y)/r``, ``e_theta = (y, -x)/r``. Regular at r = 0, where ``F_1 = F_2 = 0``.
    """
    d = params.derived
    r = math.hypot(x, y)
    speed = math.hypot(vx, vy)
    fx = d.eccentric_force * math.sin(d.omega * t) - d.damping * speed * vx + d.gyroscopic * vy
    fy = d.eccentric_force * math.cos(d.omega * t) - d.damping * speed * vy - d.gyroscopic * vx
    if r > 0:
        theta_dot = (vx * y - vy * x) / (r * r)
        F_1, F_2 = generalized_forces(params, r, theta_dot, phi)
        fx += (F_1 * x + F_2 * y) / r
        fy += (F_1 * y - F_2 * x) / r
    return fx / d.mass, fy / d.mass
